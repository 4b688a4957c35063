"""Hypothesis properties of the safety layer's torque limiter."""

from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from roboctl.models import load_robot
from roboctl.runtime.safety import SafetyController
from roboctl.runtime.safety_events import SafetyState
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.types import JointReference, RobotState

from .test_safety import Scripted

PANDA = load_robot("panda")
TAU_MAX = PANDA.limits.torque_max
STATE = RobotState(t=0.0, q=PANDA.home, v=np.zeros(7))
REF = JointReference(t=0.0, q=PANDA.home, v=np.zeros(7), a=np.zeros(7))
#: Rounding of ``last ± rate·dt`` [N·m]: a few ulps of torques below 100 N·m.
ROUNDING = 1e-12


def guarded(rate_limited: bool) -> tuple[Scripted, SafetyController]:
    inner = Scripted(7)
    limits = SafetyLimits.from_model(PANDA)
    if not rate_limited:
        limits = dataclasses.replace(limits, torque_rate_max=np.inf)
    safety = SafetyController(inner, PANDA, limits)
    safety.reset(STATE)
    return inner, safety


def unit_torques(low: float, high: float):
    return arrays(np.float64, 7, elements=st.floats(low, high))


@given(unit_torques(-1.0, 1.0))
def test_a_command_inside_the_limits_passes_unchanged(fraction):
    inner, safety = guarded(rate_limited=False)
    inner.tau = fraction * TAU_MAX
    out = safety.compute(STATE._replace(t=1e-3), REF).tau
    np.testing.assert_array_equal(out, inner.tau)


@given(unit_torques(-1e6, 1e6))
def test_a_command_outside_the_limits_comes_out_inside(fraction):
    inner, safety = guarded(rate_limited=False)
    inner.tau = fraction * TAU_MAX
    out = safety.compute(STATE._replace(t=1e-3), REF).tau
    assert np.all(np.abs(out) <= TAU_MAX)  # exact: the output is one of the bounds
    inside = np.abs(inner.tau) <= TAU_MAX
    np.testing.assert_array_equal(out[inside], inner.tau[inside])
    np.testing.assert_array_equal(out[~inside], np.sign(inner.tau[~inside]) * TAU_MAX[~inside])


@settings(max_examples=50)
@given(
    st.lists(
        st.one_of(unit_torques(-3.0, 3.0), st.just(np.full(7, np.nan))), min_size=2, max_size=40
    )
)
def test_the_torque_rate_never_exceeds_its_limit(sequence):
    """Over random commands (some beyond the limits, some NaN, which trips into the hold)
    every output is finite, saturated, and within rate·dt of the one before."""
    inner, safety = guarded(rate_limited=True)
    step = PANDA.limits.torque_rate_max * safety.control_period
    previous = np.minimum(np.maximum(PANDA.gravity(PANDA.home), -TAU_MAX), TAU_MAX)
    for k, fraction in enumerate(sequence, start=1):
        inner.tau = fraction * TAU_MAX
        out = safety.compute(STATE._replace(t=k * 1e-3), REF).tau
        assert np.isfinite(out).all()
        assert np.all(np.abs(out) <= TAU_MAX)
        assert np.all(np.abs(out - previous) <= step + ROUNDING)
        previous = out
    tripped = any(np.isnan(f).any() for f in sequence)
    assert (safety.mode is not SafetyState.ARMED) == tripped
