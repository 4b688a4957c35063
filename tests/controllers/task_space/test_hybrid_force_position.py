"""Hybrid force/position control on the press task: force regulation, sliding accuracy,
robustness to unknown surface stiffness, and smooth contact transitions."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.controllers.task_space.hybrid_force_position import (
    HybridForcePositionController,
    HybridGains,
)
from roboctl.errors import InvalidGains
from roboctl.experiments.task_motion import TaskKind, TaskMotionRun
from roboctl.types import RobotState

TARGET = 10.0  # [N]


def press(stiffness: float = 5e4, duration: float = 6.0, **gains: float):
    run = TaskMotionRun(
        controller="hybrid", task=TaskKind.PRESS, duration=duration, force_n=TARGET,
        wall_stiffness=stiffness, gains=gains,
    )  # fmt: skip
    return run.run()


def test_press_holds_the_force_while_sliding_20_cm():
    log, summary = press()
    # Normal force after the transient, and the tool on its line across the surface.
    assert summary.rms_force_error_n < 0.5
    assert summary.max_cartesian_error_mm < 2.0
    # It really slid 20 cm while in contact.
    assert np.ptp(log.task_position_ref[:, 1]) == pytest.approx(0.2)
    assert (log.wrench[-1000:, 2] > 0.5 * TARGET).all()


def test_without_the_integral_a_steady_force_error_remains():
    # P-only: at rest u = k_p (f_d − f) must supply the push f, so f = f_d k_p / (1 + k_p).
    k_p = HybridGains().force_proportional
    log, _ = press(duration=4.0, force_integral=0.0)
    expected = TARGET * k_p / (1 + k_p)
    assert log.wrench[-1, 2] == pytest.approx(expected, rel=0.05)
    assert TARGET - log.wrench[-1, 2] > 5.0


@pytest.mark.parametrize("stiffness", [1e3, 1e4, 1e5, 1e6])
def test_same_gains_are_stable_on_unknown_surface_stiffness(stiffness):
    log, summary = press(stiffness, duration=4.0)
    force = log.wrench[:, 2]
    assert summary.max_force_n < 2 * TARGET
    assert force[-1] == pytest.approx(TARGET, rel=0.05)
    assert np.isfinite(log.tau).all()


def test_losing_contact_causes_no_torque_jump_and_the_approach_resumes():
    run = TaskMotionRun(controller="hybrid", task=TaskKind.PRESS, force_n=TARGET)
    model, plant, reference = run.build()
    controller = HybridForcePositionController(
        model, HybridGains(), control_period=1e-3, target_force=TARGET
    )
    reading = plant.reset(model.home)
    state = RobotState(reading.t, reading.q, reading.v, reading.wrench)
    controller.reset(state)
    torques, integrals = [], []
    for k in range(2500):
        if k == 1500:
            plant.set_environment(())  # the table vanishes under the pressing tool
        tau = controller.compute(state, reference.sample(k * 1e-3)).tau
        torques.append(tau)
        integrals.append(controller.force_integral)
        reading = plant.step(tau, 4)
        state = RobotState(reading.t, reading.q, reading.v, reading.wrench)
    steps = np.abs(np.diff(np.array(torques), axis=0)).max(axis=1)
    # A law that switched modes on contact loss would drop the pushing torque Jᵀ n f_d at once.
    # Here the torque follows the state: the arm, suddenly unloaded, speeds up by ~f_d/m·dt per
    # tick and the active damping answers in proportion, so the steps stay well below that.
    J = model.frame_jacobian_world(model.home)
    switch_step = np.abs(J[:3].T @ np.array([0.0, 0.0, TARGET])).max()
    assert steps[1490:1600].max() < 0.5 * switch_step
    # Making contact (near 0.66 s) is gentler still: the force rises at K·v per second.
    assert steps[500:800].max() < 0.1 * switch_step
    # Afterwards the force loop saturates and the tool descends at the approach speed f_a/D_f
    # (plus the target force's share), the guarded move.
    gains = HybridGains()
    descent = -(model.frame_jacobian_world(state.q) @ state.v)[2]
    limit = gains.approach_force + TARGET
    # Free of contact the error stays at f_d, yet the integral stops once the output
    # saturates (conditional integration): no windup to unload at the next contact.
    assert max(integrals[1600:]) <= limit
    assert np.ptp(integrals[1600:]) < 1e-9
    # Joint friction (Gaz) takes a little of the push: within 15% of the frictionless speed.
    assert descent == pytest.approx(limit / gains.force_damping, rel=0.15)


def test_gains_are_validated():
    with pytest.raises(InvalidGains, match="'force_damping'"):
        HybridGains(force_damping=0.0)
    with pytest.raises(InvalidGains, match="'force_integral'"):
        HybridGains(force_integral=float("nan"))
