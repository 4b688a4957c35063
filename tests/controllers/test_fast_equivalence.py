"""The optimised laws give the torques the previous computation gave (issue 16).

Each reference below is the law's computation as it was before the fast path (copied from
the code it replaced, on its own Pinocchio workspace: ``model.at`` terms, three regressor
calls, an eigendecomposition for ``Λ``, the seven-call sigmoid), and each law is compared
with it at 1,000 random states and references on the panda.

Tolerance: the rewrites reorder sums, polarise the Coriolis term with half velocities
(:class:`~roboctl.controllers.joint._polarised.PolarisedDynamics`) and solve ``Λ`` by
Cholesky instead of an eigendecomposition, so they agree to rounding, not bit for bit. The
joint laws agree to ``1e-12`` of the torque's size ``max(1 N·m, |τ|∞)``: double precision
(ε ≈ 2.2e-16) over a few hundred operations is ≈ 1e-14 of it. A task-space law's torque
also carries terms as large as the null-space torque ``τ₀`` that the projection cancels, and
its ``Λ`` solve amplifies rounding by the condition number ``κ`` of ``Λ⁻¹`` (up to ≈ 2·10³
over the panda's workspace; more, in the damped branch near the threshold, where the damping
is steep in the smallest eigenvalue): there the size is ``κ · max(1 N·m, |τ|∞, |τ₀|∞)``.
``1e-12`` of it still fails on any real formula change, which moves the torque by ≥ 1e-6 of
its size.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.adaptive import (
    AdaptedParameters,
    AdaptiveController,
    AdaptiveGains,
    slotine_li_regressor,
)
from roboctl.controllers.joint.computed_torque import ComputedTorqueController
from roboctl.controllers.joint.joint_impedance import JointImpedanceController, JointImpedanceGains
from roboctl.controllers.joint.pd_gravity import PDGravityController
from roboctl.controllers.joint.sliding_mode import (
    SlidingModeController,
    SlidingModeGains,
    SwitchingFunction,
)
from roboctl.controllers.task_space.cartesian_impedance import (
    CartesianImpedanceController,
    CartesianImpedanceGains,
    CoriolisCompensation,
)
from roboctl.controllers.task_space.hybrid_force_position import (
    HybridForcePositionController,
    HybridGains,
)
from roboctl.controllers.task_space.impedance import ImpedanceController, ImpedanceGains
from roboctl.controllers.task_space.operational_space import (
    OperationalSpaceController,
    OperationalSpaceGains,
)
from roboctl.controllers.task_space.task_axes import TaskAxes, task_block
from roboctl.models import RobotModel, robot_description
from roboctl.models.friction import SigmoidFriction
from roboctl.models.robot_model import damped_inverse
from roboctl.types import FloatArray, JointReference, RobotState, TaskReference

from ..conftest import random_configuration
from .task_space.helpers import random_task_reference

STATES = 1000
#: Relative agreement asked of every optimised law (see the module docstring).
RELATIVE = 1e-12
_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def assert_same(new: FloatArray, old: FloatArray, size: float = 1.0) -> None:
    """``new`` within ``RELATIVE`` of ``old``'s size (at least ``size``)."""
    scale = max(size, float(np.abs(old).max()))
    np.testing.assert_allclose(new, old, rtol=0.0, atol=RELATIVE * scale)


def task_size(Lambda_inv: FloatArray, tau0: FloatArray) -> float:
    """``κ(Λ⁻¹) · max(1 N·m, |τ₀|∞)``: the size a task-space torque is compared at."""
    eigenvalues = np.linalg.eigvalsh(Lambda_inv)
    kappa = float(eigenvalues[-1] / max(eigenvalues[0], 1e-300))
    return kappa * max(1.0, float(np.abs(tau0).max()))


def joint_cases(model: RobotModel, seed: int) -> list[tuple[RobotState, JointReference]]:
    """Random states inside the limits, velocities up to 2 rad/s, and references off them."""
    rng = np.random.default_rng(seed)
    n = model.dof
    cases = []
    for _ in range(STATES):
        q = random_configuration(model, rng)
        state = RobotState(0.0, q, rng.uniform(-2.0, 2.0, n))
        ref = JointReference(
            0.0, q + rng.uniform(-0.2, 0.2, n), rng.uniform(-2.0, 2.0, n), rng.uniform(-5, 5, n)
        )
        cases.append((state, ref))
    return cases


def task_cases(model: RobotModel, seed: int) -> list[tuple[RobotState, TaskReference]]:
    """Random states with a tool wrench, and task references near the tool (with a contact
    target for the laws that regulate a force)."""
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(STATES):
        q = random_configuration(model, rng)
        state = RobotState(0.0, q, rng.uniform(-2.0, 2.0, model.dof), rng.uniform(-10, 10, 6))
        cases.append((state, random_task_reference(model, rng, 0.0, q)))
    return cases


# ----------------------------------------------------------------- the previous computations


def old_sigmoid(friction: SigmoidFriction, v: FloatArray) -> FloatArray:
    offset = friction.phi1 / (1.0 + np.exp(-friction.phi2 * friction.phi3))
    with np.errstate(over="ignore"):  # exp(+large) = inf gives the limit φ1 / inf = 0
        result: FloatArray = friction.phi1 / (1.0 + np.exp(-friction.phi2 * (v + friction.phi3)))
    return result - offset


def old_regressor(model: RobotModel, q: FloatArray, v: FloatArray, v_r: FloatArray,
                  a_r: FloatArray) -> FloatArray:  # fmt: skip
    pm, data, zeros = model.pinocchio_model, model.pinocchio_model.createData(), np.zeros(model.dof)
    regress = pin.computeJointTorqueRegressor
    Y: FloatArray = regress(pm, data, q, v + v_r, zeros)
    Y -= regress(pm, data, q, v - v_r, zeros)
    Y *= 0.25
    Y += regress(pm, data, q, zeros, a_r)
    return Y


def old_cartesian_impedance(
    c: CartesianImpedanceController, state: RobotState, task: TaskReference
) -> tuple[FloatArray, float]:
    model = c.model
    pm = model.pinocchio_model
    data = pm.createData()
    tool = model.frame_id(model.tool_frame)
    axes, gains = c.axes, c.gains
    K, D = task_block(gains.stiffness, axes), task_block(gains.damping, axes)
    q, v = state.q, state.v
    if c.coriolis is CoriolisCompensation.CORIOLIS:
        tau = pin.nonLinearEffects(pm, data, q, v)
    else:
        tau = pin.computeGeneralizedGravity(pm, data, q)
    pin.computeJointJacobians(pm, data, q)
    pose = pin.updateFramePlacement(pm, data, tool)
    J = pin.getFrameJacobian(pm, data, tool, _WORLD_ALIGNED)
    twist = task.twist
    error = np.empty(axes.count)
    error[:3] = task.pose.translation - pose.translation
    if axes.has_orientation:
        error[3:] = pin.log3(task.pose.rotation @ pose.rotation.T)
    else:
        J, twist = J[axes.rows], twist[axes.rows]
    tau += J.T @ (K @ error + D @ (twist - J @ v))
    M_inv = model.at(q).M_inv
    M_inv_JT = M_inv @ J.T
    tau0 = np.zeros(model.dof)
    if gains.has_nullspace_term:
        tau0 = gains.nullspace_stiffness * (task.posture - q) - gains.nullspace_damping * v
        inverse, vectors, _ = damped_inverse(J @ M_inv_JT, c.singular_threshold, c.max_damping)
        task_force = vectors @ (inverse * (vectors.T @ (M_inv_JT.T @ tau0)))
        tau += tau0 - J.T @ task_force
    result: FloatArray = tau
    return result, task_size(J @ M_inv_JT, tau0)


def old_operational_space(
    c: OperationalSpaceController, state: RobotState, task: TaskReference
) -> tuple[FloatArray, float]:
    terms = c.model.at(state.q, state.v)
    axes, k = c.axes, c.axes.count
    J = terms.frame_jacobian_world(c.frame)
    pose = terms.frame_pose(c.frame)
    twist, acceleration = task.twist, task.acceleration
    bias = terms.frame_bias_acceleration_world(c.frame)
    a = np.empty(k)
    a[:3] = task.pose.translation - pose.translation
    if axes.has_orientation:
        a[3:] = pin.log3(task.pose.rotation @ pose.rotation.T)
    else:
        rows = axes.rows
        J, twist, acceleration, bias = J[rows], twist[rows], acceleration[rows], bias[rows]
    a *= c.gains.kp[axes.rows]
    a += c.gains.kd[axes.rows] * (twist - J @ state.v)
    a += acceleration - bias
    tau = terms.h.copy()
    tau0 = np.zeros(c.dof)
    for null_task in c.null_space_tasks:
        tau0 += null_task.torque(terms, state, task)
    tau += tau0
    M_inv = terms.M_inv
    Lambda_inv = J @ M_inv @ J.T
    a -= J @ M_inv @ tau0
    inverse, vectors, _ = damped_inverse(Lambda_inv, c.singular_threshold, c.max_damping)
    tau += J.T @ (vectors @ (inverse * (vectors.T @ a)))
    result: FloatArray = tau
    return result, task_size(Lambda_inv, tau0)


def old_impedance(
    c: ImpedanceController, state: RobotState, task: TaskReference
) -> tuple[FloatArray, float]:
    assert state.wrench is not None
    axes, gains = c.axes, c.gains
    M_d_inv = np.linalg.inv(task_block(gains.inertia, axes))
    D, K = task_block(gains.damping, axes), task_block(gains.stiffness, axes)
    q, v = state.q, state.v
    terms = c.model.at(q, v)
    pose = terms.frame_pose()
    twist, acceleration, force = task.twist, task.acceleration, state.wrench
    bias = terms.frame_bias_acceleration_world()
    error = np.empty(axes.count)
    error[:3] = pose.translation - task.pose.translation
    if axes.has_orientation:
        osc = terms.operational_space()
        error[3:] = pin.log3(pose.rotation @ task.pose.rotation.T)
    else:
        osc = terms.operational_space(axes=axes)
        rows = axes.rows
        twist, acceleration, force, bias = twist[rows], acceleration[rows], force[rows], bias[rows]
    J, J_bar = osc.J, osc.J_bar
    task_acceleration = acceleration + M_d_inv @ (force - D @ (J @ v - twist) - K @ error)
    a = J_bar @ (task_acceleration - bias)
    a0 = gains.posture_stiffness * (task.posture - q) - gains.posture_damping * v
    a += a0 - J_bar @ (J @ a0)
    tau: FloatArray = terms.M @ a + terms.h - terms.frame_jacobian_world().T @ state.wrench
    # The posture acceleration enters through M: its torque size is |M q̈₀|.
    return tau, task_size(J @ terms.M_inv @ J.T, terms.M @ a0)


def old_hybrid(
    c: HybridForcePositionController, state: RobotState, task: TaskReference
) -> tuple[FloatArray, float]:
    """The first tick after a reset (force filter seeded with the measurement, integral 0)."""
    model, g, axes = c.model, c.gains, c.axes
    pm = model.pinocchio_model
    data = pm.createData()
    tool = model.frame_id(model.tool_frame)
    assert task.normal is not None
    assert task.wrench is not None
    assert state.wrench is not None
    n = task.normal / np.linalg.norm(task.normal)
    target_force = float(task.wrench[:3] @ n)
    q, v = state.q, state.v
    J = pin.computeFrameJacobian(pm, data, q, tool, _WORLD_ALIGNED)
    if not axes.has_orientation:
        J = J[axes.rows]
    pose = data.oMf[tool]
    gravity = pin.computeGeneralizedGravity(pm, data, q)
    twist = J @ v
    contact_force = np.array(state.wrench[:3], dtype=float)  # the filter's first value
    force_error = target_force - float(contact_force @ n)
    unsaturated = g.force_proportional * force_error
    limit = g.approach_force + target_force
    u = min(max(unsaturated, -limit), limit)
    normal_force = -(u + g.force_damping * float(twist[:3] @ n)) * n
    tangential = (
        g.translational_stiffness * (task.pose.translation - pose.translation)
        + g.translational_damping * (task.twist[:3] - twist[:3])
        - contact_force
    )
    force = (np.eye(3) - np.outer(n, n)) @ tangential + normal_force
    if axes.has_orientation:
        rotation_error = pin.log3(task.pose.rotation @ pose.rotation.T)
        moment = g.rotational_stiffness * rotation_error - g.rotational_damping * twist[3:]
        tau = J.T @ np.concatenate([force, moment]) + gravity
    else:
        tau = J.T @ force + gravity
    posture = np.zeros(model.dof)
    JJt = J @ J.T + 1e-4 * np.eye(axes.count)
    if g.null_space_stiffness > 0 or g.null_space_damping > 0:
        posture = g.null_space_stiffness * (task.posture - q) - g.null_space_damping * v
        tau += posture - J.T @ np.linalg.solve(JJt, J @ posture)
    result: FloatArray = tau
    return result, task_size(JJt, posture)  # the projection's JJᵀ + λ²I plays Λ⁻¹'s part


# ----------------------------------------------------------------------------------- tests


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return robot_description("panda").build_model()


@pytest.fixture(scope="module")
def friction() -> SigmoidFriction:
    law = robot_description("panda").friction
    assert isinstance(law, SigmoidFriction)
    return law


def test_sigmoid_friction_matches_its_formula(friction: SigmoidFriction) -> None:
    # Velocities far past saturation too (|q̇| = 50 rad/s, φ2 q̇ up to 850): the tanh form
    # must saturate where the exp form does.
    rng = np.random.default_rng(1)
    for v in rng.uniform(-50.0, 50.0, (STATES, friction.dof)):
        assert_same(friction.torque(v), old_sigmoid(friction, v))
    np.testing.assert_array_equal(friction.torque(np.zeros(friction.dof)), 0.0)


def test_pd_gravity_with_friction(model: RobotModel, friction: SigmoidFriction) -> None:
    gains = PDGains.critically_damped(model, natural_frequency=20.0)
    controller = PDGravityController(model, gains, friction=friction)
    for state, ref in joint_cases(model, 2):
        old = (gains.kp * (ref.q - state.q) + gains.kd * (ref.v - state.v)
               + model.gravity(state.q) + old_sigmoid(friction, ref.v))  # fmt: skip
        assert_same(controller.compute(state, ref).tau, old)


def test_computed_torque_with_friction(model: RobotModel, friction: SigmoidFriction) -> None:
    gains = ComputedTorqueController.default_gains(model)
    controller = ComputedTorqueController(model, gains, friction=friction)
    for state, ref in joint_cases(model, 3):
        a = gains.kp * (ref.q - state.q) + gains.kd * (ref.v - state.v) + ref.a
        old = model.inverse_dynamics(state.q, state.v, a) + old_sigmoid(friction, ref.v)
        assert_same(controller.compute(state, ref).tau, old)


@pytest.mark.parametrize("switching", list(SwitchingFunction))
def test_sliding_mode(model: RobotModel, switching: SwitchingFunction) -> None:
    controller = SlidingModeController(model, SlidingModeGains.defaults(model), switching=switching)
    g = controller.gains
    for state, ref in joint_cases(model, 4):
        de = ref.v - state.v
        s = de + g.bandwidth * (ref.q - state.q)
        old = model.inverse_dynamics(state.q, state.v, ref.a + g.bandwidth * de)
        if switching is SwitchingFunction.SATURATION:
            old += g.switching_gain * np.clip(s / g.boundary_layer, -1.0, 1.0)
        else:
            old += g.switching_gain * np.sign(s)
        assert_same(controller.compute(state, ref).tau, old)


def test_joint_impedance_pd_plus(model: RobotModel) -> None:
    gains = JointImpedanceGains.defaults(model)
    controller = JointImpedanceController(model, gains)
    for state, ref in joint_cases(model, 5):
        terms = model.at(state.q, state.v)
        old = (gains.stiffness * (ref.q - state.q) + gains.damping * (ref.v - state.v)
               + terms.M @ ref.a + terms.C @ ref.v + terms.g)  # fmt: skip
        assert_same(controller.compute(state, ref).tau, old)


def test_slotine_li_regressor(model: RobotModel) -> None:
    rng = np.random.default_rng(6)
    for state, ref in joint_cases(model, 6):
        v_r, a_r = ref.v, ref.a + rng.uniform(-1, 1, model.dof)
        assert_same(
            slotine_li_regressor(model, state.q, state.v, v_r, a_r),
            old_regressor(model, state.q, state.v, v_r, a_r),
        )


@pytest.mark.parametrize("adapted", list(AdaptedParameters))
def test_adaptive_torque_and_update(model: RobotModel, adapted: AdaptedParameters) -> None:
    period = 1e-3
    gains = AdaptiveGains.defaults(model)
    controller = AdaptiveController(model, gains, control_period=period, adapted=adapted)
    theta0 = controller.initial_estimate
    basis, offset = controller.parameter_map.basis, controller.parameter_map.offset
    g = controller.gains
    for state, ref in joint_cases(model, 7):
        controller.reset(state)
        e, de = ref.q - state.q, ref.v - state.v
        s = de + g.bandwidth * e
        a_r = ref.a + g.bandwidth * de
        Y = old_regressor(model, state.q, state.v, ref.v + g.bandwidth * e, a_r)
        old = Y @ (offset + basis @ theta0) + model.armature * a_r + g.damping * s
        assert_same(controller.compute(state, ref).tau, old)
        # The estimate's step, h Γ (Y S)ᵀ s, to the same relative precision.
        step = controller.parameter_estimate - theta0
        old_step = period * g.adaptation_gain * ((Y @ basis).T @ s)
        np.testing.assert_allclose(step, old_step, rtol=0.0,
                                   atol=RELATIVE * max(1e-300, np.abs(old_step).max()))  # fmt: skip


CARTESIAN_VARIANTS = {
    "defaults": {},
    "coriolis": {"coriolis": CoriolisCompensation.CORIOLIS},
    "position": {"axes": TaskAxes.POSITION},
    # A threshold above the panda's Λ⁻¹ eigenvalues (0.07–12 1/kg): the damped branch.
    "damped": {"singular_threshold": 0.5},
}


@pytest.mark.parametrize("variant", list(CARTESIAN_VARIANTS))
def test_cartesian_impedance(model: RobotModel, variant: str) -> None:
    options = CARTESIAN_VARIANTS[variant]
    axes = options.get("axes", TaskAxes.FULL)
    assert isinstance(axes, TaskAxes)
    gains = CartesianImpedanceGains.defaults(model, axes=axes)
    controller = CartesianImpedanceController(model, gains, **options)  # type: ignore[arg-type]
    for state, task in task_cases(model, 8):
        old, size = old_cartesian_impedance(controller, state, task)
        assert_same(controller.compute(state, task).tau, old, size)


@pytest.mark.parametrize("axes", list(TaskAxes))
def test_impedance(model: RobotModel, axes: TaskAxes) -> None:
    controller = ImpedanceController(model, ImpedanceGains.defaults(model), axes=axes)
    for state, task in task_cases(model, 11):
        old, size = old_impedance(controller, state, task)
        assert_same(controller.compute(state, task).tau, old, size)


OSC_VARIANTS = {
    "defaults": {},
    "no tasks": {"null_space_tasks": ()},
    "position": {"axes": TaskAxes.POSITION},
    "damped": {"singular_threshold": 0.5},
}


@pytest.mark.parametrize("variant", list(OSC_VARIANTS))
def test_operational_space(model: RobotModel, variant: str) -> None:
    gains = OperationalSpaceGains.defaults(model)
    controller = OperationalSpaceController(model, gains, **OSC_VARIANTS[variant])  # type: ignore[arg-type]
    for state, task in task_cases(model, 9):
        old, size = old_operational_space(controller, state, task)
        assert_same(controller.compute(state, task).tau, old, size)


@pytest.mark.parametrize("axes", list(TaskAxes))
def test_hybrid_force_position(model: RobotModel, axes: TaskAxes) -> None:
    controller = HybridForcePositionController(
        model, HybridGains.defaults(model), control_period=1e-3, axes=axes
    )
    for state, task in task_cases(model, 10):
        controller.reset(state)
        old, size = old_hybrid(controller, state, task)
        assert_same(controller.compute(state, task).tau, old, size)
