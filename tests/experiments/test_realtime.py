"""``roboctl rt``'s body: a registered law behind the safety layer, paced by the wall clock."""

from __future__ import annotations

import math

import pytest

from roboctl.experiments.realtime import real_time_run, real_time_setup
from roboctl.experiments.scenario import ScenarioError
from roboctl.runtime.safety import SafetyController
from roboctl.runtime.timing import TIMING_KEYS


def test_real_time_run_returns_the_statistics_dictionary():
    summary = real_time_run("planar2", "pd_gravity", rate_hz=1000.0, duration_s=0.1)
    for key in TIMING_KEYS:
        assert key in summary
    assert set(summary["layers"]) == {"motion", "servo"}
    assert summary["layers"]["motion"]["rate_hz"] == 500.0
    assert summary["real_time"] is True
    # Executed plus skipped ticks are the run's 100 (how many are skipped depends on the load).
    assert summary["ticks"] + summary["deadline_misses"] == 100
    assert math.isfinite(summary["metrics"]["rms_joint_error_rad"])
    with pytest.raises(ValueError, match="tracks a tool reference"):
        real_time_run("panda", "hybrid", duration_s=0.1)


def test_real_time_setup_is_guarded_and_runs_the_motion_layer_at_most_500_hz():
    setup = real_time_setup("panda", "computed_torque", rate_hz=2000.0, duration_s=1.0)
    assert isinstance(setup.controller, SafetyController)
    assert setup.motion_rate_hz == 500.0
    assert setup.plant.timestep == pytest.approx(5e-4)  # one plant step per 2 kHz tick
    with pytest.raises(ScenarioError, match="duration"):
        real_time_setup("panda", "computed_torque", rate_hz=1000.0, duration_s=0.0005)
