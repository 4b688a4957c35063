"""Task axes: every task-space law runs a position-only task (3 coordinates, the tool point),
which an arm with fewer than six joints needs (its 6-D ``J M⁻¹ Jᵀ`` is singular everywhere) and
any arm may ask for; the full 6-D task stays the default where the arm has six joints or more."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from roboctl.capability import Capability
from roboctl.controllers.controller import Controller
from roboctl.controllers.task_space import (
    AdmittanceGains,
    AdmittanceShaper,
    CartesianImpedanceController,
    CartesianImpedanceGains,
    ImpedanceController,
    ImpedanceGains,
    OperationalSpaceController,
    OperationalSpaceGains,
    TargetImpedance,
    TaskAxes,
    default_task_axes,
)
from roboctl.errors import InvalidGains
from roboctl.experiments.registry import CONTROLLERS, build_controller
from roboctl.experiments.scenario import TaskKind
from roboctl.experiments.setup import task_trajectory
from roboctl.models import RobotModel, load_robot
from roboctl.models.dh import DHConvention, DHFlange, DHLink, DHTable
from roboctl.plants.rigid_body_plant import RigidBodyPlant
from roboctl.runtime.simulate import simulate
from roboctl.trajectories.task_space import PoseHold, TaskSpaceTrajectory
from roboctl.types import FloatArray, RobotState, TaskReference

from .task_space.helpers import check_task_space_controller

PERIOD = 1e-3  # [s] control period and plant step of the closed-loop runs
TASK_SPACE_LAWS = tuple(name for name, entry in CONTROLLERS.items() if entry.task_space)


def _rod(mass: float, length: float, axis: str) -> FloatArray:
    """Inertia [kg·m²] about the CoM of a slender rod of ``length`` [m] along ``axis``, with a
    small radial part so the tensor is positive definite."""
    across = mass * length**2 / 12.0 + 1e-4
    diagonal = [across] * 3
    diagonal["xyz".index(axis)] = 5e-4 * mass
    return np.diag(diagonal)


# A 5-joint arm (standard DH): base yaw, shoulder, elbow, wrist pitch, wrist roll, with a tool
# 5 cm along and 3 cm off the roll axis (so every joint moves the tool point); link masses and
# lengths of a small industrial or large hobby arm.
ARM5_TABLE = DHTable(
    DHConvention.STANDARD,
    (
        DHLink(a=0.0, alpha=np.pi / 2, d=0.30, mass=3.0, com=[0.0, -0.15, 0.0],
               inertia=_rod(3.0, 0.30, "y"), armature=0.05),
        DHLink(a=0.35, alpha=0.0, d=0.0, mass=2.5, com=[-0.175, 0.0, 0.0],
               inertia=_rod(2.5, 0.35, "x"), armature=0.05),
        DHLink(a=0.30, alpha=0.0, d=0.0, mass=1.8, com=[-0.15, 0.0, 0.0],
               inertia=_rod(1.8, 0.30, "x"), armature=0.02),
        DHLink(a=0.0, alpha=np.pi / 2, d=0.0, mass=0.8, com=[0.0, 0.0, 0.02],
               inertia=_rod(0.8, 0.08, "z"), armature=0.01),
        DHLink(a=0.0, alpha=0.0, d=0.10, mass=0.4, com=[0.0, 0.0, -0.04],
               inertia=_rod(0.4, 0.08, "z"), armature=0.01),
    ),
    flange=DHFlange(a=0.03, d=0.05),
)  # fmt: skip
#: Elbow bent, away from the arm's singularities (σ(J_p) ≈ 0.28–0.57 m).
ARM5_HOME = np.array([0.0, 0.9, -1.6, 0.5, 0.3])


@pytest.fixture
def arm5() -> RobotModel:
    """The 5-joint DH arm."""
    return RobotModel(ARM5_TABLE.build_pinocchio_model(), name="arm5", tool_frame="tool",
                      home=ARM5_HOME)  # fmt: skip


def hold(pose: pin.SE3, posture: FloatArray, **contact: FloatArray) -> TaskReference:
    """A tool reference at rest at ``pose``, with null-space ``posture``."""
    zeros = np.zeros(6)
    return TaskReference(0.0, pose, zeros, zeros, posture, **contact)


def tool_position_error(model: RobotModel, trajectory: TaskSpaceTrajectory, log) -> FloatArray:
    """``p_d(t) − p(t)`` (k, 3) [m] over a run's log."""
    return np.array(
        [
            trajectory.sample(t).pose.translation - model.frame_pose(q).translation
            for t, q in zip(log.t, log.q, strict=True)
        ]
    )


# ---------------------------------------------------------------------------- the selection


def test_task_axes_select_leading_rows_and_default_to_position_below_six_joints():
    assert TaskAxes("full") is TaskAxes.FULL
    assert TaskAxes("position") is TaskAxes.POSITION
    vector = np.arange(6.0)
    np.testing.assert_array_equal(vector[TaskAxes.FULL.rows], vector)
    np.testing.assert_array_equal(vector[TaskAxes.POSITION.rows], [0.0, 1.0, 2.0])
    assert vector[TaskAxes.POSITION.rows].base is vector  # a view: no copy per tick
    assert (TaskAxes.FULL.count, TaskAxes.POSITION.count) == (6, 3)
    assert [default_task_axes(n) for n in (3, 4, 5, 6, 7)] == [TaskAxes.POSITION] * 3 + [
        TaskAxes.FULL
    ] * 2


def test_a_law_given_anything_but_task_axes_says_what_to_pass(panda):
    gains = OperationalSpaceGains.defaults(panda)
    with pytest.raises(TypeError, match=r"TaskAxes\.POSITION") as info:
        OperationalSpaceController(panda, gains, axes="position")  # type: ignore[arg-type]
    assert "\n" not in str(info.value)


def test_position_terms_are_khatibs_on_the_linear_rows_where_the_full_ones_are_singular(arm5):
    """On 5 joints the 6×6 ``J M⁻¹ Jᵀ`` has rank 5 (smallest eigenvalue round-off, so the
    damped inverse kicks in); the 3×3 one of the tool point is regular and ``Λ`` is its
    exact inverse (1e-10 relative: one Cholesky-free eigensolve of a well-conditioned 3×3)."""
    terms = arm5.at(arm5.home, np.full(5, 0.3))
    full = terms.operational_space()
    J = terms.frame_jacobian_world()
    Lambda_inv = J @ np.linalg.solve(terms.M, J.T)
    assert np.linalg.eigvalsh(Lambda_inv)[0] < 1e-12 * np.linalg.eigvalsh(Lambda_inv)[-1]
    assert full.damping > 0
    position = terms.operational_space(axes=TaskAxes.POSITION)
    assert position.damping == 0.0
    assert position.J.shape == (3, 5)
    assert position.J_bar.shape == (5, 3)
    expected = np.linalg.inv(J[:3] @ np.linalg.solve(terms.M, J[:3].T))
    np.testing.assert_allclose(position.Lambda, expected, rtol=1e-10)
    np.testing.assert_allclose(position.J @ position.J_bar, np.eye(3), atol=1e-10)
    bias = terms.frame_bias_acceleration_world()[:3]
    J_bar = position.J_bar
    mu = J_bar.T @ (terms.h - terms.g) - position.Lambda @ bias
    np.testing.assert_allclose(position.mu, mu, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(position.p, J_bar.T @ terms.g, rtol=1e-10, atol=1e-12)
    # Cached per selection: the full terms are not handed out for the position task.
    assert terms.operational_space(axes=TaskAxes.POSITION) is position
    assert terms.operational_space(axes=TaskAxes.FULL) is full


# ------------------------------------------------------------- exact claims, tick by tick


def test_position_only_osc_and_impedance_give_the_commanded_tool_point_acceleration(arm5, rng):
    """With the exact model, forward dynamics of the law's torque (plus the external wrench
    acting through the full Jacobian) gives ``J_p q̈ + J̇_p q̇`` = the commanded acceleration
    of the tool point: ``ẍ_d + Kd ė + Kp e`` for OSC, ``ẍ_d + M_d⁻¹ (f − D ė − K e)`` (linear
    blocks) for impedance, whose last step cancels the whole wrench, moment included.
    1e-8 m/s² is round-off through M⁻¹ and Λ on accelerations of ~10 m/s²."""
    osc_gains = OperationalSpaceGains.defaults(arm5)
    osc = OperationalSpaceController(arm5, osc_gains, axes=TaskAxes.POSITION)
    target = TargetImpedance.critically_damped()
    impedance = ImpedanceController(
        arm5, ImpedanceGains.from_target(target), axes=TaskAxes.POSITION
    )
    for _ in range(5):
        q = arm5.home + rng.uniform(-0.3, 0.3, 5)
        v = rng.uniform(-0.5, 0.5, 5)
        wrench = rng.uniform(-5.0, 5.0, 6)
        pose = arm5.frame_pose(q)
        goal = pin.SE3(pin.exp3(rng.uniform(-0.5, 0.5, 3)) @ pose.rotation,
                       pose.translation + rng.uniform(-0.03, 0.03, 3))  # fmt: skip
        ref = TaskReference(0.0, goal, rng.normal(size=6), rng.normal(size=6), arm5.home)
        terms = arm5.at(q, v)
        J = terms.frame_jacobian_world()
        bias = terms.frame_bias_acceleration_world()[:3]
        e = goal.translation - pose.translation
        e_dot = ref.twist[:3] - J[:3] @ v

        tau = osc.compute(RobotState(0.0, q, v), ref).tau
        achieved = J[:3] @ arm5.forward_dynamics(q, v, tau) + bias
        commanded = ref.acceleration[:3] + osc_gains.kd_position * e_dot + osc_gains.kp_position * e
        np.testing.assert_allclose(achieved, commanded, rtol=0, atol=1e-8)

        tau = impedance.compute(RobotState(0.0, q, v, wrench=wrench), ref).tau
        achieved = J[:3] @ arm5.forward_dynamics(q, v, tau + J.T @ wrench) + bias
        block = slice(0, 3)
        commanded = ref.acceleration[:3] + np.linalg.solve(
            target.inertia[block, block],
            wrench[:3] + target.damping[block, block] @ e_dot + target.stiffness[block, block] @ e,
        )
        np.testing.assert_allclose(achieved, commanded, rtol=0, atol=1e-8)


def _two_ticks(controller: Controller, state: RobotState, ref: TaskReference) -> list[FloatArray]:
    """Torques [N·m] of two ticks after a reset (the admittance shaper moves on the second)."""
    controller.reset(state)
    return [controller.compute(state, ref).tau.copy() for _ in range(2)]


@pytest.mark.parametrize("name", TASK_SPACE_LAWS)
def test_a_position_only_law_ignores_the_reference_orientation_on_the_panda(name, panda, rng):
    """Rotating only the reference orientation (0.4 rad) leaves a position-only law's torque
    bit for bit unchanged (no torque comes from an orientation error, nothing rounds
    differently), while the same law on the full task answers it."""
    q = panda.home + rng.uniform(-0.2, 0.2, 7)
    state = RobotState(0.0, q, rng.uniform(-0.5, 0.5, 7), wrench=rng.uniform(-5.0, 5.0, 6))
    pose = panda.frame_pose(q)
    contact = {"wrench": np.array([0.0, 0.0, 8.0, 0.0, 0.0, 0.0]), "normal": np.eye(3)[2]}
    goal = pin.SE3(pose.rotation, pose.translation + np.array([0.02, -0.01, 0.015]))
    turned = pin.SE3(pin.exp3(np.array([0.0, 0.4, 0.0])) @ goal.rotation, goal.translation)
    position = build_controller(name, panda, task_axes=TaskAxes.POSITION).controller
    reference = _two_ticks(position, state, hold(goal, panda.home, **contact))
    rotated = _two_ticks(position, state, hold(turned, panda.home, **contact))
    np.testing.assert_array_equal(reference, rotated)
    full = build_controller(name, panda).controller  # FULL: the panda's default
    reference = _two_ticks(full, state, hold(goal, panda.home, **contact))
    rotated = _two_ticks(full, state, hold(turned, panda.home, **contact))
    assert np.abs(np.array(reference) - np.array(rotated)).max() > 1e-2  # [N·m]


def test_position_only_shaper_is_the_linear_block_of_the_full_one():
    """With diagonal admittance gains the full shaper's linear axes are decoupled from its
    rotational ones, so the position-only shaper reproduces its linear deviation (to
    round-off of the two matrix exponentials, 1e-12 m) and keeps the desired orientation."""
    gains = AdmittanceGains.defaults(load_robot("panda"))
    full = AdmittanceShaper(gains, PERIOD)
    position = AdmittanceShaper(gains, PERIOD, axes=TaskAxes.POSITION)
    goal = pin.SE3(pin.exp3(np.array([0.1, 0.2, -0.3])), np.array([0.4, 0.1, 0.5]))
    ref = hold(goal, np.zeros(7))
    wrench = np.array([4.0, -3.0, 6.0, 0.5, -0.4, 0.3])
    for _ in range(50):
        shaped_full = full.update(ref, wrench)
        shaped = position.update(ref, wrench)
    np.testing.assert_allclose(position.deviation[:3], full.deviation[:3], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(position.deviation[3:], np.zeros(3))
    assert np.abs(full.deviation[3:]).max() > 1e-4  # the full one turned under the moment
    np.testing.assert_allclose(shaped.pose.translation, shaped_full.pose.translation, atol=1e-12)
    np.testing.assert_array_equal(shaped.pose.rotation, goal.rotation)
    np.testing.assert_allclose(shaped.twist[:3], shaped_full.twist[:3], atol=1e-12)
    np.testing.assert_array_equal(shaped.twist[3:], np.zeros(3))


# ---------------------------------------------------------- closed loop, exact 5-joint arm


def test_position_only_osc_tracks_a_circle_with_a_five_joint_arm(arm5):
    """One turn of a 5 cm circle in 1.6 s on the exact model: the tool point's error
    dynamics are ``ë + Kd ė + Kp e = 0`` from ``e(0) = 0``, so what error there is comes from
    holding the torque over the 1 ms tick (measured ≈ 3e-5 m); the bound is the issue's 1 mm."""
    trajectory, _ = task_trajectory(TaskKind.CIRCLE, arm5, 2.0)
    controller = build_controller("osc", arm5).controller  # default axes on 5 joints: position
    assert isinstance(controller, OperationalSpaceController)
    assert controller.axes is TaskAxes.POSITION
    plant = RigidBodyPlant(arm5, timestep=PERIOD)
    log = simulate(plant, controller, trajectory, duration=2.0, control_period=PERIOD)
    error = np.linalg.norm(tool_position_error(arm5, trajectory, log), axis=1)
    assert error.max() < 1e-3
    # The circle did move the tool (≥ 9 cm across), and the orientation was left free: it
    # turned with the self-motion, which a 6-D task could not have allowed.
    path = np.array([arm5.frame_pose(q).translation for q in log.q])
    assert np.ptp(path, axis=0).max() > 0.09
    start = arm5.frame_pose(log.q[0]).rotation
    turn = max(np.linalg.norm(pin.log3(arm5.frame_pose(q).rotation @ start.T)) for q in log.q)
    assert turn > 0.05  # [rad]


def test_position_only_cartesian_impedance_settles_on_a_static_target(arm5):
    """A target 4.4 cm away with a turned orientation: at rest the law's equilibrium is
    ``K (p_d − p) = 0`` exactly (``J̄ᵀ N = 0`` removes the posture term), so the error decays
    with the slowest closed-loop mode — the 5 rad/s null-space posture spring, critically
    damped, ``(1 + 15) e^{−15}`` ≈ 5e-6 of its start after 3 s — hence 1e-6 m and 1e-3 rad/s."""
    start = arm5.frame_pose(arm5.home)
    goal = pin.SE3(pin.exp3(np.array([0.3, -0.2, 0.1])) @ start.rotation,
                   start.translation + np.array([0.02, -0.03, 0.025]))  # fmt: skip
    gains = CartesianImpedanceGains.defaults(arm5, axes=TaskAxes.POSITION)
    assert gains.has_nullspace_term  # 5 joints are redundant for a 3-D task
    controller = CartesianImpedanceController(arm5, gains, axes=TaskAxes.POSITION)
    trajectory = TaskSpaceTrajectory(PoseHold(goal), arm5.home)
    plant = RigidBodyPlant(arm5, timestep=PERIOD)
    log = simulate(plant, controller, trajectory, duration=3.0, control_period=PERIOD)
    assert np.linalg.norm(goal.translation - arm5.frame_pose(log.q[-1]).translation) < 1e-6
    assert np.abs(log.v[-1]).max() < 1e-3


def test_position_only_osc_on_the_panda_converges_in_position_and_leaves_orientation_free(
    panda,
):
    """From a 3–4 cm offset with the reference orientation turned by 0.3 rad: the position
    error follows ``e0 (1 + ωt) e^{−ωt}`` (ω = 10 rad/s) to 2e-4 m — the zero-order hold at
    1 ms departs from the continuous ODE by O(ω·dt) = 1 % of the 4 cm offset — while the
    orientation is not pulled to the reference (its error stays ≥ 0.3 rad). Measured: 8e-5 m."""
    omega = 10.0
    gains = OperationalSpaceGains.from_natural_frequency(omega)
    controller = OperationalSpaceController(panda, gains, axes=TaskAxes.POSITION)
    start = panda.frame_pose(panda.home)
    offset = np.array([0.03, -0.02, 0.04])
    goal = pin.SE3(pin.exp3(np.array([0.3, 0.0, 0.0])) @ start.rotation,
                   start.translation + offset)  # fmt: skip
    trajectory = TaskSpaceTrajectory(PoseHold(goal), panda.home)
    plant = RigidBodyPlant(panda, timestep=PERIOD)
    log = simulate(plant, controller, trajectory, duration=0.8, control_period=PERIOD)
    error = tool_position_error(panda, trajectory, log)
    expected = (1.0 + omega * log.t) * np.exp(-omega * log.t)
    np.testing.assert_allclose(error, expected[:, None] * offset, rtol=0, atol=2e-4)
    rotation = [np.linalg.norm(pin.log3(goal.rotation @ panda.frame_pose(q).rotation.T))
                for q in log.q]  # fmt: skip
    assert min(rotation) > 0.25  # [rad]


# ------------------------------------------------------- every registered law, 5 joints


class VirtualTable:
    """A penalty table under the tool point for the exact plant, which has no contact: the
    force ``f = max(0, k d − c ḋ)`` along the normal (``d`` the depth), applied to the plant
    through the full Jacobian and reported as the measured wrench."""

    def __init__(self, model: RobotModel, point: FloatArray, normal: FloatArray) -> None:
        self.model, self.point, self.normal = model, point, normal
        self.stiffness, self.damping = 5e3, 100.0  # [N/m], [N·s/m]: ω·dt ≈ 0.05 at 1 kHz

    def wrench(self, q: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The wrench on the tool [N, N·m] and its joint torque ``Jᵀ F`` [N·m]."""
        J = self.model.frame_jacobian_world(q)
        depth = float((self.point - self.model.frame_pose(q).translation) @ self.normal)
        rate = -float((J[:3] @ v) @ self.normal)
        force = max(0.0, self.stiffness * depth + self.damping * rate) if depth > 0 else 0.0
        wrench = np.concatenate([force * self.normal, np.zeros(3)])
        return wrench, J.T @ wrench


@pytest.mark.parametrize("name", TASK_SPACE_LAWS)
def test_every_registered_task_space_law_runs_on_a_five_joint_arm(name, arm5, rng):
    """Each registry law, built with its default axes (position only on 5 joints), passes the
    task-space conformance check and runs a task on the exact plant: the free-space laws a
    15 cm line in 0.5 s, the force-sensing ones a press on a virtual table (3 s: an approach
    at the hybrid law's 8 mm/s, a slide, a hold), with finite torques and real contact. On
    the line OSC's feedforward is exact (error ≪ 1 mm, as for the circle); the Cartesian
    spring–damper has none for the acceleration and lags by about ``Λ ẍ_d / K`` ≤ 2.7 kg ×
    3.5 m/s² / 1000 N/m ≈ 1 cm (measured 6 mm), hence 1.5 cm."""
    built = build_controller(name, arm5, control_period=PERIOD)
    controller = built.controller
    check_task_space_controller(controller, arm5, rng)
    contact = Capability.FT_SENSOR in controller.requires
    duration = 3.0 if contact else 1.0
    trajectory, surfaces = task_trajectory(
        TaskKind.PRESS if contact else TaskKind.LINE, arm5, duration
    )
    table = VirtualTable(arm5, surfaces[0].point, surfaces[0].normal) if contact else None
    plant = RigidBodyPlant(arm5, timestep=PERIOD)
    plant.reset(arm5.home)
    wrench, tau_contact = np.zeros(6), np.zeros(5)
    controller.reset(RobotState(0.0, arm5.home, np.zeros(5), wrench=wrench))
    forces, errors = [], []
    for _ in range(round(duration / PERIOD)):
        truth = plant.ground_truth()
        ref = trajectory.sample(truth.t)
        state = RobotState(truth.t, truth.q, truth.v, wrench=wrench if contact else None)
        tau = controller.compute(state, ref).tau
        assert np.isfinite(tau).all()
        plant.step(tau + tau_contact)
        if table is not None:
            wrench, tau_contact = table.wrench(plant.ground_truth().q, plant.ground_truth().v)
            forces.append(wrench[2])
        errors.append(ref.pose.translation - arm5.frame_pose(truth.q).translation)
    if not contact:
        bound = 1e-3 if isinstance(controller, OperationalSpaceController) else 1.5e-2
        assert np.linalg.norm(errors, axis=1).max() < bound  # [m]
        return
    assert max(forces) > 1.0  # [N]: the tool did reach the table
    if name == "hybrid":
        # The force loop regulates to the reference's 10 N; after the slide stops (2.25 s)
        # the PI has 0.75 s to settle: within 1 N (measured 0.06 N).
        target = float(trajectory.sample(0.0).target_force)
        assert abs(np.mean(forces[-100:]) - target) < 1.0


def test_registry_picks_position_below_six_joints_and_honours_a_request(arm5, panda):
    assert build_controller("osc", arm5).controller.axes is TaskAxes.POSITION
    assert build_controller("osc", panda).controller.axes is TaskAxes.FULL
    built = build_controller("cartesian_impedance", panda, task_axes=TaskAxes.POSITION)
    assert built.controller.axes is TaskAxes.POSITION
    full = build_controller("cartesian_impedance", panda, task_axes=TaskAxes.FULL)
    assert full.controller.axes is TaskAxes.FULL
    # Gains keep their 6-D shape for the user (what a scenario file writes back).
    assert built.gains.stiffness.shape == (6, 6)
    # Joint-space laws take the field and ignore it.
    build_controller("pd_gravity", arm5, task_axes=TaskAxes.POSITION)


def test_a_task_axes_typo_is_not_blamed_on_the_gains(panda):
    """build_controller turns a TypeError from a gain override into InvalidGains; a wrong
    task_axes is checked before, so it is reported as itself."""
    with pytest.raises(TypeError, match="TaskAxes") as info:
        build_controller("osc", panda, gains={"kp_position": 100.0}, task_axes="position")  # type: ignore[arg-type]
    assert not isinstance(info.value, InvalidGains)
