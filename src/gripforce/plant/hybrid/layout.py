"""Record layouts and constants of the hybrid contact plant (spec §8, issue #13).

The parameters and the state are numpy structured scalars (record dtypes) with named fields and fixed-shape
sub-arrays, so that numba reads them by name at array-indexing speed and the same layouts map onto C structs.

State vector ``x`` (6 entries, SI):

- ``x[0] = X_r = x_r - g`` [m]: rack position relative to the contact point (the sensor face touches the
  resting workpiece at ``X_r = 0`` with zero compression); ``x_r`` is 0 at the start, so ``X_r(0) = -g``.
- ``x[1] = x_w`` [m], ``x[2] = v_r`` [m/s], ``x[3] = v_w`` [m/s]: as in spec §2, so the contact mode with
  ``L_a = 0`` has exactly the state ordering ``[x_r, x_w, v_r, v_w]`` of today's plant when ``g = 0``.
- ``x[4] = q`` [m]: sensor compression, a state in free mode only. In contact ``q = X_r - x_w`` and
  ``x[4]`` is not maintained.
- ``x[5] = i`` [A]: armature current, a state when ``L_a > 0``; in the current-limit modes it holds
  ``+-i_max``. With ``L_a = 0`` and no limit active it is not maintained (the current is algebraic).

Modes: ``mode = contact + 2 * electrical`` with contact in {0 free, 1 contact} and electrical in
{0 voltage-driven, 1 at the positive current limit, 2 at the negative current limit}.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "BLOCK",
    "CONTACT",
    "EV_LIMIT_NEG",
    "EV_LIMIT_OFF",
    "EV_LIMIT_POS",
    "EV_NAMES",
    "EV_RELEASE",
    "EV_TOUCH",
    "FAST_GENERIC",
    "FAST_NONE",
    "FAST_SIMPLE",
    "FREE",
    "LIM_NEG",
    "LIM_POS",
    "L_MAX",
    "MAX_EVENTS",
    "MODE_NAMES",
    "N_EV_REC",
    "N_G",
    "N_LEV",
    "N_MODES",
    "N_X",
    "PARAM_DTYPE",
    "STATE_DTYPE",
    "STATUS_OK",
    "STATUS_TOO_MANY_EVENTS",
    "TAYLOR_ORDER",
    "VOLTAGE",
]

N_X = 6  # state entries
N_MODES = 6
N_G = 3  # guard slots per mode: 0 contact (release or touch), 1 and 2 the current limit
L_MAX = 14  # finest dyadic level: Ts / 2^14
N_LEV = L_MAX + 1
TAYLOR_ORDER = 12  # Taylor terms on the finest level; |A h| <= 1/4 there, so the remainder is < 5e-18
BLOCK = 1024  # periods covered by one no-event bound (see bounds.py); its input term saturates by ~256
N_EV_REC = 8  # events recorded per period (more are counted, not recorded)
MAX_EVENTS = 64  # events allowed in one period before the step gives up locating (status flag)

FREE = 0
CONTACT = 1
VOLTAGE = 0
LIM_POS = 1
LIM_NEG = 2

EV_TOUCH = 1
EV_RELEASE = 2
EV_LIMIT_POS = 3
EV_LIMIT_NEG = 4
EV_LIMIT_OFF = 5
EV_NAMES = {EV_TOUCH: "touch", EV_RELEASE: "release", EV_LIMIT_POS: "limit+", EV_LIMIT_NEG: "limit-",
            EV_LIMIT_OFF: "limit off"}
MODE_NAMES = ("free", "contact", "free, i = +i_max", "contact, i = +i_max", "free, i = -i_max",
              "contact, i = -i_max")

FAST_NONE = 0
FAST_SIMPLE = 1  # today's 4-state plant in contact (L_a = 0, no limit)
FAST_GENERIC = 2

STATUS_OK = 0
STATUS_TOO_MANY_EVENTS = 1

PARAM_DTYPE = np.dtype(
    [
        ("Ts", np.float64),  # sample period [s]
        ("gap", np.float64),  # initial gap g [m]
        ("u_max", np.float64),  # amplifier voltage limit [V]; the held command is clipped to +-u_max
        ("u_min", np.float64),  # -u_max
        ("i_max", np.float64),  # current limit [A] (0: none)
        ("L_a", np.float64),  # armature inductance [H]
        ("has_L", np.int64),  # 1 if L_a > 0 (current is a state)
        ("has_limit", np.int64),  # 1 if i_max > 0
        ("simple", np.int64),  # 1 if L_a = 0 and no limit: the contact mode is today's 4-state plant
        ("n_lev", np.int64),  # finest dyadic level used, <= L_MAX
        ("h", np.float64, (N_LEV,)),  # dyadic sub-step lengths Ts / 2^l [s]
        ("k_s", np.float64),
        ("b_s", np.float64),
        ("A_m", np.float64),
        ("R_a", np.float64),
        ("kv", np.float64),  # back-EMF per finger speed, k_e n / r [V*s/m]
        ("kf", np.float64),  # finger force per ampere, n k_t / r [N/A]
        ("counts_per_rev", np.int64),
        ("enc_counts_per_m", np.float64),  # counts_per_rev * n / (2 pi r)
        ("C", np.float64, (4,)),  # contact force map of spec §2 (Plant.C)
        ("mode_ok", np.int64, (N_MODES,)),  # 1 if the mode is reachable and built
        ("Ac", np.float64, (N_MODES, N_X, N_X)),  # continuous dynamics dx/dt = Ac x + bc u
        ("bc", np.float64, (N_MODES, N_X)),
        ("Ad", np.float64, (N_MODES, N_LEV, N_X, N_X)),  # exact ZOH over h[l]
        ("Bd", np.float64, (N_MODES, N_LEV, N_X)),
        ("G", np.float64, (N_MODES, N_G, N_X)),  # guard g = G x + gu u + g0, >= 0 inside the mode
        ("gu", np.float64, (N_MODES, N_G)),
        ("g0", np.float64, (N_MODES, N_G)),
        ("g_on", np.int64, (N_MODES, N_G)),
        ("g_kind", np.int64, (N_MODES, N_G)),  # event kind (EV_*) when the guard falls below -tol
        ("tol", np.float64, (N_MODES, N_G)),
        ("Mx", np.float64, (N_MODES, N_X, N_X)),  # modal coordinates xi = Mx x - mu u (bounds.py)
        ("mu", np.float64, (N_MODES, N_X)),
        ("W", np.float64, (N_MODES, N_LEV, N_G, N_X)),  # dip weights per level, guard, modal coordinate
        ("U", np.float64, (N_MODES, N_G)),  # input and rounding term of the BLOCK-period bound, |du| <= 2 u_max
        ("Uv", np.float64, (N_MODES, N_G)),  # its input part per volt of |du| (the generic fast path scales it)
    ]
)

STATE_DTYPE = np.dtype(
    [
        ("x", np.float64, (N_X,)),  # continuous state at the end of the last period
        ("mode", np.int64),
        ("u", np.float64),  # held command of the last period after clipping [V]
        # guard values at the end of the last period (gv[0] is C x in contact); not kept up to date by the fast
        # path of today's plant, whose only guard is F: the slow path and the bound refresh recompute them
        ("gv", np.float64, (N_G,)),
        ("F", np.float64),  # sensor force output [N], >= 0
        ("quiet", np.int64),  # periods left on the bound: > 0 today's plant, < 0 generic, 0 none (slow path)
        ("fast", np.int64),  # which fast path the bound serves: FAST_SIMPLE, FAST_GENERIC or FAST_NONE
        ("bound", np.float64, (N_G,)),  # no-event bound per guard for any |u| <= u_max (bounds.py)
        ("bound_x", np.float64, (N_G,)),  # its state and rounding part (the generic path adds Uv * du_max)
        ("u_ref", np.float64),  # the held input when the bound was computed [V]
        ("du_max", np.float64),  # the largest |u - u_ref| since [V]
        ("n_ev", np.int64),  # events in the last period (may exceed N_EV_REC)
        ("ev_t", np.float64, (N_EV_REC,)),  # their times from the start of that period [s]
        ("ev_kind", np.int64, (N_EV_REC,)),
        ("ev_total", np.int64),  # events since the start
        ("status", np.int64),
        ("x0", np.float64, (N_X,)),  # scratch: state at the start of the period
        ("xn", np.float64, (N_X,)),  # scratch: state at the end of a sub-interval
        ("gn", np.float64, (N_G,)),  # scratch: guard values there
        ("xi", np.float64, (N_X,)),  # scratch: modal coordinates (bounds.py)
        ("tay", np.float64, (TAYLOR_ORDER + 1, N_X)),  # scratch: Taylor coefficients of x
        ("gc", np.float64, (N_G, TAYLOR_ORDER + 1)),  # scratch: Taylor coefficients of the guards
    ]
)
