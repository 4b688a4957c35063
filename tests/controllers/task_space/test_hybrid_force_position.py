"""Hybrid force/position control on the press task: force regulation to the reference's target
along the reference's normal, sliding accuracy, robustness to unknown surface stiffness, and
smooth contact transitions."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from roboctl.controllers.task_space import MissingContactTarget
from roboctl.controllers.task_space.hybrid_force_position import (
    HybridForcePositionController,
    HybridGains,
)
from roboctl.errors import InvalidGains, RoboctlError
from roboctl.experiments.metrics import summarize
from roboctl.experiments.scenario import TaskKind
from roboctl.experiments.setup import task_trajectory
from roboctl.models import load_robot, robot_description
from roboctl.plants import ForceTorqueSensor, MujocoPlant
from roboctl.plants.contact import incline
from roboctl.runtime import simulate
from roboctl.trajectories.task_space import PoseHold, TaskSpaceTrajectory
from roboctl.types import RobotState, TaskReference

from ...conftest import ROBOTS
from .helpers import check_task_space_controller

TARGET = 10.0  # [N]
UP = np.array([0.0, 0.0, 1.0])  # the table's normal
PERIOD = 1e-3  # [s]


def pressing(normal: np.ndarray, force: float) -> np.ndarray:
    """The desired wrench (6,) of pressing with ``force`` [N] on a surface of unit ``normal``:
    what the surface should exert on the tool, ``force · normal``, no torque."""
    return np.concatenate([force * normal, np.zeros(3)])


def press_setup(stiffness: float = 5e4, duration: float = 6.0, force: float = TARGET):
    """The press task (a +z table 5 mm below the tool, slide 20 cm along y from 1.5 s), its
    reference asking for ``force`` [N] along the table's normal; the plant as the scenario
    builds it (joint friction, 0.25 ms steps for the stiff table, an ideal F/T sensor)."""
    description = robot_description("panda")
    model = description.build_model()
    reference, surfaces = task_trajectory(
        TaskKind.PRESS, model, duration, force_n=force, stiffness=stiffness
    )
    plant = MujocoPlant(description, timestep=2.5e-4, friction=description.friction,
                        environment=surfaces, force_sensor=ForceTorqueSensor())  # fmt: skip
    return model, plant, reference


def press(stiffness: float = 5e4, duration: float = 6.0, force: float = TARGET, **gains: float):
    """The press task run closed loop with the hybrid law (``gains`` overriding defaults)."""
    model, plant, reference = press_setup(stiffness, duration, force)
    controller = HybridForcePositionController(model, HybridGains(**gains), control_period=PERIOD)
    log = simulate(plant, controller, reference, duration=duration, control_period=PERIOD)
    return log, summarize(log, model)


def test_press_holds_the_force_while_sliding_20_cm():
    log, summary = press()
    # Normal force after the transient, and the tool on its line across the surface.
    assert summary.rms_force_error_n < 0.5
    assert summary.max_tool_position_error_mm < 2.0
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
    assert summary.max_normal_force_n < 2 * TARGET
    assert force[-1] == pytest.approx(TARGET, rel=0.05)
    assert np.isfinite(log.tau).all()


@pytest.mark.parametrize("force", [5.0, 15.0])
def test_it_regulates_to_the_force_the_reference_asks_for(force):
    # The target comes from the reference alone (the controller is the same each time): the
    # integral drives the normal force to f_d = wrench · n; 5 % as on any surface above.
    log, _ = press(duration=4.0, force=force)
    assert log.wrench[-1, 2] == pytest.approx(force, rel=0.05)


def test_it_presses_along_the_normal_of_a_tilted_surface():
    # A 30° incline 5 mm below the tool, its normal in the reference: the force loop acts
    # along that normal and the position loop holds the tool across it. At rest (no slip, so
    # no friction) the contact force is along the normal, regulated to f_d (5 %, as on the
    # table), and the tool within 2 mm of its target across the normal (as on the table).
    description = robot_description("panda")
    model = description.build_model()
    start = model.frame_pose(model.home)
    angle = math.radians(30.0)
    normal = np.array([math.sin(angle), 0.0, math.cos(angle)])  # +z turned about +y
    surface = incline(point=start.translation - 5e-3 * normal, angle=angle, axis=(0, 1, 0))
    np.testing.assert_allclose(surface.normal, normal, atol=1e-12)  # the plane we meant
    plant = MujocoPlant(description, timestep=2.5e-4, friction=description.friction,
                        environment=[surface], force_sensor=ForceTorqueSensor())  # fmt: skip
    target = pin.SE3(start.rotation, start.translation - 10e-3 * normal)  # 5 mm into it
    reference = TaskSpaceTrajectory(PoseHold(target), model.home,
                                    wrench=pressing(normal, TARGET), normal=normal)  # fmt: skip
    controller = HybridForcePositionController(model, HybridGains(), control_period=PERIOD)
    log = simulate(plant, controller, reference, duration=4.0, control_period=PERIOD)
    assert log.wrench[-1, :3] @ normal == pytest.approx(TARGET, rel=0.05)
    offset = np.array([model.frame_pose(q).translation for q in log.q[-500:]]) - target.translation
    across = offset - np.outer(offset @ normal, normal)
    assert np.linalg.norm(across, axis=1).max() < 2e-3
    # The normal in the reference is what the law used: a +z normal would have regulated the
    # vertical force to 10 N instead, while here it is cos 30° of that (≈ 8.7 N).
    assert log.wrench[-1, 2] == pytest.approx(TARGET * math.cos(angle), rel=0.05)


def test_losing_contact_causes_no_torque_jump_and_the_approach_resumes():
    model, plant, reference = press_setup()
    controller = HybridForcePositionController(model, HybridGains(), control_period=PERIOD)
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


def test_a_new_normal_rebuilds_the_selection():
    # The selection I − n nᵀ is cached per normal: a tick with a new normal must give exactly
    # the torque of a controller that only ever saw that normal (no integral, and the same
    # wrench each tick, so the two have the same memory).
    model = load_robot("panda")
    gains = HybridGains(force_integral=0.0)
    pose = model.frame_pose(model.home)
    state = RobotState(0.0, model.home, np.full(7, 0.1), np.array([1.0, -2.0, 4.0, 0, 0, 0]))
    tilted = np.array([0.0, -np.sin(0.4), np.cos(0.4)])

    def ref(normal: np.ndarray) -> TaskReference:
        zeros = np.zeros(6)
        return TaskReference(0.0, pose, zeros, zeros, model.home, pressing(normal, TARGET), normal)

    switching = HybridForcePositionController(model, gains, control_period=PERIOD)
    switching.reset(state)
    switching.compute(state, ref(UP))
    switching.compute(state, ref(UP.copy()))  # same values, another array: no rebuild needed
    tau = switching.compute(state, ref(tilted)).tau
    fresh = HybridForcePositionController(model, gains, control_period=PERIOD)
    fresh.reset(state)
    fresh.compute(state, ref(tilted))
    fresh.compute(state, ref(tilted))
    np.testing.assert_array_equal(tau, fresh.compute(state, ref(tilted)).tau)
    # And the normal does change the torque (the check above has something to catch).
    stays = HybridForcePositionController(model, gains, control_period=PERIOD)
    stays.reset(state)
    for _ in range(3):
        up_tau = stays.compute(state, ref(UP)).tau
    assert np.abs(up_tau - tau).max() > 1.0  # [N·m]


@pytest.mark.parametrize(
    ("wrench", "normal", "missing"),
    [
        (pressing(UP, TARGET), None, ("normal",)),
        (None, UP, ("wrench",)),
        (None, None, ("normal", "wrench")),
        (pressing(UP, TARGET), np.zeros(3), ("normal",)),
    ],
)
def test_a_reference_without_a_contact_target_is_a_one_line_error(wrench, normal, missing):
    model = load_robot("panda")
    controller = HybridForcePositionController(model, HybridGains(), control_period=PERIOD)
    state = RobotState(0.0, model.home, np.zeros(7), np.zeros(6))
    zeros = np.zeros(6)
    ref = TaskReference(0.0, model.frame_pose(model.home), zeros, zeros, model.home, wrench,
                        normal)  # fmt: skip
    controller.reset(state)
    with pytest.raises(MissingContactTarget) as info:
        controller.compute(state, ref)
    assert info.value.missing == missing
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("HybridForcePositionController needs a contact target")
    for name in missing:
        assert f"TaskReference.{name}" in message


def test_a_target_that_pulls_on_the_surface_is_refused():
    model = load_robot("panda")
    controller = HybridForcePositionController(model, HybridGains(), control_period=PERIOD)
    state = RobotState(0.0, model.home, np.zeros(7), np.zeros(6))
    zeros = np.zeros(6)
    ref = TaskReference(0.0, model.frame_pose(model.home), zeros, zeros, model.home,
                        pressing(UP, -5.0), UP)  # fmt: skip
    controller.reset(state)
    with pytest.raises(RoboctlError, match=r"must be ≥ 0 N, got -5 N"):
        controller.compute(state, ref)


def test_gains_are_validated():
    with pytest.raises(InvalidGains, match="'force_damping'"):
        HybridGains(force_damping=0.0)
    with pytest.raises(InvalidGains, match="'force_integral'"):
        HybridGains(force_integral=float("nan"))
    with pytest.raises(InvalidGains, match="'control_period'"):
        HybridForcePositionController(load_robot("panda"), HybridGains(), control_period=0.0)


@pytest.mark.parametrize("robot", ROBOTS)
def test_conforms_on_every_robot(robot, rng):
    model = load_robot(robot)
    controller = HybridForcePositionController(model, HybridGains(), control_period=PERIOD)
    check_task_space_controller(controller, model, rng)
