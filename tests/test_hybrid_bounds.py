"""The no-event bounds (gripforce/hybrid/bounds.py) hold: a guard never leaves its chord by more than the bound.

The true guard trajectories come from scipy.linalg.expm of each mode's dynamics on a 2001-point grid; the
claims tested are those the step relies on to skip event location:
- over one interval of any dyadic level, ``max |g(t) - chord| <= sum_c W[lev, j, c] |xi_c|``;
- over BLOCK consecutive periods under any inputs with ``|u| <= u_max``, the same deviation in every period
  stays below ``U[j] + sum_c W[0, j, c] |xi_c|`` computed at the first period.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from gripforce.params import Gripper, Workpiece
from gripforce.plant import hybrid
from gripforce.plant.hybrid.layout import BLOCK, N_G, N_MODES

CASES = {
    "reference": (Gripper(), Workpiece()),
    "light, damped": (Gripper(), Workpiece(k_w=1e4, b_w=1000.0, m_w=0.01)),
    "L_a, limit, heavy": (Gripper(L_a=0.24e-3, i_max=5.0), Workpiece(k_w=100.0, b_w=100.0, m_w=1.0)),
    "limit": (Gripper(i_max=5.0), Workpiece(k_w=3e3, b_w=400.0, m_w=0.2)),
    "critically damped part": (Gripper(), Workpiece(k_w=1e3, b_w=20.0, m_w=0.1)),  # b_w^2 = 4 m_w k_w
}
NGRID = 2001


def _flows(p: np.void, m: int, h: float) -> np.ndarray:
    """``e^{[A b; 0 0] t}`` on the grid t = s h (NGRID x 7 x 7)."""
    Ahat = np.zeros((7, 7))
    Ahat[:6, :6] = p["Ac"][m]
    Ahat[:6, 6] = p["bc"][m]
    step = scipy.linalg.expm(Ahat * (h / (NGRID - 1)))
    out = np.empty((NGRID, 7, 7))
    out[0] = np.eye(7)
    for i in range(1, NGRID):
        out[i] = out[i - 1] @ step
    return out


def _deviation(p: np.void, m: int, j: int, flows: np.ndarray, x: np.ndarray, u: float) -> tuple[float, np.ndarray]:
    z = flows @ np.r_[x, u]  # NGRID x 7
    g = z[:, :6] @ p["G"][m, j] + p["gu"][m, j] * u + p["g0"][m, j]
    s = np.linspace(0.0, 1.0, NGRID)
    chord = (1.0 - s) * g[0] + s * g[-1]
    return float(np.abs(g - chord).max()), z[-1, :6]


def _random_state(rng: np.random.Generator, p: np.void, m: int) -> np.ndarray:
    x = np.array([rng.normal(0, 1e-2), rng.normal(0, 1e-2), rng.normal(0, 0.2), rng.normal(0, 0.2),
                  rng.normal(0, 1e-4), rng.normal(0, 3.0)])
    if m >> 1:  # at a current limit the current state is +-i_max
        x[5] = p["i_max"] if (m >> 1) == 1 else -p["i_max"]
    return x


def _xi(p: np.void, m: int, x: np.ndarray, u: float) -> np.ndarray:
    return p["Mx"][m] @ x - p["mu"][m] * u


@pytest.mark.parametrize("case", list(CASES))
def test_level_bounds_hold(case):
    g, w = CASES[case]
    p = hybrid.build(g, w, 0.002, 1e-4)
    rng = np.random.default_rng(list(CASES).index(case))
    ratios = []
    for m in range(N_MODES):
        if not p["mode_ok"][m]:
            continue
        for lev in sorted({0, int(p["n_lev"]) // 2, int(p["n_lev"])}):
            flows = _flows(p, m, float(p["h"][lev]))
            for _ in range(8):
                x = _random_state(rng, p, m)
                u = float(rng.uniform(-24.0, 24.0))
                xi = _xi(p, m, x, u)
                for j in range(N_G):
                    if not p["g_on"][m, j]:
                        continue
                    dev, _ = _deviation(p, m, j, flows, x, u)
                    bound = float(p["W"][m, lev, j] @ np.abs(xi))
                    scale = float(np.abs(p["G"][m, j]) @ np.abs(x)) + abs(p["gu"][m, j] * u)
                    assert dev <= bound * (1 + 1e-9) + 1e-13 * scale, (m, lev, j, dev, bound)
                    if dev > 1e-9 * scale:
                        ratios.append(bound / dev)
    assert ratios
    if case != "critically damped part":  # the modal bound is tight to within a small factor
        assert np.median(ratios) < 5.0, np.median(ratios)


@pytest.mark.parametrize("case", list(CASES))
def test_block_bound_holds_for_any_admissible_input(case):
    g, w = CASES[case]
    Ts = 1e-4
    p = hybrid.build(g, w, 0.002, Ts)
    rng = np.random.default_rng(7 + len(case))
    flows = {}
    for m in range(N_MODES):
        if not p["mode_ok"][m] or not np.all(np.isfinite(p["U"][m])):
            continue  # no fast path in this mode (the fallback), so no block bound to test
        flows[m] = _flows(p, m, Ts)
        for trial in range(3):
            x = _random_state(rng, p, m)
            # bang-bang and random inputs within the amplifier limit
            u_seq = (np.where(rng.random(BLOCK) < 0.5, -1.0, 1.0) * p["u_max"] if trial == 0
                     else rng.uniform(-p["u_max"], p["u_max"], BLOCK))
            xi = _xi(p, m, x, float(u_seq[0]))
            bounds = [float(p["U"][m, j] + p["W"][m, 0, j] @ np.abs(xi)) for j in range(N_G)]
            state_part = [float(2 * p["tol"][m, j] + p["W"][m, 0, j] @ np.abs(xi)) for j in range(N_G)]
            one_period = flows[m][-1]
            du_max = 0.0
            for k, u in enumerate(u_seq):
                du_max = max(du_max, abs(u - u_seq[0]))
                if k < 64 or k % 61 == 0 or k == BLOCK - 1:  # every period is propagated; these are checked
                    for j in range(N_G):
                        if p["g_on"][m, j]:
                            dev, _ = _deviation(p, m, j, flows[m], x, float(u))
                            assert dev <= bounds[j], (m, j, k, dev, bounds[j])  # any |u| <= u_max
                            scaled = state_part[j] + p["Uv"][m, j] * du_max  # the generic fast path's bound
                            assert dev <= scaled, (m, j, k, dev, scaled)
                x = (one_period @ np.r_[x, u])[:6]


def test_critically_damped_part_uses_the_fallback():
    g, w = CASES["critically damped part"]
    p = hybrid.build(g, w, 0.002, 1e-4)
    assert np.isinf(p["U"][hybrid.FREE]).all()  # no fast path in free mode: every period is checked
    assert np.isfinite(p["U"][hybrid.CONTACT]).all()


@pytest.mark.parametrize("case", ["reference", "light, damped", "L_a, limit, heavy"])
@pytest.mark.parametrize("Ts", [1e-4, 1e-3])
def test_block_bound_under_an_adversarial_input(case, Ts):
    # From the equilibrium for u = 0, the input history that maximises the force guard's chord deviation in
    # period n at the grid time t*: u_m = u_max sign(dev_t*[Ad^(n-1-m) Bd]). Its deviation is the history term
    # at full size for |du| <= u_max (half the bound's 2 u_max), so it tests how the bound was summed.
    g, w = CASES[case]
    p = hybrid.build(g, w, 0.002, Ts)
    m = hybrid.CONTACT
    flows = _flows(p, m, Ts)
    s = np.linspace(0.0, 1.0, NGRID)
    Gt = np.einsum("k,tkl->tl", p["G"][m, 0], flows[:, :6, :6])
    dev_rows = Gt - (1.0 - s)[:, None] * p["G"][m, 0] - s[:, None] * Gt[-1]  # chord deviation per state, NGRID x 6
    Ad, Bd = flows[-1][:6, :6], flows[-1][:6, 6]
    n = 60
    resp = np.empty((n, 6))
    v = Bd.copy()
    for k in range(n):  # resp[k] = Ad^k Bd
        resp[k] = v
        v = Ad @ v
    per_t = np.abs(dev_rows @ resp.T).sum(axis=1)
    t_star = int(per_t.argmax())
    signs = np.sign(dev_rows[t_star] @ resp.T)  # for lag k
    u_seq = p["u_max"] * signs[::-1]  # u_m with lag n-1-m
    x = np.zeros(6)
    for u in u_seq:
        x = (flows[-1] @ np.r_[x, u])[:6]
    dev, _ = _deviation(p, m, 0, flows, x, 0.0)  # period n, held input 0 (= the reference: no jump term)
    # xi = 0 at the start (the equilibrium for u = 0) and |du| <= u_max: the bound is Uv u_max (+ rounding)
    bound = float(p["Uv"][m, 0] * p["u_max"] + 2 * p["tol"][m, 0])
    assert dev >= 0.9 * per_t[t_star] * p["u_max"]  # the adversary did reach its target
    assert dev <= bound, (dev, bound)
    assert dev >= 0.3 * bound  # and the bound is not loose by more than the lags the adversary left out
