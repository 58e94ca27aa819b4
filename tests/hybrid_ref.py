"""An independent reference for the hybrid plant: spec §8 integrated by scipy's solve_ivp with event location.

Nothing here uses gripforce.plant.hybrid: the equations are typed in again from /work/shared/spec/model.md §8 in
absolute coordinates (x_r from the start, q its own state in both modes: dq/dt = v_r - v_w in contact), the
modes switch on solve_ivp's terminal events (located by its root finder on the dense output, at rtol 1e-12),
and the current limit follows the amplifier model stated in docs/contact.md (the spec leaves that choice
open): at the limit the current is held at +-i_max, and the limit ends when the voltage-driven current would
move back inside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from gripforce.params import Gripper, Workpiece

RTOL = 1e-12


@dataclass
class RefResult:
    """Samples at ``t = k Ts`` (k = 0..n) and the events ``(time [s], name)``."""

    t: np.ndarray
    force: np.ndarray  # sensor force [N]
    current: np.ndarray  # armature current [A]
    x: np.ndarray  # (n+1, 6): x_r, x_w, v_r, v_w, q, i
    contact: np.ndarray  # bool per sample
    events: list[tuple[float, str]]


def reference(g: Gripper, w: Workpiece, gap: float, Ts: float, u: np.ndarray) -> RefResult:
    """Hold ``u[k]`` [V] on ``[k Ts, (k+1) Ts)`` from rest, with the gap ``gap`` [m] at t = 0."""
    M = g.m_r + (g.n / g.r) ** 2 * g.J_m
    B_lump = g.b_r + (g.n / g.r) ** 2 * (g.B_m + g.k_t * g.k_e / g.R_a)
    B_mech = g.b_r + (g.n / g.r) ** 2 * g.B_m
    K_u = g.A_m * g.n * g.k_t / (g.r * g.R_a)
    kf = g.n * g.k_t / g.r
    kv = g.k_e * g.n / g.r
    L_a, i_max = g.L_a, g.i_max
    atol = np.array([1e-17, 1e-17, 1e-14, 1e-14, 1e-17, 1e-13])
    n = len(u)
    xs = np.zeros((n + 1, 6))
    F = np.zeros(n + 1)
    cur = np.zeros(n + 1)
    in_contact = np.zeros(n + 1, dtype=bool)
    events: list[tuple[float, str]] = []
    y = np.zeros(6)
    mode = {"contact": gap == 0.0, "elec": 0}  # elec: 0 voltage-driven, +1 / -1 at the current limit
    in_contact[0] = mode["contact"]

    def force(y: np.ndarray, contact: bool) -> float:
        return g.k_s * y[4] + g.b_s * (y[2] - y[3]) if contact else 0.0

    def current(y: np.ndarray, uk: float, elec: int) -> float:
        if elec:
            return elec * i_max
        return y[5] if L_a > 0.0 else (g.A_m * uk - kv * y[2]) / g.R_a

    def rhs(t: float, y: np.ndarray, uk: float, contact: bool, elec: int) -> np.ndarray:
        Fc = force(y, contact)
        di = 0.0
        if elec:
            f_m = kf * elec * i_max - B_mech * y[2]
        elif L_a == 0.0:
            f_m = K_u * uk - B_lump * y[2]
        else:
            f_m = kf * y[5] - B_mech * y[2]
            di = (g.A_m * uk - g.R_a * y[5] - kv * y[2]) / L_a
        dq = y[2] - y[3] if contact else -g.k_s / g.b_s * y[4]
        return np.array([y[2], y[3], (f_m - Fc) / M, (Fc - w.k_w * y[1] - w.b_w * y[3]) / w.m_w, dq, di])

    def guards(uk: float, contact: bool, elec: int) -> list[tuple[str, object, int]]:
        out: list[tuple[str, object, int]] = []
        if contact:
            out.append(("release", lambda t, y, *_: force(y, True), -1))
        else:
            out.append(("touch", lambda t, y, *_: y[0] - y[4] - y[1] - gap, +1))
        if i_max > 0.0:
            if elec == 0 and L_a == 0.0:
                out.append(("limit+", lambda t, y, *_: (g.A_m * uk - kv * y[2]) / g.R_a - i_max, +1))
                out.append(("limit-", lambda t, y, *_: (g.A_m * uk - kv * y[2]) / g.R_a + i_max, -1))
            elif elec == 0:
                out.append(("limit+", lambda t, y, *_: y[5] - i_max, +1))
                out.append(("limit-", lambda t, y, *_: y[5] + i_max, -1))
            elif elec == 1:
                out.append(("limit off", lambda t, y, *_: g.A_m * uk - g.R_a * i_max - kv * y[2], -1))
            else:
                out.append(("limit off", lambda t, y, *_: g.A_m * uk + g.R_a * i_max - kv * y[2], +1))
        return out

    def switch(name: str, y: np.ndarray) -> None:
        if name in ("touch", "release"):
            mode["contact"] = name == "touch"
            y[4] = y[0] - y[1] - gap  # q is continuous: the face is on the surface at both events
        elif name == "limit+":
            mode["elec"], y[5] = 1, i_max
        elif name == "limit-":
            mode["elec"], y[5] = -1, -i_max
        else:
            mode["elec"] = 0

    for k in range(n):
        uk = float(u[k])
        t, t1 = k * Ts, (k + 1) * Ts
        if i_max > 0.0:  # a new held input can move the amplifier across its limit at once
            d = g.A_m * uk - kv * y[2]
            if L_a == 0.0:
                new = 1 if d > g.R_a * i_max else (-1 if d < -g.R_a * i_max else 0)
                if new != mode["elec"]:
                    events.append((t, "limit+" if new == 1 else ("limit-" if new == -1 else "limit off")))
                    mode["elec"] = new
                    if new:
                        y[5] = new * i_max
            elif (mode["elec"] == 1 and d - g.R_a * i_max < 0.0) or (mode["elec"] == -1 and d + g.R_a * i_max > 0.0):
                events.append((t, "limit off"))
                mode["elec"] = 0
        for _ in range(1000):
            if t >= t1:
                break
            evs = guards(uk, mode["contact"], mode["elec"])
            fns = []
            for _, fn, direction in evs:
                fn.terminal = True
                fn.direction = direction
                fns.append(fn)
            sol = solve_ivp(rhs, (t, t1), y, method="DOP853", rtol=RTOL, atol=atol, events=fns,
                            args=(uk, mode["contact"], mode["elec"]))
            if sol.status == 1:
                te, i = min((te[0], i) for i, te in enumerate(sol.t_events) if len(te))
                y = sol.y_events[i][0].copy()
                switch(evs[i][0], y)
                events.append((float(te), evs[i][0]))
                t = float(te)
            else:
                y = sol.y[:, -1].copy()
                t = t1
        xs[k + 1] = y
        F[k + 1] = force(y, mode["contact"])
        cur[k + 1] = current(y, uk, mode["elec"])
        in_contact[k + 1] = mode["contact"]
    return RefResult(t=np.arange(n + 1) * Ts, force=F, current=cur, x=xs, contact=in_contact, events=events)


EVENT_NAMES = {"touch": 1, "release": 2, "limit+": 3, "limit-": 4, "limit off": 5}  # gripforce.plant.hybrid EV_*


def random_input(rng: np.random.Generator, n: int) -> np.ndarray:
    """Piecewise-constant commands [V]: a push (2..24 V), a hold (0.2..2 V), a pull (-24..-1 V), repeated;
    each held for 3..25 ms at Ts = 1e-4 s (30..250 samples)."""
    u = np.empty(n)
    k = 0
    phase = 0
    while k < n:
        d = int(rng.integers(30, 250))
        lo, hi = [(2.0, 24.0), (0.2, 2.0), (-24.0, -1.0)][phase % 3]
        u[k:k + d] = rng.uniform(lo, hi)
        k += d
        phase += 1
    return u
