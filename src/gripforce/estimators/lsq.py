"""Recursive least squares with covariance bounds, shared by the ``rls`` and ``physical`` estimators."""

from __future__ import annotations

import numba


@numba.njit(cache=True, inline="always")
def rls_update(theta, P, phi, pphi, n: int, z: float, forget: float, p_max: float, p_min: float) -> float:
    """One recursive-least-squares step on ``z = theta' phi``; returns the a-priori error.

    ``theta`` (n) and ``P`` (n x n, row-major, flat) are updated in place; ``pphi`` (n) is scratch. Forgetting
    factor ``forget`` in (0, 1]; ``trace(P)`` is bounded by ``p_max`` and ``diag(P)`` floored at ``p_min``
    (covariance bounds keep forgetting from blowing up).
    """
    denom = forget
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += P[i * n + j] * phi[j]
        pphi[i] = acc
        denom += phi[i] * acc
    err = z
    for i in range(n):
        err -= theta[i] * phi[i]
    inv_d = 1.0 / denom
    for i in range(n):
        theta[i] += pphi[i] * (err * inv_d)
    tr = 0.0
    for i in range(n):
        gi = pphi[i] * inv_d
        for j in range(n):
            P[i * n + j] -= gi * pphi[j]
        tr += P[i * n + i]
    if forget != 1.0:
        inv_f = 1.0 / forget
        for i in range(n * n):
            P[i] *= inv_f
        tr *= inv_f
    if tr > p_max:
        scale = p_max / tr
        for i in range(n * n):
            P[i] *= scale
    if p_min > 0.0:
        for i in range(n):
            if P[i * n + i] < p_min:
                P[i * n + i] = p_min
    return err
