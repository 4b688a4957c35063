"""OperationalSpaceController: Khatib's law, checked against what the theory claims for it."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from roboctl.controllers.references import MissingTaskReference
from roboctl.controllers.task_space.null_space import (
    PANDA_CAPSULES,
    JointLimitAvoidance,
    PostureTask,
    SelfCollisionAvoidance,
    SingularityAvoidance,
)
from roboctl.controllers.task_space.operational_space import (
    OperationalSpaceController,
    OperationalSpaceGains,
)
from roboctl.errors import DimensionMismatch, InvalidGains, UnknownName
from roboctl.models import RobotModel, load_robot
from roboctl.plants import RigidBodyPlant
from roboctl.types import FloatArray, JointReference, RobotState, TaskReference

from ...conftest import ROBOTS, random_configuration
from .helpers import check_task_space_controller


class ConstantTorque:
    """A null-space task that asks for one fixed torque."""

    def __init__(self, tau: FloatArray) -> None:
        self.tau = tau

    @property
    def dof(self) -> int:
        return self.tau.size

    def torque(self, terms, state, ref) -> FloatArray:
        return self.tau.copy()


def hold(model: RobotModel, pose: pin.SE3, posture: FloatArray, t: float = 0.0) -> TaskReference:
    """A reference that holds the tool at ``pose`` with null-space posture ``posture``."""
    zeros = np.zeros(6)
    return TaskReference(t=t, pose=pose, twist=zeros, acceleration=zeros, posture=posture)


def run_hold(
    model: RobotModel,
    controller: OperationalSpaceController,
    reference: TaskReference,
    q0: FloatArray,
    *,
    duration: float,
    period: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] and joint positions [rad] of a closed loop at ``period`` on the exact RK4
    plant (one plant step per control tick), sampled after each tick."""
    plant = RigidBodyPlant(model, timestep=period)
    plant.reset(q0)
    controller.reset(plant.ground_truth())
    times, qs = [], []
    for _ in range(round(duration / period)):
        plant.step(controller.compute(plant.ground_truth(), reference).tau)
        state = plant.ground_truth()
        times.append(state.t)
        qs.append(state.q)
    return np.array(times), np.array(qs)


def critically_damped(e0: float, omega: float, t: np.ndarray) -> np.ndarray:
    """Solution of ``ë + 2ω ė + ω² e = 0`` from ``e(0) = e0``, ``ė(0) = 0``."""
    return e0 * (1.0 + omega * t) * np.exp(-omega * t)


# ------------------------------------------------------------------------------ the law


def test_torque_is_khatibs_law_built_from_operational_space_terms(panda, rng):
    """τ = Jᵀ(Λ ẍ* + μ + p) + N (h + τ₀), every term from DynamicsTerms.operational_space():
    the controller's cheaper evaluation is the same law (to round-off, ~1e-12 relative)."""
    tasks = (PostureTask(panda), JointLimitAvoidance(panda))
    controller = OperationalSpaceController(
        panda, OperationalSpaceGains.defaults(panda), null_space_tasks=tasks
    )
    for _ in range(10):
        q = random_configuration(panda, rng)
        v = rng.uniform(-1, 1, 7)
        pose = panda.frame_pose(q)
        target = pin.SE3(pin.exp3(rng.uniform(-0.2, 0.2, 3)) @ pose.rotation, pose.translation)
        ref = TaskReference(0.0, target, rng.normal(size=6), rng.normal(size=6),
                            random_configuration(panda, rng))  # fmt: skip
        state = RobotState(0.0, q, v)
        tau = controller.compute(state, ref).tau

        terms = panda.at(q, v)
        osc = terms.operational_space()
        actual = terms.frame_pose()
        e = np.concatenate(
            [
                target.translation - actual.translation,
                pin.log3(target.rotation @ actual.rotation.T),
            ]
        )
        gains = controller.gains
        x_ddot = ref.acceleration + gains.kd * (ref.twist - osc.J @ v) + gains.kp * e
        F = osc.Lambda @ x_ddot + osc.mu + osc.p
        N = np.eye(7) - osc.J.T @ osc.J_bar.T
        tau0 = sum(t.torque(terms, state, ref) for t in tasks)
        expected = osc.J.T @ F + N @ (terms.h + tau0)
        np.testing.assert_allclose(tau, expected, rtol=1e-10, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("robot", ["panda", "iiwa14"])
def test_null_space_torque_changes_the_joints_but_not_the_tool_acceleration(robot, rng):
    """J q̈ + J̇ q̇ from ABA is ẍ* with or without a random τ₀ (N is dynamically consistent:
    J M⁻¹ N = 0), while q̈ itself changes. 1e-8 is round-off through M⁻¹ and Λ (condition
    numbers ~1e3 each) on accelerations of ~10 m/s²."""
    model = load_robot(robot)
    gains = OperationalSpaceGains.defaults(model)
    plain = OperationalSpaceController(model, gains, null_space_tasks=())
    checked = 0
    while checked < 10:
        q = random_configuration(model, rng)
        if model.at(q).operational_space().damping > 0:
            continue  # the claim is exact away from singularities only
        v = rng.uniform(-1, 1, model.dof)
        state = RobotState(0.0, q, v)
        pose = model.frame_pose(q)
        target = pin.SE3(pose.rotation, pose.translation + rng.uniform(-0.05, 0.05, 3))
        ref = TaskReference(0.0, target, rng.normal(size=6), rng.normal(size=6), q)
        tau0 = rng.uniform(-20, 20, model.dof)
        pushed = OperationalSpaceController(model, gains, null_space_tasks=(ConstantTorque(tau0),))
        terms = model.at(q, v)
        J, bias = terms.frame_jacobian_world(), terms.frame_bias_acceleration_world()
        a_plain = model.forward_dynamics(q, v, plain.compute(state, ref).tau)
        a_pushed = model.forward_dynamics(q, v, pushed.compute(state, ref).tau)
        np.testing.assert_allclose(J @ a_pushed + bias, J @ a_plain + bias, rtol=0, atol=1e-8)
        assert np.abs(a_pushed - a_plain).max() > 1e-2  # the joints did move differently
        checked += 1


# --------------------------------------------------------------- closed loop, exact model


def test_translational_error_follows_the_second_order_ode(panda):
    """From a 3–4 cm offset at rest, each axis of p_d − p follows the critically damped
    solution e0 (1 + ωt) e^{−ωt} of ë + 2ω ė + ω² e = 0, to 1e-4 m.

    The control period is 0.2 ms: the zero-order hold of the torque makes the error depart
    from the continuous ODE by O(ω·dt) relative (ω·dt = 0.002 here, so ≲ 1e-4 m on 4 cm),
    while RK4 at that step is exact to far below that."""
    omega = 10.0
    controller = OperationalSpaceController(
        panda, OperationalSpaceGains.from_natural_frequency(omega)
    )
    start = panda.frame_pose(panda.home)
    offset = np.array([0.03, -0.02, 0.04])
    target = pin.SE3(start.rotation, start.translation + offset)
    t, qs = run_hold(
        panda, controller, hold(panda, target, panda.home), panda.home, duration=0.6, period=2e-4
    )
    poses = [panda.frame_pose(q) for q in qs[::10]]
    error = np.array([target.translation - pose.translation for pose in poses])
    expected = critically_damped(1.0, omega, t[::10])[:, None] * offset
    np.testing.assert_allclose(error, expected, rtol=0, atol=1e-4)
    rotation = np.array([pin.log3(target.rotation @ pose.rotation.T) for pose in poses])
    assert np.abs(rotation).max() < 1e-4  # the decoupled rotation stays at rest


def test_rotation_about_a_fixed_axis_follows_the_same_scalar_ode(panda):
    """R_d = exp(θ0 k) R(0): with isotropic gains the error stays about k and its angle obeys
    θ̈ + 2ω θ̇ + ω² θ = 0 (log₃(R_d Rᵀ) = θ k, ω_tool = −θ̇ k). Same step and tolerance
    argument as for the translation, 1e-4 rad on 0.25 rad."""
    omega = 10.0
    controller = OperationalSpaceController(
        panda, OperationalSpaceGains.from_natural_frequency(omega)
    )
    start = panda.frame_pose(panda.home)
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    theta0 = 0.25
    target = pin.SE3(pin.exp3(theta0 * axis) @ start.rotation, start.translation)
    t, qs = run_hold(
        panda, controller, hold(panda, target, panda.home), panda.home, duration=0.6, period=2e-4
    )
    errors = np.array(
        [pin.log3(target.rotation @ panda.frame_pose(q).rotation.T) for q in qs[::10]]
    )
    theta = errors @ axis
    np.testing.assert_allclose(theta, critically_damped(theta0, omega, t[::10]), atol=1e-4)
    off_axis = errors - theta[:, None] * axis
    assert np.abs(off_axis).max() < 1e-4


def test_torque_stays_finite_and_bounded_at_the_stretched_elbow(panda):
    """With the elbow stretched the wrist is at the boundary of reach and J M⁻¹ Jᵀ is
    singular; the damped Λ keeps the commanded torque finite and inside the Panda's limits for
    a 3 cm / 0.05 rad error, pulling out of reach along every axis, at rest and moving, at and
    next to the singularity. Undamped (threshold 1e-12) the same law asks for more than ten
    times the limits 1e-4 rad away from it: the damping is what bounds the torque.

    The Panda's upper arm (0.316 m, 0.0825 m offset) and forearm (0.384 m, −0.0825 m offset)
    are aligned, the arm straight, at q4 = −(atan(0.0825/0.316) + atan(0.0825/0.384))."""
    gains = OperationalSpaceGains.defaults(panda)
    controller = OperationalSpaceController(panda, gains)
    undamped = OperationalSpaceController(panda, gains, singular_threshold=1e-12, max_damping=1e-12)
    q4 = -(np.arctan(0.0825 / 0.316) + np.arctan(0.0825 / 0.384))
    limits = panda.limits.torque_max
    worst_undamped = 0.0
    for delta in (0.0, 1e-4, 0.01, -0.02):
        q = np.array([0.0, 0.3, 0.0, q4 + delta, 0.0, 1.5, 0.0])
        assert panda.at(q).operational_space().damping > 0  # the damped branch is under test
        pose = panda.frame_pose(q)
        for axis in np.eye(6):
            target = pin.SE3(
                pin.exp3(0.05 * axis[3:]) @ pose.rotation, pose.translation + 0.03 * axis[:3]
            )
            for v in (np.zeros(7), np.full(7, 0.3)):
                state, ref = RobotState(0.0, q, v), hold(panda, target, q)
                tau = controller.compute(state, ref).tau
                assert np.isfinite(tau).all()
                assert (np.abs(tau) <= limits).all()
                if delta == 1e-4:
                    ratio = np.abs(undamped.compute(state, ref).tau) / limits
                    worst_undamped = max(worst_undamped, float(ratio.max()))
    assert worst_undamped > 10.0


# ------------------------------------------------------------------ conformance and errors


@pytest.mark.parametrize("robot", ROBOTS)
def test_conforms_with_default_null_space(robot, rng):
    model = load_robot(robot)
    controller = OperationalSpaceController(model, OperationalSpaceGains.defaults(model))
    check_task_space_controller(controller, model, rng)


def test_conforms_with_every_null_space_task(panda, rng):
    tasks = (
        PostureTask(panda),
        JointLimitAvoidance(panda),
        SingularityAvoidance(panda),
        SelfCollisionAvoidance(panda, PANDA_CAPSULES),
    )
    controller = OperationalSpaceController(
        panda, OperationalSpaceGains.defaults(panda), null_space_tasks=tasks
    )
    check_task_space_controller(controller, panda, rng)


def test_a_joint_reference_is_a_one_line_error(panda):
    controller = OperationalSpaceController(panda, OperationalSpaceGains.defaults(panda))
    ref = JointReference(0.0, panda.home, np.zeros(7), np.zeros(7))
    with pytest.raises(MissingTaskReference, match="OperationalSpaceController needs") as info:
        controller.compute(RobotState(0.0, panda.home, np.zeros(7)), ref)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("field", "kwargs"),
    [
        ("kp_position", {"kp_position": 0.0}),
        ("kd_orientation", {"kd_orientation": -1.0}),
        ("kp_orientation", {"kp_orientation": [1.0, np.nan, 1.0]}),
        ("kd_position", {"kd_position": [1.0, 2.0]}),
    ],
)
def test_bad_gains_name_the_field(field, kwargs):
    values = {"kp_position": 100.0, "kd_position": 20.0, "kp_orientation": 100.0}
    values["kd_orientation"] = 20.0
    values.update(kwargs)
    with pytest.raises(InvalidGains) as info:
        OperationalSpaceGains(**values)
    assert info.value.field == field
    assert "\n" not in str(info.value)


def test_gains_broadcast_and_come_from_a_natural_frequency(panda):
    gains = OperationalSpaceGains.from_natural_frequency(20.0, 10.0, damping_ratio=0.5)
    np.testing.assert_allclose(gains.kp, [400, 400, 400, 100, 100, 100])
    np.testing.assert_allclose(gains.kd, [20, 20, 20, 10, 10, 10])
    defaults = OperationalSpaceGains.defaults(panda)
    np.testing.assert_allclose(defaults.kp, 400.0)
    np.testing.assert_allclose(defaults.kd, 40.0)
    with pytest.raises(InvalidGains, match="position_frequency"):
        OperationalSpaceGains.from_natural_frequency(-1.0)


def test_construction_rejects_what_cannot_work(panda):
    gains = OperationalSpaceGains.defaults(panda)
    with pytest.raises(UnknownName, match="unknown frame 'flange'"):
        OperationalSpaceController(panda, gains, frame="flange")
    with pytest.raises(DimensionMismatch):
        OperationalSpaceController(panda, gains, null_space_tasks=(ConstantTorque(np.zeros(6)),))
    with pytest.raises(TypeError, match="torque"):
        OperationalSpaceController(panda, gains, null_space_tasks=(object(),))  # type: ignore[arg-type]
    with pytest.raises(InvalidGains, match="singular_threshold"):
        OperationalSpaceController(panda, gains, singular_threshold=0.0)
    with pytest.raises(TypeError, match="OperationalSpaceGains"):
        OperationalSpaceController(panda, object())  # type: ignore[arg-type]
