"""Null-space tasks under the operational-space controller: each does its job through the
self-motion while the tool holds still."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

from roboctl.controllers.gains import PDGains
from roboctl.controllers.task_space.null_space import (
    PANDA_CAPSULES,
    Capsule,
    JointLimitAvoidance,
    NullSpaceTask,
    PostureTask,
    SelfCollisionAvoidance,
    SingularityAvoidance,
    segment_closest_points,
)
from roboctl.controllers.task_space.operational_space import (
    OperationalSpaceController,
    OperationalSpaceGains,
)
from roboctl.errors import InvalidGains, UnknownName
from roboctl.models import RobotModel, load_robot
from roboctl.types import RobotState

from ...conftest import random_configuration
from .test_operational_space import hold, run_hold

# The tool loop of the closed-loop tests: ω = 10 rad/s, 1 kHz, the exact RK4 plant at 1 ms.
TOOL_GAINS = OperationalSpaceGains.from_natural_frequency(10.0)
PERIOD = 1e-3


def gentle_posture(model: RobotModel) -> PostureTask:
    """A posture spring at ω = 4 rad/s: soft enough that pulling the arm a few radians along
    its self-motion stays inside the torque limits (the plant clips beyond them, and a
    clipped torque is no longer in the null space)."""
    return PostureTask(model, PDGains.critically_damped(model, natural_frequency=4.0))


def tool_error(model: RobotModel, qs: np.ndarray, target: pin.SE3) -> np.ndarray:
    """Largest ``|p_d − p|`` [m] and ``|log₃(R_d Rᵀ)|`` [rad] along the joint path ``qs``."""
    worst = np.zeros(2)
    for q in qs:
        pose = model.frame_pose(q)
        worst = np.maximum(
            worst,
            [
                np.linalg.norm(target.translation - pose.translation),
                np.linalg.norm(pin.log3(target.rotation @ pose.rotation.T)),
            ],
        )
    return worst


def self_motion(model: RobotModel, q: np.ndarray, length: float, step: float = 0.01) -> np.ndarray:
    """A configuration ``length`` [rad] along the self-motion manifold through ``q``: the same
    tool pose (to ~1e-12 after the Newton corrections), a different elbow."""
    pose = model.frame_pose(q)
    q = q.copy()
    direction = None
    for _ in range(round(abs(length) / step)):
        null = np.linalg.svd(model.frame_jacobian_world(q))[2][-1]
        if direction is None:
            direction = np.sign(length) * null
        null = null if null @ direction > 0 else -null
        direction = null
        q = q + step * null
        for _ in range(3):
            actual = model.frame_pose(q)
            error = np.concatenate(
                [
                    pose.translation - actual.translation,
                    pin.log3(pose.rotation @ actual.rotation.T),
                ]
            )
            q = q + np.linalg.pinv(model.frame_jacobian_world(q)) @ error
    return q


# ----------------------------------------------------------------------- the protocol


def test_every_task_satisfies_the_protocol(panda):
    tasks = (
        PostureTask(panda),
        JointLimitAvoidance(panda),
        SingularityAvoidance(panda),
        SelfCollisionAvoidance(panda, PANDA_CAPSULES),
    )
    for task in tasks:
        assert isinstance(task, NullSpaceTask)
        assert task.dof == 7


# ---------------------------------------------------------------------------- posture


def test_posture_converges_along_the_self_motion_while_the_tool_holds(panda):
    """From a configuration 0.5 rad along the self-motion manifold of the home pose, the
    posture task brings the arm back to home (error / 100) while the tool stays put: its
    error stays below 1e-4 m / rad (the zero-order hold at 1 kHz while the arm self-moves
    costs ~1e-5) and the posture error decays."""
    q0 = self_motion(panda, panda.home, 0.5)
    target = panda.frame_pose(panda.home)
    controller = OperationalSpaceController(
        panda, TOOL_GAINS, null_space_tasks=(PostureTask(panda),)
    )
    _, qs = run_hold(
        panda, controller, hold(panda, target, panda.home), q0, duration=2.5, period=PERIOD
    )
    posture_error = np.linalg.norm(qs - panda.home, axis=1)
    initial = np.linalg.norm(q0 - panda.home)
    assert initial > 0.4
    assert posture_error[-1] < initial / 100
    assert (tool_error(panda, qs[::10], target) < 1e-4).all()


def test_posture_torque_is_a_joint_pd(panda, rng):
    gains = PDGains(kp=np.arange(1.0, 8.0), kd=0.5)
    task = PostureTask(panda, gains)
    q, v, posture = rng.normal(size=7), rng.normal(size=7), rng.normal(size=7)
    state = RobotState(0.0, q, v)
    tau = task.torque(panda.at(q, v), state, hold(panda, panda.frame_pose(q), posture))
    np.testing.assert_allclose(tau, np.arange(1.0, 8.0) * (posture - q) - 0.5 * v)


# ------------------------------------------------------------------ joint-limit avoidance


def test_joint_limit_avoidance_keeps_the_joints_inside_a_motion_that_breaks_them(panda):
    """Holding the home pose, a posture with q1 = −4 rad (past its −2.897 rad limit) drags the
    self-motion until q2 passes its lower limit −1.763 rad (by ~0.14 rad). With the barrier
    added, every joint stays inside its limits, and the tool still holds."""
    posture = panda.home.copy()
    posture[0] = -4.0
    target = panda.frame_pose(panda.home)
    reference = hold(panda, target, posture)
    lo, hi = panda.limits.position_min, panda.limits.position_max

    def overshoot(tasks: tuple[NullSpaceTask, ...]) -> tuple[float, np.ndarray]:
        controller = OperationalSpaceController(panda, TOOL_GAINS, null_space_tasks=tasks)
        _, qs = run_hold(panda, controller, reference, panda.home, duration=3.0, period=PERIOD)
        return float(np.maximum(lo - qs, qs - hi).max()), qs

    free, _ = overshoot((gentle_posture(panda),))
    assert free > 0.1  # the motion does break a limit without the barrier
    guarded, qs = overshoot((gentle_posture(panda), JointLimitAvoidance(panda)))
    assert guarded < 0.0
    assert (tool_error(panda, qs[::10], target) < 1e-3).all()


def test_joint_limit_torque_is_zero_mid_range_and_grows_toward_a_limit(panda):
    task = JointLimitAvoidance(panda, margin=0.2)
    zero_v = np.zeros(7)

    def torque(q: np.ndarray, v: np.ndarray = zero_v) -> np.ndarray:
        return task.torque(panda.at(q), RobotState(0.0, q, v), hold(panda, pin.SE3.Identity(), q))

    np.testing.assert_array_equal(torque(panda.home), 0.0)
    lo = panda.limits.position_min
    pushes = []
    for distance in (0.19, 0.1, 0.05, 0.01):
        q = panda.home.copy()
        q[1] = lo[1] + distance
        tau = torque(q)
        assert tau[1] > 0  # away from the limit
        assert np.count_nonzero(tau) == 1  # on that joint only
        pushes.append(tau[1])
    assert np.all(np.diff(pushes) > 0)
    q = panda.home.copy()
    q[1] = lo[1] - 0.1  # past the limit: still finite, capped
    assert 0 < torque(q)[1] <= panda.limits.torque_max[1]
    q[1] = lo[1] + 0.1
    moving_in, moving_out = np.zeros(7), np.zeros(7)
    moving_in[1], moving_out[1] = -1.0, 1.0
    assert torque(q, moving_in)[1] > torque(q)[1] == torque(q, moving_out)[1]  # one-sided


def test_joint_limit_gains_are_validated(panda):
    with pytest.raises(InvalidGains, match="margin"):
        JointLimitAvoidance(panda, margin=-0.1)
    with pytest.raises(InvalidGains, match="stiffness"):
        JointLimitAvoidance(panda, stiffness=[1.0, 2.0])


# ----------------------------------------------------------------- singularity avoidance


@pytest.mark.parametrize("robot", ["panda", "iiwa14", "ur5", "planar2"])
def test_manipulability_gradient_matches_finite_differences(robot, rng):
    """The analytic ∇w against central differences (step 1e-6: truncation ~1e-12, round-off
    ~1e-10 on w ~ 1e-2)."""
    model = load_robot(robot)
    task = SingularityAvoidance(model)
    step = 1e-6
    for _ in range(5):
        q = random_configuration(model, rng)
        numeric = np.array(
            [
                task.manipulability(model.frame_jacobian_world(q + step * e))
                - task.manipulability(model.frame_jacobian_world(q - step * e))
                for e in np.eye(model.dof)
            ]
        ) / (2 * step)
        np.testing.assert_allclose(
            task.gradient(model.frame_jacobian_world(q)), numeric, rtol=0, atol=1e-8
        )


def test_manipulability_gradient_is_finite_at_a_singularity(panda):
    """At the stretched elbow w = 0 but ∇w is not: the gradient is formed without dividing by
    the vanishing singular value (the finite-difference check still holds, one-sided)."""
    task = SingularityAvoidance(panda)
    q4 = -(np.arctan(0.0825 / 0.316) + np.arctan(0.0825 / 0.384))
    q = np.array([0.0, 0.3, 0.0, q4, 0.0, 1.5, 0.0])
    gradient = task.gradient(panda.frame_jacobian_world(q))
    assert task.manipulability(panda.frame_jacobian_world(q)) < 1e-6
    assert np.isfinite(gradient).all()
    assert np.abs(gradient).max() > 1e-3


def test_singularity_avoidance_raises_manipulability_while_the_tool_holds(panda):
    """From a pose where w changes along the self-motion (it grows ~20 % 0.5 rad one way),
    gradient ascent of w in the null space ends at a w at least 10 % higher, with the tool
    held to 1e-3 m / rad."""
    q0 = np.array([0.5, 0.3, 1.0, -1.2, 0.3, 1.0, 0.0])
    target = panda.frame_pose(q0)
    task = SingularityAvoidance(panda, gain=200.0, damping=5.0)
    controller = OperationalSpaceController(panda, TOOL_GAINS, null_space_tasks=(task,))
    _, qs = run_hold(panda, controller, hold(panda, target, q0), q0, duration=2.0, period=PERIOD)

    def w(q: np.ndarray) -> float:
        return task.manipulability(panda.frame_jacobian_world(q))

    assert w(qs[-1]) > 1.1 * w(q0)
    assert (tool_error(panda, qs[::10], target) < 1e-3).all()


def test_singularity_avoidance_rejects_bad_arguments(panda):
    with pytest.raises(InvalidGains, match="gain"):
        SingularityAvoidance(panda, gain=0.0)
    with pytest.raises(UnknownName, match="frame"):
        SingularityAvoidance(panda, frame="hand")


# -------------------------------------------------------------- self-collision avoidance


def test_segment_closest_points_agree_with_coal(rng):
    """Capsule distances from the vectorised segment–segment closest points against coal's
    (Pinocchio's collision library) GJK/EPA capsule distance, on random, parallel and
    degenerate pairs; 1e-6 m is coal's default GJK tolerance."""
    k = 200
    a0, a1, b0, b1 = (rng.normal(size=(k, 3)) for _ in range(4))
    a1[:20] = a0[:20] + (b1[:20] - b0[:20])  # parallel
    a1[20:30] = a0[20:30]  # first segment a point
    b1[30:40] = b0[30:40]  # second segment a point
    radius_a, radius_b = 0.1, 0.05
    point_a, point_b = segment_closest_points(a0, a1, b0, b1)
    ours = np.linalg.norm(point_a - point_b, axis=1) - radius_a - radius_b
    for i in range(k):
        shapes, placements = [], []
        for (p0, p1), radius in (((a0[i], a1[i]), radius_a), ((b0[i], b1[i]), radius_b)):
            axis = p1 - p0
            length = np.linalg.norm(axis)
            rotation = (
                pin.Quaternion.FromTwoVectors(
                    np.array([0.0, 0.0, 1.0]), axis / length
                ).toRotationMatrix()
                if length > 0
                else np.eye(3)
            )
            shapes.append(coal.Capsule(radius, length))  # along z, centred, full length
            placements.append(coal.Transform3s(rotation, 0.5 * (p0 + p1)))
        result = coal.DistanceResult()
        coal.distance(
            shapes[0], placements[0], shapes[1], placements[1], coal.DistanceRequest(), result
        )
        if result.min_distance > 0:  # coal reports overlaps as penetration depth (not used)
            assert ours[i] == pytest.approx(result.min_distance, abs=1e-6)
        else:
            assert ours[i] <= 1e-6


def test_distance_gradient_matches_finite_differences(panda, rng):
    """(J_a − J_b)ᵀ n, the gradient the repulsion uses, is ∂d/∂q of the pair distance
    (central differences, step 1e-6: the closest points move, but d is smooth where they are
    unique)."""
    task = SelfCollisionAvoidance(panda, PANDA_CAPSULES)
    step = 1e-6
    for _ in range(3):
        q = random_configuration(panda, rng)
        terms = panda.at(q)
        result = task.distances(terms)
        for k in range(len(task.pairs)):
            a, b = task.pairs[k]
            analytic = task._distance_gradient(
                terms, a, b, result.point_a[k], result.point_b[k], result.normal[k]
            )
            numeric = np.array(
                [
                    task.distances(panda.at(q + step * e)).distance[k]
                    - task.distances(panda.at(q - step * e)).distance[k]
                    for e in np.eye(7)
                ]
            ) / (2 * step)
            np.testing.assert_allclose(analytic, numeric, rtol=0, atol=1e-6)


def test_panda_capsules_are_apart_at_home_and_pairs_skip_neighbours(panda):
    task = SelfCollisionAvoidance(panda, PANDA_CAPSULES)
    assert task.distances(panda.at(panda.home)).distance.min() > task.activation
    frames = [c.frame for c in PANDA_CAPSULES]
    for a, b in task.pairs:
        assert (
            abs(frames.index(PANDA_CAPSULES[a].frame) - frames.index(PANDA_CAPSULES[b].frame)) >= 2
        )
    assert len(task.pairs) >= 10


def test_self_collision_avoidance_keeps_links_apart_on_a_colliding_self_motion(panda):
    """The posture pulls the arm 1.6 rad along its self-motion back to home (the tool held),
    sweeping the elbow through a fixture bolted to the base (a world-fixed capsule put where
    the elbow passes). Without avoidance the elbow's capsules cut into the fixture; with it
    they stay at least 5 mm away, and the tool still holds."""
    q0 = self_motion(panda, panda.home, 1.6)
    target = panda.frame_pose(panda.home)
    reference = hold(panda, target, panda.home)
    elbow = PANDA_CAPSULES[3:5]  # link3, link4
    # The fixture stands where the elbow is 0.3 rad before home on the way back.
    centre = panda.frame_pose(self_motion(panda, panda.home, 0.3), "link4").translation
    half = np.array([0.0, 0.0, 0.1])  # a 20 cm vertical post, 2 cm radius
    fixture = Capsule("universe", tuple(centre - half), tuple(centre + half), 0.02)
    capsules = (fixture, *elbow)
    pairs = ((0, 1), (0, 2))
    probe = SelfCollisionAvoidance(panda, capsules, pairs=pairs)
    assert probe.distances(panda.at(q0)).distance.min() > probe.activation  # starts clear

    def closest(tasks: tuple[NullSpaceTask, ...]) -> tuple[float, np.ndarray]:
        controller = OperationalSpaceController(panda, TOOL_GAINS, null_space_tasks=tasks)
        _, qs = run_hold(panda, controller, reference, q0, duration=3.0, period=PERIOD)
        return min(float(probe.distances(panda.at(q)).distance.min()) for q in qs[::5]), qs

    free, _ = closest((gentle_posture(panda),))
    assert free < 0.0
    guarded, qs = closest((gentle_posture(panda), probe))
    assert guarded > 0.005
    assert (tool_error(panda, qs[::10], target) < 1e-3).all()


def test_self_collision_rejects_bad_arguments(panda):
    with pytest.raises(UnknownName, match="frame"):
        SelfCollisionAvoidance(panda, (Capsule("hand", (0, 0, 0), (0, 0, 1), 0.1),))
    with pytest.raises(InvalidGains, match="radius"):
        SelfCollisionAvoidance(panda, (Capsule("link1", (0, 0, 0), (0, 0, 1), 0.0),))
    with pytest.raises(ValueError, match="capsule pair"):
        SelfCollisionAvoidance(panda, PANDA_CAPSULES, pairs=((0, 0),))
    with pytest.raises(ValueError, match="empty"):
        SelfCollisionAvoidance(panda, ())
