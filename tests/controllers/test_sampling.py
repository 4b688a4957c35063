"""Task-space defaults sized to the arm and the control period (``roboctl.controllers.sampling``).

The hybrid law's gains were tuned on the Panda, whose tool turns about axes carrying the
motors' rotor inertia (its lightest rotational inertia 90 g·m²). The UR5's and the iiwa's
files carry none (0.13 and 1 g·m²): there the Panda's rotational damping alone has
``dt·λ(J M⁻¹ Jᵀ D) = 75`` at 1 kHz, far past the sampled loop's limit of 2, and the press task
tripped the velocity guard within a few ticks. The claims checked here are the linear ones at
home (each block of ``J M⁻¹ Jᵀ`` with its gain, the whole within twice a block), then the
press itself on those arms.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

from roboctl.controllers.sampling import DAMPING_RATE_MAX, FREQUENCY_MAX, task_inverse_inertias
from roboctl.controllers.task_space.cartesian_impedance import CartesianImpedanceGains
from roboctl.controllers.task_space.hybrid_force_position import HybridGains
from roboctl.experiments.scenario import Scenario, run_scenario
from roboctl.models import robot_description
from roboctl.models.description import RobotDescription
from roboctl.models.robot_model import RobotModel

from ..models.test_robot_corpus import ROBOTS

FILES = {
    "ur3_file": ROBOTS / "ur_description/urdf/ur3_robot.urdf",
    "xarm7_file": ROBOTS / "xarm_description/urdf/xarm7.urdf",
}
ARMS = ("panda", "ur5", "iiwa14", *FILES)
DT = 1e-3


def model_of(name: str) -> RobotModel:
    if name in FILES:
        return RobotDescription.from_file(FILES[name]).build_model()
    return robot_description(name).build_model()


def fastest(model: RobotModel, linear: float, angular: float) -> float:
    """``λ_max(J M⁻¹ Jᵀ G)`` at home for ``G = diag(linear·I₃, angular·I₃)``."""
    jacobian = model.frame_jacobian_world(model.home)
    inverse = jacobian @ np.linalg.solve(model.mass_matrix(model.home), jacobian.T)
    gain = np.diag([linear] * 3 + [angular] * 3)
    return float(np.max(np.linalg.eigvals(inverse @ gain).real))


def test_the_panda_keeps_the_gains_it_was_tuned_with():
    model = model_of("panda")
    assert HybridGains.defaults(model, control_period=DT) == HybridGains()
    capped = CartesianImpedanceGains.defaults(model, control_period=DT)
    plain = CartesianImpedanceGains.defaults(model)
    np.testing.assert_array_equal(capped.stiffness, plain.stiffness)
    np.testing.assert_array_equal(capped.nullspace_damping, plain.nullspace_damping)


def test_the_panda_tuned_damping_was_past_the_sampling_limit_on_the_ur5():
    # The Panda's hybrid gains on the UR5's file: the fault this module removes.
    tuned = HybridGains()
    damping = max(tuned.force_damping, tuned.translational_damping)
    assert DT * fastest(model_of("ur5"), damping, tuned.rotational_damping) > 2.0


@pytest.mark.parametrize("name", ARMS)
def test_hybrid_defaults_stay_inside_the_sampled_loops_limits(name):
    model = model_of(name)
    gains = HybridGains.defaults(model, control_period=DT)
    # The force direction may be any: the linear block's damping is the larger of the two.
    damping = max(gains.force_damping, gains.translational_damping)
    assert DT * fastest(model, damping, gains.rotational_damping) <= 2 * DAMPING_RATE_MAX
    frequency = np.sqrt(fastest(model, gains.translational_stiffness, gains.rotational_stiffness))
    assert DT * frequency <= np.sqrt(2) * FREQUENCY_MAX


@pytest.mark.parametrize("name", ARMS)
def test_cartesian_impedance_defaults_ring_inside_the_sampled_loops_limit(name):
    model = model_of(name)
    gains = CartesianImpedanceGains.defaults(model, control_period=DT)
    k_t, k_r = gains.stiffness[0, 0], gains.stiffness[3, 3]
    assert DT * np.sqrt(fastest(model, k_t, k_r)) <= np.sqrt(2) * FREQUENCY_MAX


def test_the_block_bound_holds_the_whole_task():
    # λ(J M⁻¹ Jᵀ G) ≤ 2 max(block) (a PSD block matrix is at most twice its block diagonal):
    # the argument every cap above leans on, checked where the blocks are far apart.
    model = model_of("ur5")
    linear, angular = task_inverse_inertias(model)
    for g_lin, g_ang in [(1.0, 1.0), (100.0, 0.01), (0.01, 100.0)]:
        whole = fastest(model, g_lin, g_ang)
        assert max(g_lin * linear, g_ang * angular) <= whole * (1 + 1e-9)
        assert whole <= 2 * max(g_lin * linear, g_ang * angular)


@pytest.mark.parametrize("robot", ["ur5", "iiwa14"])
def test_the_hybrid_law_presses_on_arms_with_light_wrists(robot):
    # The press task on the MuJoCo plant (the scenario default), defaults throughout: the same
    # bound as the Panda's own press test (0.5 N RMS after the approach).
    result = run_scenario(
        Scenario().with_overrides(
            {"robot": robot, "controller.name": "hybrid", "reference.task": "press"}
        )
    )
    assert result.log.metadata["safety_trips"] == []
    assert result.metrics["rms_force_error_n"] < 0.5


def test_a_home_at_a_singularity_is_named_before_a_task_run(caplog):
    # The UR3's file gives no home: the middle of its ±2π limits is q = 0, a stretched arm
    # with joints 4 and 6 in line.
    overrides = {"robot": str(FILES["ur3_file"]), "reference.task": "line", "duration": 0.01}
    with caplog.at_level(logging.WARNING):
        result = run_scenario(Scenario().with_overrides(overrides))
    warning = result.log.metadata["home_singularity_warning"]
    assert "singularity" in warning
    assert "robot.home" in warning
    assert "\n" not in warning
    assert warning in caplog.text
    # Away from it, and on the built-in arms' published homes, nothing is said.
    away = {**overrides, "robot.home": [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]}
    assert (
        run_scenario(Scenario().with_overrides(away)).log.metadata["home_singularity_warning"]
        is None
    )
    for name in ("panda", "ur5", "iiwa14"):
        builtin = {"robot": name, "reference.task": "line", "duration": 0.01}
        metadata = run_scenario(Scenario().with_overrides(builtin)).log.metadata
        assert metadata["home_singularity_warning"] is None
