"""Numerically meaningful domains, documented size bounds, quantisation at tiny steps, and Python-API counts that
are refused rather than rounded (issue #11 items 4, 6, 7)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gripforce import limits
from gripforce.errors import ConfigError, ParameterError, short_repr
from gripforce.params import Box, Gripper, Workpiece
from gripforce.scenario import Protocol, Scenario, Sensor, SimulationConfig
from gripforce.simulate import simulate, simulate_batch

TINY = Protocol(identification_s=0.001, force_phase_s=0.001)


# ------------------------------------------------------------------------------------------ the band
@pytest.mark.parametrize("value", [1e-13, 5e-324, 1e13, 1e50, 1e308, 10**400])
def test_every_float_parameter_has_the_magnitude_band(value):
    # The band is [1e-12, 1e12] (documented in gripforce.params); R_a has no tighter domain of its own.
    with pytest.raises(ParameterError) as info:
        Gripper(R_a=value)
    assert info.value.field == "gripper.R_a" and "[1e-12, 1e+12] ohm" in str(info.value)


def test_zero_stays_allowed_where_it_was():
    assert Gripper(B_m=0.0).B_m == 0.0 and Workpiece(b_w=0.0).b_w == 0.0
    assert Sensor(quantization_N=0).quantization_N == 0
    with pytest.raises(ParameterError, match=r"0 or \[1e-12, 1e\+12\] N\*m\*s/rad"):
        Gripper(B_m=1e-20)


def test_band_on_signed_fields():
    assert Protocol(excitation_offset_V=-3.0).excitation_offset_V == -3.0
    for v in (-1e13, 1e-13, -1e-13):
        with pytest.raises(ParameterError, match=r"protocol\.excitation_offset_V"):
            Protocol(excitation_offset_V=v)


@pytest.mark.parametrize("field,lo,hi", [("k_w", 1e-3, 1e9), ("m_w", 1e-6, 1e3)])
def test_workpiece_physical_domains(field, lo, hi):
    # typed in from the Workpiece docstring: k_w in [1e-3, 1e9] N/m, m_w in [1e-6, 1e3] kg
    assert getattr(Workpiece(**{field: lo}), field) == lo and getattr(Workpiece(**{field: hi}), field) == hi
    for bad in (lo * (1 - 1e-9), hi * (1 + 1e-9)):
        with pytest.raises(ParameterError, match=f"workpiece.{field}"):
            Workpiece(**{field: bad})


def test_box_lies_in_the_workpiece_domains():
    assert Box(k_w_min=1e-3, k_w_max=1e9).k_w_max == 1e9
    with pytest.raises(ParameterError, match=r"box\.k_w_max"):
        Box(k_w_max=1e10)
    with pytest.raises(ParameterError, match=r"box\.b_w_min"):
        Box(b_w_min=-1.0)


def test_extreme_corners_of_the_domains_simulate_without_error():
    """Every combination of the extreme workpiece values with the extreme sensor stiffness packs and runs on the
    linear plant: the domains were chosen so that the plant stays invertible and its discretisation computable.
    The hybrid plant (the default) locates events on dyadic sub-steps of Ts, so the stiffest and lightest corners
    need a shorter Ts: it either runs or refuses with the sample period's valid range and the way out."""
    ran = refused = 0
    for k_w in (1e-3, 1e9):
        for m_w in (1e-6, 1e3):
            for b_w in (0.0, 1e6):
                for k_s in (1e-12, 1e9):
                    for plant in ("linear", "hybrid"):
                        sc = Scenario(protocol=TINY, workpiece=Workpiece(k_w=k_w, m_w=m_w, b_w=b_w),
                                      gripper=Gripper(k_s=k_s), simulation=SimulationConfig(plant=plant))
                        try:
                            res = simulate(scenario=sc)
                        except ParameterError as exc:
                            assert plant == "hybrid", exc
                            assert exc.field == "hybrid.sample_period_s" and "simulation.plant = 'linear'" in str(exc)
                            refused += 1
                            continue
                        ran += 1
                        assert res.termination in ("completed", "diverged", "force_limit", "saturated",
                                                   "estimator_diverged")
    assert ran >= 16 and ran + refused == 32  # every linear corner ran


# ------------------------------------------------------------------------------------------- sizes
def test_protocol_sample_bound_is_checked_before_allocation():
    # 10,000,000 samples (gripforce.limits): at Ts = 1e-4 s that is 1,000 s in all.
    ok = Scenario(protocol=Protocol(identification_s=1.0, force_phase_s=999.0))
    assert ok.protocol.force_phase_s == 999.0
    with pytest.raises(ParameterError) as info:
        Scenario(protocol=Protocol(identification_s=1.0, force_phase_s=999.0001))
    assert info.value.field == "protocol.force_phase_s" and "10,000,000 samples" in str(info.value)
    with pytest.raises(ParameterError, match=r"protocol\.identification_s"):
        Scenario(protocol=Protocol(identification_s=11.0, force_phase_s=0.0),  # 11,000,000 samples at 1 us
                 simulation=SimulationConfig(sample_period_s=1e-6))


def test_check_count_refuses_floats_bools_and_out_of_range():
    assert limits.check_count("n", 3) == 3 and limits.check_count("n", np.int64(4)) == 4
    for bad in (2.7, 3.0, True, "3", None, -1, limits.MAX_CASES + 1):
        with pytest.raises(ParameterError, match=r"^n = "):
            limits.check_count("n", bad)


def test_short_repr_bounds_the_echo():
    assert short_repr("x" * 10**6) == "'" + "x" * 57 + "..." + "x" * 18 + "'"  # 80 characters
    assert len(short_repr(list(range(10**5)))) == 80
    assert short_repr(10**5000) == "<an integer of 16610 bits>"
    assert short_repr(1.5) == "1.5"


# ----------------------------------------------------------------------------------- quantisation
@pytest.mark.parametrize("q", [1e-18, 1e-300, 5e-324])
def test_tiny_quantisation_is_refused_clearly(q):
    """Below the 1e-12 N band floor the step is refused (the engine's np.floor rounding would still be exact to a
    few ulp down to ~1e-300, but a subnormal step overflows y/q to inf and poisons the estimator)."""
    with pytest.raises(ParameterError) as info:
        Sensor(quantization_N=q)
    assert info.value.field == "sensor.quantization_N" and "0 or [1e-12, 1e+12] N" in str(info.value)


def test_smallest_quantisation_step_gives_the_unquantised_loop():
    """At q = 1e-12 N each sample moves by at most q/2 (plus an ulp of the force, ~2e-15 N at 10 N): the loop
    must end where the unquantised loop ends (it used to settle at 7.3 N when the rounding overflowed int64)."""
    base = simulate(scenario=Scenario())
    res = simulate(scenario=Scenario(sensor=Sensor(quantization_N=1e-12)))
    assert res.termination == "completed"
    assert abs(res.signals["y_true_N"][-1] - 10.0) < 1e-3  # the reference force, as the unquantised loop
    assert abs(res.signals["y_true_N"][-1] - base.signals["y_true_N"][-1]) < 1e-6


@pytest.mark.parametrize("q", [1e-12, 1e-6, 0.05, 0.5])
def test_quantised_measurement_is_a_multiple_of_the_step_within_half_a_step(q):
    """The definition of the ADC: y_meas = q * round(y_true / q), so |y_meas - y_true| <= q/2 (noise-free, no
    delay) and y_meas / q is an integer."""
    res = simulate(scenario=Scenario(controller="pi", sensor=Sensor(quantization_N=q)))
    y, ym = res.signals["y_true_N"], res.signals["y_meas_N"]
    assert np.all(np.abs(ym - y) <= q / 2 * (1 + 1e-9) + 4 * np.spacing(np.abs(y)))
    k = ym / q
    assert np.all(np.abs(k - np.round(k)) <= 1e-6 * np.maximum(1.0, np.abs(k)))


# ---------------------------------------------------------------------------------- Python API counts
@pytest.mark.parametrize("kwargs,field", [({"n_traces": 2.7}, "n_traces"), ({"n_traces": -1}, "n_traces"),
                                          ({"seed": 1.5}, "seed"), ({"seed": True}, "seed"), ({"seed": -3}, "seed")])
def test_simulate_batch_counts_are_not_coerced(kwargs, field):
    with pytest.raises(ParameterError, match=field):
        simulate_batch([Scenario(protocol=TINY)], **kwargs)


@pytest.mark.parametrize("case_index", [np.array([0.5]), np.array([True]), np.array([-1]), np.array([0, 1])])
def test_case_index_is_not_coerced(case_index):
    with pytest.raises(ConfigError, match="case_index"):
        simulate_batch([Scenario(protocol=TINY)], case_index=case_index)


def test_sensor_seed_is_an_integer():
    for bad in (1.5, 2.0, True, 2**63):
        with pytest.raises(ParameterError, match=r"sensor\.seed"):
            Sensor(seed=bad)


def test_domain_text_matches_the_check():
    """The printed domain is the one enforced: its end points are accepted, just outside them refused."""
    for cls, section in ((Gripper, "gripper"), (Workpiece, "workpiece"), (SimulationConfig, "simulation")):
        for f in dataclasses.fields(cls):
            if f.metadata.get("kind"):
                continue
            lo, hi = max(f.metadata["lo"], 0.0), min(f.metadata["hi"], 1e12)
            lo_ok = max(lo, 1e-12) if (f.metadata["lo_open"] or lo > 0) else 0.0
            assert getattr(cls(**{f.name: lo_ok}), f.name) == lo_ok
            assert getattr(cls(**{f.name: hi}), f.name) == hi or f.metadata["hi_open"]
            with pytest.raises(ParameterError, match=f"{section}.{f.name}"):
                cls(**{f.name: math.nextafter(hi, math.inf) if not f.metadata["hi_open"] else hi})
