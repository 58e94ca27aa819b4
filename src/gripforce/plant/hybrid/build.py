"""Build the parameter record of the hybrid plant, and its initial state (Python side; see step.py)."""

from __future__ import annotations

import math

import numpy as np

from gripforce.errors import ConfigError, ParameterError
from gripforce.params import Gripper, Workpiece, check_value
from gripforce.plant import Plant, zoh
from gripforce.plant.hybrid.bounds import mode_bounds
from gripforce.plant.hybrid.layout import (
    CONTACT,
    FREE,
    L_MAX,
    N_LEV,
    N_X,
    PARAM_DTYPE,
    STATE_DTYPE,
    VOLTAGE,
)
from gripforce.plant.hybrid.model import mode_dynamics, mode_guards, reachable_modes

__all__ = ["build", "initial_state"]

# |A h| on the finest dyadic level, in the balanced 1-norm: the Taylor series used there then converges to
# double precision in TAYLOR_ORDER = 12 terms ((1/4)^13 / 13! < 5e-18).
_THETA = 0.25


def _meta(unit: str, lo_open: bool) -> dict[str, object]:
    return {"unit": unit, "lo": 0.0, "hi": math.inf, "lo_open": lo_open, "hi_open": True, "why_lo": ""}


def _balanced_norm(A: np.ndarray) -> float:
    """The 1-norm of ``D^-1 A D`` for the diagonal ``D`` of powers of 2 that balances ``A``.

    Osborne's iteration, as LAPACK's ``gebal`` scales (without its permutations): each row and column pair is
    rescaled by a power of 2 until their off-diagonal norms agree within a factor 0.95. The plant's states mix
    metres, m/s and amperes, so the raw norm overstates ``|A h|`` by orders of magnitude and would ask for
    needless halvings; balancing is a similarity, so ``exp(A h)`` is unchanged and only the level count uses it.
    """
    B = np.array(A, dtype=float)
    if not np.any(B):
        return 0.0
    n = B.shape[0]
    converged = False
    while not converged:
        converged = True
        for i in range(n):
            c = float(np.abs(B[:, i]).sum() - abs(B[i, i]))
            r = float(np.abs(B[i, :]).sum() - abs(B[i, i]))
            if c == 0.0 or r == 0.0:
                continue
            f = 1.0
            while c < r / 2.0:
                c, r, f = c * 2.0, r / 2.0, f * 2.0
            while c >= r * 2.0:
                c, r, f = c / 2.0, r * 2.0, f / 2.0
            if (c + r) < 0.95 * (float(np.abs(B[:, i]).sum() + np.abs(B[i, :]).sum()) - 2.0 * abs(B[i, i])):
                converged = False
                B[:, i] *= f
                B[i, :] /= f
    return float(np.abs(B).sum(axis=0).max())


def build(gripper: Gripper, workpiece: Workpiece, gap_m: float, sample_period_s: float, *,
          u_max_V: float = 24.0) -> np.void:
    """The parameter record of the hybrid plant (spec §8) for one gripper, workpiece, gap and sample period.

    Parameters
    ----------
    gripper : Gripper
        Uses ``L_a`` [H] (0: current algebraic), ``i_max`` [A] (0: no current limit) and ``counts_per_rev``.
    workpiece : Workpiece
        The workpiece, at rest at t = 0.
    gap_m : float
        Gap g >= 0 [m] between the sensor face and the workpiece at t = 0.
    sample_period_s : float
        The period Ts [s] over which one :func:`gripforce.plant.hybrid.step` holds the input.
    u_max_V : float
        Amplifier voltage limit [V]; the step clips the held command to +-u_max_V (default 24 V).

    Returns
    -------
    numpy.void
        A record of :data:`gripforce.plant.hybrid.layout.PARAM_DTYPE` (a view of a one-element array).

    Raises
    ------
    ParameterError
        A bad gap, sample period or voltage limit (naming it), or a sample period so long that the plant's
        fastest mode needs more than ``L_MAX`` dyadic halvings.
    """
    if not isinstance(gripper, Gripper) or not isinstance(workpiece, Workpiece):
        raise ConfigError("build(gripper, workpiece, ...) takes a Gripper and a Workpiece")
    gap = check_value("hybrid.gap_m", gap_m, _meta("m", lo_open=False))
    Ts = check_value("hybrid.sample_period_s", sample_period_s, _meta("s", lo_open=True))
    u_max = check_value("hybrid.u_max_V", u_max_V, _meta("V", lo_open=True))
    g, w = gripper, workpiece
    arr = np.zeros(1, dtype=PARAM_DTYPE)
    p = arr[0]
    p["Ts"], p["gap"], p["u_max"], p["u_min"], p["i_max"], p["L_a"] = Ts, gap, u_max, -u_max, g.i_max, g.L_a
    p["has_L"] = int(g.L_a > 0.0)
    p["has_limit"] = int(g.i_max > 0.0)
    p["simple"] = int(g.L_a == 0.0 and g.i_max == 0.0)
    p["k_s"], p["b_s"], p["A_m"], p["R_a"] = g.k_s, g.b_s, g.A_m, g.R_a
    p["kv"], p["kf"] = g.k_e * g.n / g.r, g.n * g.k_t / g.r
    p["counts_per_rev"] = g.counts_per_rev
    p["enc_counts_per_m"] = g.counts_per_rev * g.n / (2.0 * math.pi * g.r)
    plant = Plant(gripper=g, workpiece=w)
    p["C"] = plant.C
    modes = reachable_modes(g)
    dyn = {m: mode_dynamics(g, w, m) for m in modes}
    rho = max(_balanced_norm(A) for A, _ in dyn.values())
    n_lev = max(0, math.ceil(math.log2(rho * Ts / _THETA))) if rho > 0.0 else 0
    if n_lev > L_MAX:
        ts_max = _THETA * 2.0**L_MAX / rho
        raise ParameterError("hybrid.sample_period_s", Ts, f"(0, {ts_max:.3g}] s for this gripper and workpiece",
                             f"the fastest mode needs |A h| <= {_THETA} within {L_MAX} halvings of Ts; use a shorter "
                             "sample period, or simulation.plant = 'linear' (spec §2, always in contact), whose "
                             "exact discretisation has no such limit")
    p["n_lev"] = n_lev
    h = Ts / 2.0 ** np.arange(N_LEV)
    p["h"] = h
    for m in modes:
        A, b = dyn[m]
        p["mode_ok"][m] = 1
        p["Ac"][m], p["bc"][m] = A, b
        simple_contact = (m == CONTACT + 2 * VOLTAGE) and g.L_a == 0.0
        for lev in range(n_lev + 1):
            if simple_contact:
                # Today's plant: the same call as Plant.discretize, so level 0 is bit for bit its (Ad, Bd).
                Ad4, Bd4 = zoh(plant.A, plant.B, float(h[lev]))
                Ad = np.eye(N_X)
                Ad[:4, :4] = Ad4
                Bd = np.zeros(N_X)
                Bd[:4] = Bd4
            else:
                Ad, Bd = zoh(A, b, float(h[lev]))
            p["Ad"][m, lev], p["Bd"][m, lev] = Ad, Bd
        gd = mode_guards(g, m)
        p["G"][m], p["gu"][m], p["g0"][m] = gd["G"], gd["gu"], gd["g0"]
        p["g_on"][m], p["g_kind"][m], p["tol"][m] = gd["on"], gd["kind"], gd["tol"]
        bd = mode_bounds(A, b, gd["G"], gd["on"], gd["tol"], p["Ad"][m, 0], p["Bd"][m, 0], h, u_max)
        p["Mx"][m], p["mu"][m], p["W"][m], p["U"][m], p["Uv"][m] = bd["Mx"], bd["mu"], bd["W"], bd["U"], bd["Uv"]
    return p


def initial_state(p: np.void) -> np.void:
    """The state at t = 0: everything at rest, ``X_r = -g``, voltage-driven, in contact iff ``g = 0``.

    With ``g = 0`` the sensor face touches the workpiece with ``F = 0``; the first input decides whether
    it pushes (contact goes on) or pulls (release at once).
    """
    if not isinstance(p, np.void) or p.dtype != PARAM_DTYPE:
        raise ConfigError("initial_state(p) takes a record built by gripforce.plant.hybrid.build")
    arr = np.zeros(1, dtype=STATE_DTYPE)
    s = arr[0]
    s["x"][0] = -p["gap"]
    s["mode"] = CONTACT if p["gap"] == 0.0 else FREE
    s["gv"][0] = 0.0 if p["gap"] == 0.0 else p["gap"]  # F = 0 in contact; the gap in free mode
    if p["has_limit"]:
        s["gv"][1] = s["gv"][2] = p["R_a"] * p["i_max"] if p["L_a"] == 0.0 else p["i_max"]
    s["quiet"] = 0  # the first period takes the slow path, which ends by computing the no-event bound
    return s
