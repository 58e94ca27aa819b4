"""No-event bounds: when can a guard not cross zero inside an interval? (see docs/contact.md)

Under a held input, a guard ``g(t) = G x(t) + gu u + g0`` on an interval of length ``h`` differs from the
straight line through its end values by ``E(t)``. Affine trajectories give ``E = 0``, so ``E`` depends on the
state only through its deviation from the mode's equilibrium (or uniform motion) for that input, and in
modal coordinates ``xi`` of that deviation it is a sum of one term per mode:
``|E(t)| <= sum_c W_c |xi_c|``. Hence ``min(g(0), g(h)) > sum_c W_c |xi_c|`` proves ``g > 0`` on the whole
interval: no event, grazing included.

- ``xi = Mx x - mu u``. The states of a mode split into constant ones ``K`` (zero rows of ``A``: the current
  at a limit, unused entries), integrators ``N`` that nothing depends on (``X_r`` in free mode: uniform
  motion), and the rest ``R``, whose block ``A_RR`` is invertible. The deviation is
  ``z_R = x_R - S_K x_K - S_u u`` and ``xi = V^-1 z_R`` with ``V`` the real eigenvector basis of ``A_RR``.
- A real mode ``lambda`` contributes ``a (e^{lambda t} - (1-s) - s e^{lambda h})``, ``s = t/h``, whose
  largest magnitude is known in closed form. A complex pair contributes a rotating 2-vector; its weight is
  the maximum of its norm over a 257-point grid plus a Lipschitz margin from the grid spacing (rigorous).
- The bound for ``BLOCK`` periods at once under any input with ``|u| <= u_max`` (the fast path): the modes
  are stable, so ``|xi_c|`` (a pair: its 2-norm) cannot grow between periods. With ``du`` the change of the
  held input from the first period's, the deviation in period ``n`` is that of ``Ad^n z`` (the state term,
  ``sum_c W_c |xi_c|``), plus ``sum_{k<n} E[Ad^k Bd] du_{n-1-k}`` (the input history), minus ``E[S_u] du_n``
  (the equilibrium moves with the input). ``U`` is ``2 u_max`` times the largest deviation of the last two
  terms per volt, each lag's maximum taken over the mode sum at once (modal amplitudes of the equilibrium
  shift are large and cancel), plus twice the guard's tolerance for rounding.

A mode whose eigenvector basis is too ill-conditioned (a near-defective workpiece, ``cond(V) > 1e8``) falls
back to physical coordinates with weights from the exact transition matrix on a grid and no fast path.
"""

from __future__ import annotations

import math

import numpy as np

from gripforce.plant import expm
from gripforce.plant.hybrid.layout import BLOCK, N_G, N_LEV, N_X

__all__ = ["mode_bounds"]

_NGRID = 257
_LAGS = 64  # lags of the input history bounded exactly in the BLOCK bound
_COND_MAX = 1e8


def _phi_real(mu: np.ndarray) -> np.ndarray:
    """``max_s |e^{mu s} - (1 - s) - s e^mu|`` on [0, 1] for ``mu <= 0`` (convex, so the extremum is interior)."""
    mu = np.asarray(mu, dtype=float)
    out = mu**2 / 8.0  # the Peano bound h^2/8 max|f''|, used where the closed form cancels
    big = mu < -1e-2
    m = mu[big]
    r = np.expm1(m) / m  # e^{mu s*}, from d/ds = 0
    s_star = np.log(r) / m
    out[big] = (1.0 - r + s_star * np.expm1(m)) * (1.0 + 1e-9)
    return out


def _pair_weight(lam: complex, a_re: float, a_im: float, h: np.ndarray) -> np.ndarray:
    """Weight of a complex pair for each interval length in ``h`` (see module docstring)."""
    s = np.linspace(0.0, 1.0, _NGRID)
    t = h[:, None] * s[None, :]
    env = np.exp(lam.real * t)
    c, sn = np.cos(lam.imag * t), np.sin(lam.imag * t)
    f_re = env * (a_re * c - a_im * sn)
    f_im = env * (a_re * sn + a_im * c)
    d_re = f_re - (1.0 - s) * f_re[:, :1] - s * f_re[:, -1:]
    d_im = f_im - (1.0 - s) * f_im[:, :1] - s * f_im[:, -1:]
    peak = np.sqrt(d_re**2 + d_im**2).max(axis=1)
    return peak + 0.5 / (_NGRID - 1) * _pair_lip(lam, math.hypot(a_re, a_im), h)


def _pair_lip(lam: complex, r: float, h: np.ndarray | float) -> np.ndarray | float:
    """Bound on ``|d/ds|`` of a pair's chord deviation: ``h (f'(t) - mean f')`` with ``|f'| <= |lambda| r`` and
    ``|f''| <= |lambda|^2 r`` (``Re lambda <= 0``), so at most ``r min(2 h|lambda|, (h|lambda|)^2)``."""
    x = np.asarray(h) * abs(lam)
    return r * np.minimum(2.0 * x, x * x)


def _partition(A: np.ndarray, b: np.ndarray) -> tuple[list[int], list[int], list[int]]:
    dyn = [j for j in range(N_X) if np.any(A[j] != 0.0) or b[j] != 0.0]
    K = [j for j in range(N_X) if j not in dyn]
    N = [j for j in dyn if np.all(A[dyn, j] == 0.0)]
    R = [j for j in dyn if j not in N]
    return R, N, K


def _real_basis(A_RR: np.ndarray) -> tuple[np.ndarray, list[tuple[complex, list[int]]]]:
    """Real eigenvector basis of ``A_RR`` (columns) and its blocks ``(lambda, [columns])``."""
    lam, vec = np.linalg.eig(A_RR)
    cols: list[np.ndarray] = []
    blocks: list[tuple[complex, list[int]]] = []
    for i, li in enumerate(lam):
        if li.imag == 0.0:
            v = vec[:, i].real
            blocks.append((complex(li.real, 0.0), [len(cols)]))
            cols.append(v / np.abs(v).max())
        elif li.imag > 0.0:
            v = vec[:, i] / np.abs(vec[:, i]).max()
            blocks.append((complex(li), [len(cols), len(cols) + 1]))
            cols.extend([v.real, v.imag])
    return np.column_stack(cols), blocks


def _pair_dip(lam: complex, a_re: float, a_im: float, h: float, s: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, float]:
    """Chord deviations of a complex pair for unit ``xi_re``, ``xi_im`` on the grid, and a bound on ``|d/ds|``."""
    t = h * s
    env = np.exp(lam.real * t)
    c, sn = np.cos(lam.imag * t), np.sin(lam.imag * t)
    f_re = env * (a_re * c - a_im * sn)
    f_im = env * (a_re * sn + a_im * c)
    d_re = f_re - (1.0 - s) * f_re[0] - s * f_re[-1]
    d_im = f_im - (1.0 - s) * f_im[0] - s * f_im[-1]
    return d_re, d_im, float(_pair_lip(lam, math.hypot(a_re, a_im), h))


def _lag_vectors(beta: np.ndarray, mu: np.ndarray, lam1: np.ndarray) -> np.ndarray:
    """Rows: the equilibrium shift per volt ``mu``, then ``lam1^k beta`` for ``k < _LAGS`` (modal coordinates)."""
    rows = np.empty((min(_LAGS, BLOCK) + 1, beta.shape[0]))
    rows[0] = mu
    g = beta.copy()
    for k in range(1, rows.shape[0]):
        rows[k] = g
        g = lam1 @ g
    return rows


def _input_term(D: np.ndarray, lips: list, lags: np.ndarray, beta: np.ndarray, w0: np.ndarray, blocks: list,
                Ts: float) -> float:
    """Largest chord deviation per volt of input change over ``BLOCK`` periods (see the module docstring).

    ``lags`` holds the equilibrium shift per volt and the input response after 0, 1, ... periods
    (:func:`_lag_vectors`). Those are summed exactly (the grid maximum of the combined deviation plus a
    Lipschitz margin); the later lags are bounded mode by mode from their decay.
    """
    worst = np.abs(D @ lags.T).max(axis=0)  # per row
    for idx, lip in lips:
        worst += 0.5 / (_NGRID - 1) * lip * np.sqrt((lags[:, idx] ** 2).sum(axis=1))
    total = float(worst.sum())
    n_tail = BLOCK - (lags.shape[0] - 1)
    for lam, idx in blocks:
        if n_tail > 0:
            rho = math.exp(lam.real * Ts)
            tail = rho ** (lags.shape[0] - 1) * (n_tail if rho >= 1.0 - 1.0 / n_tail else 1.0 / (1.0 - rho))
            total += w0[idx[0]] * float(np.linalg.norm(beta[idx])) * tail
    return total


def mode_bounds(A: np.ndarray, b: np.ndarray, G: np.ndarray, on: np.ndarray, tol: np.ndarray,
                Ad0: np.ndarray, Bd0: np.ndarray, h: np.ndarray, u_max: float) -> dict[str, np.ndarray]:
    """``Mx``, ``mu``, ``W`` (levels x guards x coordinates) and ``U`` (guards) of one mode.

    ``h`` are the dyadic interval lengths (``h[0] = Ts``); ``Ad0, Bd0`` the exact one-period ZOH matrices.
    """
    R, N, K = _partition(A, b)
    nR = len(R)
    Mx = np.zeros((N_X, N_X))
    mu = np.zeros(N_X)
    W = np.zeros((N_LEV, N_G, N_X))
    U = np.zeros(N_G)
    Uv = np.zeros(N_G)
    if nR == 0:
        return {"Mx": Mx, "mu": mu, "W": W, "U": U, "Uv": Uv}
    A_RR = A[np.ix_(R, R)]
    S_u = -np.linalg.solve(A_RR, b[R])
    S_K = -np.linalg.solve(A_RR, A[np.ix_(R, K)]) if K else np.zeros((nR, 0))
    V, blocks = _real_basis(A_RR)
    if np.linalg.cond(V) > _COND_MAX or any(lam.real >= 0.0 for lam, _ in blocks):
        return _fallback(A, G, on, h, R, N, K, S_u, S_K)
    Vinv = np.linalg.inv(V)
    Mx[:nR, R] = Vinv
    if K:
        Mx[:nR, K] = -Vinv @ S_K
    mu[:nR] = Vinv @ S_u
    # The guard sees the full eigenvectors: integrators follow as x_N = A_NR v / lambda.
    beta = Vinv @ Bd0[R]
    lags = _lag_vectors(beta, mu[:nR], Vinv @ Ad0[np.ix_(R, R)] @ V)  # one period in modal coordinates
    hh = h[:N_LEV]
    s_grid = np.linspace(0.0, 1.0, _NGRID)
    for j in range(N_G):
        if not on[j]:
            continue
        D = np.zeros((_NGRID, nR))  # level-0 chord deviation of the guard for a unit modal coordinate
        lips = []  # (columns, bound on |d/ds| of their 2-vector)
        for lam, idx in blocks:
            v = np.zeros(N_X, dtype=complex)
            v[R] = V[:, idx[0]] if len(idx) == 1 else V[:, idx[0]] + 1j * V[:, idx[1]]
            if N:
                v[N] = A[np.ix_(N, R)] @ v[R] / lam
            if len(idx) == 1:
                a = float(G[j] @ v.real)
                m0 = lam.real * h[0]
                W[:, j, idx[0]] = abs(a) * _phi_real(lam.real * hh)
                D[:, idx[0]] = a * (np.exp(m0 * s_grid) - 1.0 + s_grid * -np.expm1(m0))
                # d/ds = a (mu e^{mu s} - (e^mu - 1)) = a mu (e^{mu s} - mean of e^{mu s}), |.| <= |a mu| min(1, |mu|)
                lips.append((idx, abs(a * m0) * min(1.0, abs(m0))))
            else:
                a_re, a_im = float(G[j] @ v.real), float(G[j] @ v.imag)
                w = _pair_weight(lam, a_re, a_im, hh)
                W[:, j, idx[0]] = W[:, j, idx[1]] = w
                d_re, d_im, lip = _pair_dip(lam, a_re, a_im, float(h[0]), s_grid)
                D[:, idx[0]], D[:, idx[1]] = d_re, d_im
                lips.append((idx, lip))
        Uv[j] = _input_term(D, lips, lags, beta, W[0, j, :nR], blocks, h[0])
        U[j] = 2.0 * u_max * Uv[j] + 2.0 * tol[j]
    return {"Mx": Mx, "mu": mu, "W": W, "U": U, "Uv": Uv}


def _fallback(A: np.ndarray, G: np.ndarray, on: np.ndarray, h: np.ndarray, R: list[int], N: list[int],
              K: list[int], S_u: np.ndarray, S_K: np.ndarray) -> dict[str, np.ndarray]:
    """Physical coordinates ``xi = z_R``; ``W`` from the exact ``e^{At}`` on a grid plus a Lipschitz margin."""
    nR = len(R)
    Mx = np.zeros((N_X, N_X))
    mu = np.zeros(N_X)
    Mx[np.arange(nR), R] = 1.0
    if K:
        Mx[:nR, K] = -S_K
    mu[:nR] = S_u
    W = np.zeros((N_LEV, N_G, N_X))
    dyn = R + N
    A_D = A[np.ix_(dyn, dyn)]
    nrm = np.abs(A_D).sum(axis=1).max()  # ||A||_inf, for |d/dt Phi e_r|_inf
    for lev in range(N_LEV):
        hl = float(h[lev])
        step = expm(A_D * (hl / (_NGRID - 1)))
        phi = np.eye(len(dyn))
        rows = []
        for _ in range(_NGRID):
            rows.append(phi[:, :nR].copy())  # columns of the R states (z_N = 0)
            phi = phi @ step
        traj = np.stack(rows)  # grid x dyn x nR
        s = np.linspace(0.0, 1.0, _NGRID)
        for j in range(N_G):
            if not on[j]:
                continue
            f = np.einsum("d,tdr->tr", G[j, dyn], traj)
            d = f - (1.0 - s)[:, None] * f[:1] - s[:, None] * f[-1:]
            slope = hl * nrm * np.abs(G[j, dyn]).sum() * np.abs(traj).max() + np.abs(f[-1] - f[0])
            W[lev, j, :nR] = np.abs(d).max(axis=0) + 0.5 / (_NGRID - 1) * slope
    U = np.full(N_G, np.inf)  # never the fast path
    return {"Mx": Mx, "mu": mu, "W": W, "U": U, "Uv": U.copy()}
