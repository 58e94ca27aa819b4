"""Cost of the hybrid plant step (issue #13, item 1) against today's plant step, measured in the same run.

Prints ratios only (absolute times on a shared machine say little):

1. today's ZOH loop (the plant part of ``engine.run_case``: state in scalar locals, ``y = C x`` each step,
   stored) against the hybrid loop (``hybrid.step_cached`` with the state in scalar locals, then
   ``hybrid.force``, stored) in contact with ``L_a = 0``, no limit and no event; the target is at most
   1.10. Also through ``hybrid.step``, which reads the state back from the record every period;
2. the same with ``L_a = 0.24 mH`` and a 5 A limit (no event), and in free motion (no event);
3. one period with an event (touch, release) and one period where the no-event bound fails but no event
   happens, each against a fast period (replayed from saved states).

The loops are interleaved and each is timed ``--repeat`` times (thread CPU time, so that preemption by other
processes does not count); the ratios use the best time of each. Runs are short (the outputs stay in cache).

Usage: ``python benchmarks/bench_hybrid.py [--quick] [--repeat N]``
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numba
import numpy as np

from gripforce.params import SOFT, Gripper
from gripforce.plant import Plant, hybrid


@numba.njit(cache=True)
def zoh_loop(Ad: np.ndarray, Bd: np.ndarray, C: np.ndarray, u: np.ndarray, out: np.ndarray) -> float:
    """Today's plant as in engine.run_case: scalar locals, the same ZOH and output arithmetic."""
    a00, a01, a02, a03 = Ad[0, 0], Ad[0, 1], Ad[0, 2], Ad[0, 3]
    a10, a11, a12, a13 = Ad[1, 0], Ad[1, 1], Ad[1, 2], Ad[1, 3]
    a20, a21, a22, a23 = Ad[2, 0], Ad[2, 1], Ad[2, 2], Ad[2, 3]
    a30, a31, a32, a33 = Ad[3, 0], Ad[3, 1], Ad[3, 2], Ad[3, 3]
    b0, b1, b2, b3 = Bd[0], Bd[1], Bd[2], Bd[3]
    c0, c1, c2, c3 = C[0], C[1], C[2], C[3]
    x0 = 0.0
    x1 = 0.0
    x2 = 0.0
    x3 = 0.0
    for k in range(u.shape[0]):
        uk = u[k]
        x0, x1, x2, x3 = (
            b0 * uk + a00 * x0 + a01 * x1 + a02 * x2 + a03 * x3,
            b1 * uk + a10 * x0 + a11 * x1 + a12 * x2 + a13 * x3,
            b2 * uk + a20 * x0 + a21 * x1 + a22 * x2 + a23 * x3,
            b3 * uk + a30 * x0 + a31 * x1 + a32 * x2 + a33 * x3,
        )
        out[k] = c0 * x0 + c1 * x1 + c2 * x2 + c3 * x3
    return x0


@numba.njit(cache=True)
def hybrid_loop(p: np.void, s: np.void, u: np.ndarray, out: np.ndarray) -> int:
    """The hybrid plant as an engine would run it: the state cached in scalar locals (``step_cached``)."""
    x0, x1, x2, x3, x4, x5 = s.x[0], s.x[1], s.x[2], s.x[3], s.x[4], s.x[5]
    for k in range(u.shape[0]):
        x0, x1, x2, x3, x4, x5 = hybrid.step_cached(p, s, x0, x1, x2, x3, x4, x5, u[k])
        out[k] = hybrid.force(p, s)
    return s.ev_total


@numba.njit(cache=True)
def hybrid_loop_record(p: np.void, s: np.void, u: np.ndarray, out: np.ndarray) -> int:
    """The same through ``step``: the state read back from the record every period."""
    for k in range(u.shape[0]):
        hybrid.step(p, s, u[k])
        out[k] = hybrid.force(p, s)
    return s.ev_total


@numba.njit(cache=True)
def replay(p: np.void, s: np.void, saved: np.void, u: float, reps: int) -> int:
    """``reps`` times: restore the state, take one period (the restore is timed separately)."""
    acc = 0
    for _ in range(reps):
        s.x[:] = saved.x
        s.mode = saved.mode
        s.u = saved.u
        s.gv[:] = saved.gv
        s.quiet = saved.quiet
        s.fast = saved.fast
        s.bound[:] = saved.bound
        hybrid.step(p, s, u)
        acc += s.n_ev
    return acc


@numba.njit(cache=True)
def restore_only(s: np.void, saved: np.void, reps: int) -> int:
    acc = 0
    for _ in range(reps):
        s.x[:] = saved.x
        s.mode = saved.mode
        s.u = saved.u
        s.gv[:] = saved.gv
        s.quiet = saved.quiet
        s.fast = saved.fast
        s.bound[:] = saved.bound
        acc += s.mode
    return acc


def _copy(s: np.void) -> np.void:
    """A state record in its own buffer (numba writes through it)."""
    arr = np.empty(1, dtype=s.dtype)
    arr[0] = s
    return arr[0]


def _best(fn, repeat: int) -> float:
    """Best thread CPU time of ``repeat`` calls: on a shared machine wall time also counts preemption."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.thread_time()
        fn()
        best = min(best, time.thread_time() - t0)
    return best


def _grasp_input(n: int) -> np.ndarray:
    """A grasp-like command: 1 V preload, a 0.5 V multisine and +-0.2 V chatter (never releases)."""
    k = np.arange(n)
    return 1.0 + 0.5 * np.sin(2 * np.pi * 3.1e-4 * k) + 0.2 * np.where(k % 2 == 0, 1.0, -1.0)


def no_event_ratios(n: int, repeat: int) -> dict[str, float]:
    Ts = 1e-4
    g = Gripper()
    plant = Plant(gripper=g, workpiece=SOFT)
    Ad, Bd = plant.discretize(Ts)
    u = _grasp_input(n)
    out_a = np.empty(n)
    out_b = np.empty(n)
    cases = {
        "contact, L_a = 0": (g, 0.0, u),
        "contact, L_a = 0.24 mH, i_max = 5 A": (dataclasses.replace(g, L_a=0.24e-3, i_max=5.0), 0.0, u),
        "free motion, L_a = 0": (g, 10.0, np.full(n, 0.5)),  # a 10 m gap: never reached
    }
    res = {}
    for name, (gg, gap, uu) in cases.items():
        p = hybrid.build(gg, SOFT, gap, Ts)
        s0 = hybrid.initial_state(p)
        hybrid_loop(p, _copy(s0), uu[:10], out_b)
        # warm the hybrid state up to a steady grasp so the whole timed run is event-free
        s_warm = hybrid.initial_state(p)
        hybrid_loop(p, s_warm, uu, out_b)
        zoh_loop(Ad, Bd, plant.C, u[:10], out_a)
        hybrid_loop_record(p, _copy(s0), uu[:10], out_b)
        t_zoh = []
        t_hyb = []
        t_rec = []
        events = 0
        for _ in range(repeat):
            t_zoh.append(_best(lambda: zoh_loop(Ad, Bd, plant.C, u, out_a), 1))
            s = _copy(s_warm)
            ev0 = s["ev_total"]
            t_hyb.append(_best(lambda s=s, uu=uu, p=p: hybrid_loop(p, s, uu, out_b), 1))
            events += s["ev_total"] - ev0
            s = _copy(s_warm)
            t_rec.append(_best(lambda s=s, uu=uu, p=p: hybrid_loop_record(p, s, uu, out_b), 1))
        res[name + ", step_cached"] = min(t_hyb) / min(t_zoh)
        res[name + ", step (state in the record)"] = min(t_rec) / min(t_zoh)
        res[name + " (events in the timed runs)"] = float(events)
    return res


def event_ratios(reps: int, repeat: int) -> dict[str, float]:
    """Cost of one period with an event, and of one slow period without, against a fast period."""
    Ts = 1e-4
    g = Gripper()
    p = hybrid.build(g, SOFT, 0.002, Ts)
    u_push = 3.0
    # find the period of the touch, and a later period of release under a pull
    n = 2000
    u = np.r_[np.full(600, u_push), np.full(n - 600, -3.0)]
    r = hybrid.simulate(p, u)
    k_touch = int(np.floor(r["event_t_s"][0] / Ts))
    k_release = int(np.floor(r["event_t_s"][1] / Ts))
    states = {}
    s = hybrid.initial_state(p)
    for k in range(n):
        if k in (k_touch, k_release, k_touch - 50, 400):
            states[k] = _copy(s)
        hybrid.step(p, s, u[k])
    scratch = hybrid.initial_state(p)
    probes = {"fast (free motion, far from the surface)": (k_touch - 50, u_push),
              "touch": (k_touch, u_push), "release": (k_release, -3.0), "fast (contact)": (400, u_push)}
    t = {}
    for name, (k, uk) in probes.items():
        sv = states[k]
        replay(p, scratch, sv, uk, 10)
        restore_only(scratch, sv, 10)
        t_step = _best(lambda sv=sv, uk=uk: replay(p, scratch, sv, uk, reps), repeat)
        t_rest = _best(lambda sv=sv: restore_only(scratch, sv, reps), repeat)
        t[name] = max(t_step - t_rest, 1e-12) / reps
    # a slow period without an event: contact near F = 0 with the bound failing (g = 0, first period)
    p0 = hybrid.build(g, SOFT, 0.0, Ts)
    s0 = hybrid.initial_state(p0)
    replay(p0, scratch, s0, 1.0, 10)
    t_step = _best(lambda: replay(p0, scratch, s0, 1.0, reps), repeat)
    t_rest = _best(lambda: restore_only(scratch, s0, reps), repeat)
    t["slow, no event (g = 0, first period)"] = max(t_step - t_rest, 1e-12) / reps
    base = t["fast (contact)"]
    return {name: v / base for name, v in t.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer steps")
    ap.add_argument("--repeat", type=int, default=41)
    a = ap.parse_args()
    n = 50_000 if a.quick else 200_000
    print(f"hybrid step vs today's ZOH step, {n} steps, best of {a.repeat} interleaved runs (ratio, 1.0 = same):")
    for name, v in no_event_ratios(n, a.repeat).items():
        print(f"  {name:55s} {v:8.3f}")
    print("one period against a fast contact period (replayed from saved states):")
    for name, v in event_ratios(2_000 if a.quick else 20_000, max(5, a.repeat // 4)).items():
        print(f"  {name:55s} {v:8.2f}")


if __name__ == "__main__":
    main()
