"""Parameter containers: validation of every field, presets, the known box (spec §2–§3)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from gripforce.errors import ParameterError
from gripforce.params import HARD, KNOWN_BOX, SOFT, Box, Gripper, Workpiece

# Field lists and domains typed in from spec §2–§3: every physical parameter is positive, except the
# frictions/dampings B_m, b_r, b_w, which may be zero (B_m = 0 is even the reference value). Issue #13 adds
# L_a and i_max, where 0 means "neglected" and "no limit", and the integer counts_per_rev (tests/test_hybrid_model.py).
GRIPPER_FIELDS = ["A_m", "R_a", "k_t", "k_e", "J_m", "B_m", "n", "r", "m_r", "b_r", "k_s", "b_s", "L_a", "i_max"]
WORKPIECE_FIELDS = ["m_w", "k_w", "b_w"]
ZERO_ALLOWED = {("gripper", "B_m"), ("gripper", "b_r"), ("workpiece", "b_w"), ("gripper", "L_a"), ("gripper", "i_max")}

ALL_FIELDS = [(Gripper, "gripper", f) for f in GRIPPER_FIELDS] + [(Workpiece, "workpiece", f) for f in WORKPIECE_FIELDS]
FIELD_IDS = [f"{sec}.{name}" for _, sec, name in ALL_FIELDS]

BAD_NUMBERS = [math.nan, math.inf, -math.inf, -1.0, -1e-300]
BAD_TYPES = ["1.0", "abc", True, False, None, [1.0], 1 + 0j]


# Domains (issue #11: numerically and physically meaningful ranges): every float parameter is 0 or of magnitude in
# [1e-12, 1e12]; the workpiece has physical ranges (k_w in [1e-3, 1e9] N/m, m_w in [1e-6, 1e3] kg, b_w up to
# 1e6 N*s/m) and the sensor stiffness k_s is at most 1e9 N/m.
SPECIAL_DOMAINS = {("gripper", "k_s"): "[1e-12, 1e+09]", ("workpiece", "m_w"): "[1e-06, 1000]",
                   ("workpiece", "k_w"): "[0.001, 1e+09]", ("workpiece", "b_w"): "0 or [1e-12, 1e+06]"}
VALID_RANGE = {("gripper", "k_s"): (1e-12, 1e9), ("workpiece", "m_w"): (1e-6, 1e3),
               ("workpiece", "k_w"): (1e-3, 1e9), ("workpiece", "b_w"): (1e-12, 1e6)}


def _expected_domain(section: str, name: str) -> str:
    if (section, name) in SPECIAL_DOMAINS:
        return SPECIAL_DOMAINS[(section, name)]
    return "0 or [1e-12, 1e+12]" if (section, name) in ZERO_ALLOWED else "[1e-12, 1e+12]"


def test_field_lists_are_complete():
    # spec §2/§3: the gripper has these 12 parameters, plus L_a, i_max and counts_per_rev (issue #13); the
    # workpiece 3.
    assert set(Gripper.field_names()) == set(GRIPPER_FIELDS) | {"counts_per_rev"}
    assert set(Workpiece.field_names()) == set(WORKPIECE_FIELDS)


def test_reference_gripper_defaults():
    # spec §3 table, reference gripper.
    g = Gripper()
    expected = dict(
        A_m=1.0, R_a=2.32, k_t=0.0234, k_e=0.0234, J_m=1.13e-6, B_m=0.0, n=10.0, r=0.01, m_r=0.3, b_r=5.0,
        k_s=5e4, b_s=20.0, L_a=0.0, i_max=0.0, counts_per_rev=0,
    )  # fmt: skip
    assert g.to_dict() == expected


@pytest.mark.parametrize(("cls", "section", "name"), ALL_FIELDS, ids=FIELD_IDS)
@pytest.mark.parametrize("value", BAD_NUMBERS, ids=["nan", "inf", "-inf", "neg", "tiny-neg"])
def test_bad_number_rejected(cls, section, name, value):
    with pytest.raises(ParameterError) as info:
        cls(**{name: value})
    err = info.value
    msg = str(err)
    assert err.field == f"{section}.{name}"
    assert f"{section}.{name}" in msg  # names the field
    assert repr(value) in msg  # names the value
    assert _expected_domain(section, name) in msg  # names the domain
    assert err.domain in msg


@pytest.mark.parametrize(("cls", "section", "name"), ALL_FIELDS, ids=FIELD_IDS)
@pytest.mark.parametrize("value", BAD_TYPES, ids=["str-num", "str", "True", "False", "None", "list", "complex"])
def test_wrong_type_rejected(cls, section, name, value):
    with pytest.raises(ParameterError) as info:
        cls(**{name: value})
    msg = str(info.value)
    assert f"{section}.{name}" in msg
    assert repr(value) in msg
    assert _expected_domain(section, name) in msg


@pytest.mark.parametrize(("cls", "section", "name"), ALL_FIELDS, ids=FIELD_IDS)
def test_zero_only_where_domain_allows(cls, section, name):
    if (section, name) in ZERO_ALLOWED:
        obj = cls(**{name: 0.0})
        assert getattr(obj, name) == 0.0
        obj = cls(**{name: 0})  # an int zero too
        assert getattr(obj, name) == 0.0
    else:
        with pytest.raises(ParameterError) as info:
            cls(**{name: 0.0})
        assert f"{section}.{name}" in str(info.value)


@pytest.mark.parametrize(("cls", "section", "name"), ALL_FIELDS, ids=FIELD_IDS)
def test_valid_values_accepted_and_ints_become_floats(cls, section, name):
    obj = cls(**{name: 3})
    v = getattr(obj, name)
    assert v == 3.0
    assert type(v) is float
    lo, hi = VALID_RANGE.get((section, name), (1e-12, 1e12))
    assert getattr(cls(**{name: lo}), name) == lo
    assert getattr(cls(**{name: hi}), name) == hi


def test_b_s_zero_mentions_relative_degree():
    # spec §2: relative degree 1 only if b_s > 0; b_s = 0 makes the equivalent control (29) undefined.
    with pytest.raises(ParameterError) as info:
        Gripper(b_s=0.0)
    msg = str(info.value)
    assert "gripper.b_s" in msg
    assert "relative degree" in msg


@pytest.mark.parametrize(("cls", "section", "name"), ALL_FIELDS, ids=FIELD_IDS)
def test_replace_revalidates(cls, section, name):
    obj = cls()
    with pytest.raises(ParameterError) as info:
        dataclasses.replace(obj, **{name: -2.0})
    assert f"{section}.{name}" in str(info.value)
    with pytest.raises(ParameterError):
        dataclasses.replace(obj, **{name: math.nan})
    ok = dataclasses.replace(obj, **{name: 7.5})
    assert getattr(ok, name) == 7.5


@pytest.mark.parametrize(("cls", "section", "name"), ALL_FIELDS, ids=FIELD_IDS)
def test_frozen(cls, section, name):
    obj = cls()
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(obj, name, 1.0)


def test_parameter_error_is_value_error():
    with pytest.raises(ValueError):
        Workpiece(k_w=-1.0)


def test_presets():
    # spec §3: m_w = 0.1 kg, b_w = 100 N*s/m for both; k_w soft 500, hard 5000 N/m.
    assert (SOFT.k_w, SOFT.b_w, SOFT.m_w) == (500.0, 100.0, 0.1)
    assert (HARD.k_w, HARD.b_w, HARD.m_w) == (5000.0, 100.0, 0.1)
    assert Workpiece.soft() == SOFT
    assert Workpiece.hard() == HARD
    assert Workpiece() == SOFT  # the default workpiece is the soft one (params.py docstring)


def test_known_box():
    # spec §3 "known box": k_w in [100, 1e4] N/m, b_w in [100, 1000] N*s/m (from the paper).
    assert (KNOWN_BOX.k_w_min, KNOWN_BOX.k_w_max) == (100.0, 1e4)
    assert (KNOWN_BOX.b_w_min, KNOWN_BOX.b_w_max) == (100.0, 1000.0)
    corners = {(w.k_w, w.b_w) for w in KNOWN_BOX.corners()}
    assert corners == {(100.0, 100.0), (100.0, 1000.0), (1e4, 100.0), (1e4, 1000.0)}
    assert KNOWN_BOX.contains(SOFT)
    assert KNOWN_BOX.contains(HARD)
    assert not KNOWN_BOX.contains(Workpiece(k_w=50.0))
    assert not KNOWN_BOX.contains(Workpiece(b_w=1001.0))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"k_w_min": -1.0},
        {"b_w_max": math.nan},
        {"k_w_max": math.inf},
        {"b_w_min": "1"},
        {"k_w_min": True},
        {"k_w_min": 200.0, "k_w_max": 100.0},
        {"b_w_min": 2000.0},
    ],
)
def test_box_validation(kwargs):
    with pytest.raises(ParameterError) as info:
        Box(**kwargs)
    assert str(info.value).startswith("box.")
