"""The joint laws' compiled kernels against the NumPy code they replaced, on the paths that
``test_fast_equivalence`` leaves out: every friction mode, PID, the gravity-only impedance,
the adaptive law's other parameter maps and options, other robots, strided inputs.

Tolerances as in ``test_fast_equivalence``: the kernels keep the NumPy code's order of
operations where it has one, and sums of a few hundred products reorder at most, so they
agree to ``1e-12`` of the torque's size ``max(1 N·m, |τ|∞)`` (double precision over a few
hundred operations is ≈ 1e-14 of it); a real formula change moves the torque by far more.
"""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.adaptive import (
    AdaptedParameters,
    AdaptiveController,
    AdaptiveGains,
    ParameterMap,
    slotine_li_regressor,
)
from roboctl.controllers.joint.computed_torque import ComputedTorqueController
from roboctl.controllers.joint.joint_impedance import (
    JointImpedanceController,
    JointImpedanceFeedforward,
    JointImpedanceGains,
)
from roboctl.controllers.joint.pd_gravity import FrictionVelocity, PDGravityController
from roboctl.controllers.joint.pid import AntiWindup, PIDController, PIDGains
from roboctl.controllers.joint.sliding_mode import (
    SlidingModeController,
    SlidingModeGains,
    SwitchingFunction,
)
from roboctl.errors import DimensionMismatch
from roboctl.models import RobotModel, load_robot, robot_description
from roboctl.models.friction import JointFriction, SigmoidFriction, ViscousCoulombFriction
from roboctl.types import FloatArray, JointReference, RobotState

from ..conftest import random_configuration
from .test_fast_equivalence import RELATIVE, assert_same, joint_cases, old_sigmoid

#: Random states per test: fewer than test_fast_equivalence's 1,000, which covers the
#: default paths; these cover branches.
STATES = 200
#: Double precision's unit roundoff: what one addition to ``θ̂`` may add to its error.
EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return robot_description("panda").build_model()


@pytest.fixture(scope="module")
def sigmoid() -> SigmoidFriction:
    law = robot_description("panda").friction
    assert isinstance(law, SigmoidFriction)
    return law


# -------------------------------------------------------------------------------- friction


def test_sigmoid_friction_of_many_velocities_is_that_of_each_row(sigmoid: SigmoidFriction):
    # Batched laws and identification call it with (N, n) (and lists, numbers): the same
    # kernel row by row, so bit for bit the one-vector result.
    rng = np.random.default_rng(1)
    rows = rng.uniform(-3.0, 3.0, (STATES, sigmoid.dof))
    batched = sigmoid.torque(rows)
    np.testing.assert_array_equal(batched, np.array([sigmoid.torque(v) for v in rows]))
    assert_same(batched, old_sigmoid(sigmoid, rows))
    np.testing.assert_array_equal(sigmoid.torque(list(rows[0])), sigmoid.torque(rows[0]))
    np.testing.assert_array_equal(
        sigmoid.torque(0.5),
        sigmoid.torque(np.full(sigmoid.dof, 0.5)),  # type: ignore[arg-type]
    )
    strided = np.repeat(rows[0], 2)[::2]  # a non-contiguous view
    np.testing.assert_array_equal(sigmoid.torque(strided), sigmoid.torque(rows[0]))


def test_sigmoid_friction_refuses_a_velocity_of_another_length(sigmoid: SigmoidFriction):
    with pytest.raises(
        DimensionMismatch, match=r"friction velocity v has shape \(8,\), expected \(7,\)"
    ):
        sigmoid.torque(np.zeros(sigmoid.dof + 1))
    with pytest.raises(DimensionMismatch, match=r"shape \(3, 8\)"):
        sigmoid.torque(np.zeros((3, sigmoid.dof + 1)))


def test_sigmoid_tanh_form_cannot_be_changed_through_the_property(sigmoid: SigmoidFriction):
    with pytest.raises(ValueError, match="read-only"):
        sigmoid.tanh_form[0, 0] = 1.0


# ------------------------------------------------------- PD + gravity and computed torque


def viscous_coulomb(model: RobotModel) -> ViscousCoulombFriction:
    return ViscousCoulombFriction(viscous=np.full(model.dof, 0.3), coulomb=np.full(model.dof, 0.8))


@pytest.mark.parametrize("velocity", list(FrictionVelocity))
@pytest.mark.parametrize("kind", ["sigmoid", "viscous_coulomb"])
def test_pd_laws_compensate_every_friction_at_either_velocity(
    model: RobotModel, sigmoid: SigmoidFriction, velocity: FrictionVelocity, kind: str
):
    # The sigmoid is fused into the kernels; any other JointFriction is called after them.
    friction: JointFriction = sigmoid if kind == "sigmoid" else viscous_coulomb(model)
    pd_gains = PDGains.critically_damped(model, natural_frequency=20.0)
    ct_gains = ComputedTorqueController.default_gains(model)
    pd = PDGravityController(model, pd_gains, friction=friction, friction_velocity=velocity)
    ct = ComputedTorqueController(model, ct_gains, friction=friction, friction_velocity=velocity)
    for state, ref in joint_cases(model, 21)[:STATES]:
        tau_f = friction.torque(ref.v if velocity is FrictionVelocity.REFERENCE else state.v)
        e, de = ref.q - state.q, ref.v - state.v
        old_pd = model.gravity(state.q) + pd_gains.kp * e + pd_gains.kd * de + tau_f
        assert_same(pd.compute(state, ref).tau, old_pd)
        a = ct_gains.kp * e + ct_gains.kd * de + ref.a
        assert_same(ct.compute(state, ref).tau, model.inverse_dynamics(state.q, state.v, a) + tau_f)


def strided(state: RobotState, ref: JointReference) -> tuple[RobotState, JointReference]:
    """The same state and reference as every-other-element views of larger arrays."""

    def view(x: FloatArray) -> FloatArray:
        return np.repeat(x, 2)[::2]

    return (
        RobotState(state.t, view(state.q), view(state.v)),
        JointReference(ref.t, view(ref.q), view(ref.v), view(ref.a)),
    )


def test_every_joint_kernel_takes_strided_arrays(model: RobotModel, sigmoid: SigmoidFriction):
    # A state sliced out of a larger log is not contiguous: the kernels must read it right.
    gains = PDGains.critically_damped(model, natural_frequency=20.0)
    laws = [
        PDGravityController(model, gains, friction=sigmoid),
        ComputedTorqueController(
            model, ComputedTorqueController.default_gains(model), friction=sigmoid
        ),
        SlidingModeController(model, SlidingModeGains.defaults(model)),
        JointImpedanceController(model, JointImpedanceGains.defaults(model)),
        AdaptiveController(
            model,
            AdaptiveGains.defaults(model),
            control_period=1e-3,
            adapted=AdaptedParameters.PAYLOAD,
        ),
        PIDController(model, PIDGains.defaults(model), control_period=1e-3),
    ]
    for state, ref in joint_cases(model, 22)[:20]:
        state_view, ref_view = strided(state, ref)
        for law in laws:
            law.reset(state)
            contiguous = law.compute(state, ref).tau
            law.reset(state)
            np.testing.assert_array_equal(law.compute(state_view, ref_view).tau, contiguous)


# ------------------------------------------------------------ sliding mode and impedance


def test_sign_switching_is_zero_on_the_surface(model: RobotModel):
    # s = 0 exactly (state on the reference): sign(0) = 0, the torque is the model's alone.
    controller = SlidingModeController(
        model, SlidingModeGains.defaults(model), switching=SwitchingFunction.SIGN
    )
    rng = np.random.default_rng(23)
    q, v, a = random_configuration(model, rng), rng.uniform(-1, 1, model.dof), np.zeros(model.dof)
    tau = controller.compute(RobotState(0.0, q, v), JointReference(0.0, q, v, a)).tau
    np.testing.assert_array_equal(tau, model.inverse_dynamics(q, v, a))


def test_gravity_only_joint_impedance(model: RobotModel):
    gains = JointImpedanceGains.defaults(model)
    controller = JointImpedanceController(
        model, gains, feedforward=JointImpedanceFeedforward.GRAVITY
    )
    for state, ref in joint_cases(model, 24)[:STATES]:
        old = (gains.stiffness * (ref.q - state.q) + gains.damping * (ref.v - state.v)
               + model.gravity(state.q))  # fmt: skip
        assert_same(controller.compute(state, ref).tau, old)


# ------------------------------------------------------------------------------------- PID


class OldPID:
    """PIDController's NumPy tick as it was before its kernel (the reference)."""

    def __init__(self, c: PIDController, state: RobotState) -> None:
        g, dt = c.gains, c.control_period
        self.kp, self.kd, self.ki_dt = g.kp, g.kd, g.ki * dt
        self.kt_dt = np.where(g.ki > 0, g.tracking_gain * dt, 0.0)
        tf = g.derivative_time_constant
        self.alpha = np.where(tf > 0, -np.expm1(-dt / np.where(tf > 0, tf, 1.0)), 1.0)
        self.tau_max = c.model.limits.torque_max
        self.anti_windup = c.anti_windup
        self.integral = np.zeros(c.dof)
        self.v_f = np.array(state.v, dtype=float)

    def compute(self, state: RobotState, ref: JointReference) -> FloatArray:
        e = ref.q - state.q
        self.v_f += self.alpha * (state.v - self.v_f)
        u = self.kp * e + self.integral - self.kd * self.v_f
        tau = np.minimum(np.maximum(u, -self.tau_max), self.tau_max)
        increment = self.ki_dt * e
        if self.anti_windup is AntiWindup.CLAMPING:
            increment[(u != tau) & (e * u > 0)] = 0.0
        elif self.anti_windup is AntiWindup.BACK_CALCULATION:
            increment += self.kt_dt * (tau - u)
        self.integral += increment
        result: FloatArray = tau
        return result


@pytest.mark.parametrize("anti_windup", list(AntiWindup))
def test_pid_ticks_as_before(model: RobotModel, anti_windup: AntiWindup):
    # References ±0.2 rad off with Kp = 3ω² Mii saturate the proximal joints, so every
    # anti-windup branch runs; the memory (filter, integral) carries over all the ticks.
    controller = PIDController(
        model, PIDGains.defaults(model), control_period=1e-3, anti_windup=anti_windup
    )
    cases = joint_cases(model, 25)[:STATES]
    controller.reset(cases[0][0])
    old = OldPID(controller, cases[0][0])
    saturated = False
    for state, ref in cases:
        tau = controller.compute(state, ref).tau
        assert_same(tau, old.compute(state, ref))
        assert_same(controller.integral, old.integral)
        saturated |= bool((np.abs(tau) == model.limits.torque_max).any())
    assert saturated


# -------------------------------------------------------------------------------- adaptive


def adaptive_reference(
    c: AdaptiveController, state: RobotState, ref: JointReference, theta: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The law's torque, next estimate and step from ``theta``, in NumPy from the public
    regressor (itself checked against the three-pass regressor in test_fast_equivalence)."""
    model, g = c.model, c.gains
    e, de = ref.q - state.q, ref.v - state.v
    s = de + g.bandwidth * e
    a_r = ref.a + g.bandwidth * de
    Y = slotine_li_regressor(model, state.q, state.v, ref.v + g.bandwidth * e, a_r)
    S, offset = c.parameter_map.basis, c.parameter_map.offset
    tau = Y @ (offset + S @ theta) + model.armature * a_r + g.damping * s
    gradient = (Y @ S).T @ s - c.leakage * (theta - c.initial_estimate)
    gamma = g.adaptation_gain
    step = c.control_period * (gamma @ gradient if gamma.ndim == 2 else gamma * gradient)
    return tau, step, theta + step


def random_spd(rng: np.random.Generator, p: int, scale: float) -> FloatArray:
    A = rng.normal(size=(p, p))
    result: FloatArray = scale * (A @ A.T / p + np.eye(p))
    return result


ADAPTIVE_VARIANTS = {
    # Γ large enough that h Γ Yᵀ s moves θ̂ visibly, so that leakage and bounds matter.
    "payload, matrix Γ, leakage": (AdaptedParameters.PAYLOAD, "matrix", 5.0, False),
    "payload, bounds, leakage": (AdaptedParameters.PAYLOAD, "vector", 5.0, True),
    "all, bounds": (AdaptedParameters.ALL, "vector", 0.0, True),
    "map, matrix Γ": ("map", "matrix", 0.0, False),
}


@pytest.mark.parametrize("variant", list(ADAPTIVE_VARIANTS))
def test_adaptive_ticks_as_before(model: RobotModel, variant: str):
    adapted, gamma_kind, leakage, bounded = ADAPTIVE_VARIANTS[variant]
    rng = np.random.default_rng(26)
    if adapted == "map":  # four random combinations of the tool body's and the elbow's
        basis = np.zeros((10 * model.dof, 4))
        basis[30:50] = rng.normal(size=(20, 4))
        basis[60:70] = rng.normal(size=(10, 4))
        adapted = ParameterMap(offset=model.dynamic_parameters(), basis=basis)
    p = (adapted if isinstance(adapted, ParameterMap) else ParameterMap.of(model, adapted)).size
    gamma = random_spd(rng, p, 50.0) if gamma_kind == "matrix" else np.full(p, 50.0)
    gains = AdaptiveGains.defaults(model, adaptation_gain=1.0)
    gains = AdaptiveGains(bandwidth=gains.bandwidth, damping=gains.damping, adaptation_gain=gamma)
    options: dict[str, object] = {"leakage": leakage}
    if bounded:
        start = AdaptiveController(model, gains, control_period=1e-3, adapted=adapted)
        options["lower_bound"] = start.initial_estimate - 1e-3
        options["upper_bound"] = start.initial_estimate + 1e-3
    controller = AdaptiveController(
        model,
        gains,
        control_period=1e-3,
        adapted=adapted,
        **options,  # type: ignore[arg-type]
    )
    cases = joint_cases(model, 27)[:STATES]
    controller.reset(cases[0][0])
    used, clipped = [], False
    for state, ref in cases:
        theta = controller.parameter_estimate
        used.append(theta)
        tau, step, unclipped = adaptive_reference(controller, state, ref, theta)
        assert_same(controller.compute(state, ref).tau, tau)
        expected = unclipped
        if bounded:
            expected = np.clip(unclipped, options["lower_bound"], options["upper_bound"])  # type: ignore[call-overload]
            clipped |= bool((expected != unclipped).any())
        # θ̂ + step: the step to 1e-12 of its size, plus the addition's rounding of θ̂.
        atol = RELATIVE * np.abs(step).max() + 2 * EPS * np.abs(unclipped).max()
        np.testing.assert_allclose(controller.parameter_estimate, expected, rtol=0, atol=atol)
    assert clipped is bounded
    np.testing.assert_array_equal(controller.estimate_history, np.array(used))


@pytest.mark.parametrize("robot", ["planar2", "ur5", "iiwa14", "panda"])
def test_payload_block_equals_the_regressors_columns_on_every_robot(robot: str):
    # PAYLOAD's Y block comes from the tool body's regressor and its joint's Jacobian, the
    # nominal torque from two RNEA passes; the reference is the full regressor.
    model = load_robot(robot)
    gains = AdaptiveGains.defaults(model)
    controller = AdaptiveController(
        model, gains, control_period=1e-3, adapted=AdaptedParameters.PAYLOAD
    )
    for state, ref in joint_cases(model, 28)[:50]:
        controller.reset(state)
        tau, step, _ = adaptive_reference(controller, state, ref, controller.initial_estimate)
        assert_same(controller.compute(state, ref).tau, tau)
        step_new = controller.parameter_estimate - controller.initial_estimate
        np.testing.assert_allclose(step_new, step, rtol=0, atol=RELATIVE * np.abs(step).max())


def test_estimate_history_grows_past_its_first_buffer(model: RobotModel):
    # The kernel writes each row; the buffer doubles in Python at 1,024 rows.
    controller = AdaptiveController(
        model, AdaptiveGains.defaults(model), control_period=1e-3,
        adapted=AdaptedParameters.PAYLOAD,
    )  # fmt: skip
    state, ref = joint_cases(model, 29)[0]
    controller.reset(state)
    used = []
    for _ in range(1500):
        used.append(controller.parameter_estimate)
        controller.compute(state, ref)
    np.testing.assert_array_equal(controller.estimate_history, np.array(used))
    assert not np.array_equal(used[0], used[-1])  # the estimate moved: rows differ


WRONG_SIZE_LAWS = {
    "PDGravityController": lambda m: PDGravityController(m, PDGains.critically_damped(m)),
    "ComputedTorqueController": lambda m: ComputedTorqueController(
        m, ComputedTorqueController.default_gains(m)
    ),
    "SlidingModeController": lambda m: SlidingModeController(m, SlidingModeGains.defaults(m)),
    "JointImpedanceController": lambda m: JointImpedanceController(
        m, JointImpedanceGains.defaults(m)
    ),
    "AdaptiveController": lambda m: AdaptiveController(
        m, AdaptiveGains.defaults(m), control_period=1e-3, adapted=AdaptedParameters.PAYLOAD
    ),
    "PIDController": lambda m: PIDController(m, PIDGains.defaults(m), control_period=1e-3),
}


@pytest.mark.parametrize("name", list(WRONG_SIZE_LAWS))
@pytest.mark.parametrize("field", ["q", "v", "a"])
def test_a_reference_of_the_wrong_length_is_refused_before_any_torque(
    model: RobotModel, name: str, field: str
):
    # Compiled code checks no bounds: each kernel checks the lengths itself, and the law
    # raises a DimensionMismatch naming itself and the input, as NumPy's broadcasting did.
    law = WRONG_SIZE_LAWS[name](model)
    state, ref = joint_cases(model, 30)[0]
    law.reset(state)
    short = ref._replace(**{field: getattr(ref, field)[:-1]})
    unread = {"PIDController": ("v", "a"), "PDGravityController": ("a",)}.get(name, ())
    if field in unread:  # a reference field the law never reads may be any length
        law.compute(state, short)
        return
    with pytest.raises(DimensionMismatch, match=rf"^{name} reference\.{field} has shape \(6,\)"):
        law.compute(state, short)
