"""Computed torque against the claim theory makes for it: on an exact model every joint's
error obeys ``ë + Kd ė + Kp e = 0``."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.computed_torque import ComputedTorqueController
from roboctl.controllers.joint.pd_gravity import FrictionVelocity
from roboctl.errors import DimensionMismatch, InvalidGains
from roboctl.models import load_robot, robot_description
from roboctl.plants import RigidBodyPlant
from roboctl.runtime import simulate
from roboctl.trajectories import QuinticTrajectory
from roboctl.types import JointReference, RobotState

from ..conftest import ROBOTS, random_configuration
from .test_conformance import check_controller

OMEGA = 10.0  # [rad/s], ζ = 1
SIGNS = np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0])
E0 = 0.02 * SIGNS  # [rad] initial error e(0) = q_ref(0) − q(0)
DE0 = 0.02 * np.array([2.0, 1.0, -2.0, 2.0, 2.0, -1.0, 1.0])  # [rad/s] initial ė(0)


def closed_form_error(t: np.ndarray) -> np.ndarray:
    """``e(t)`` of ``ë + 2ω ė + ω² e = 0`` (ζ = 1, a double root at −ω) from ``(E0, DE0)``:
    ``e = (c1 + c2 t) exp(−ω t)`` with ``c1 = e(0)`` and ``c2 = ė(0) + ω e(0)``."""
    t = t[:, None]
    return (E0 + (DE0 + OMEGA * E0) * t) * np.exp(-OMEGA * t)


def deviation_from_closed_form(
    control_period: float = 1e-3, *, plant_model=None, substeps: int = 1
) -> float:
    """Largest |e(t) − e_closed_form(t)| [rad] over a moving panda reference, RK4 plant."""
    model = load_robot("panda")
    reference = QuinticTrajectory(model.home, model.home + 0.2 * SIGNS, duration=1.5)
    start = reference.sample(0.0)
    # No torque limits: the claim is about the unconstrained law (the run peaks near 25 N·m
    # on joint 4, but a wrist joint must never be clipped at 12 N·m either).
    plant = RigidBodyPlant(
        plant_model or model, timestep=control_period / substeps, apply_torque_limits=False
    )
    controller = ComputedTorqueController(model, PDGains.from_natural_frequency(OMEGA, 1.0))
    log = simulate(plant, controller, reference, duration=1.5, control_period=control_period,
                   q0=start.q - E0, v0=start.v - DE0)  # fmt: skip
    return float(np.abs(log.joint_error - closed_form_error(log.t)).max())


def test_error_follows_the_closed_form_response_on_the_exact_model():
    # The torque is a zero-order hold over each 1 ms tick, which the continuous closed form
    # does not know about. Two O(dt) effects remain: the feedback acts on e(t_k) for the whole
    # tick (≈ a dt/2 delay, deviation ~ dt/2 · |ė| ~ ω dt |e|), and g(q), M(q) drift under the
    # held torque while the arm moves (acceleration error ~ dt/2 · ġ / M, passed through 1/Kp).
    # With ω = 10 rad/s, |e(0)| = 0.02 rad, |ė(0)| ≤ 0.04 rad/s and a 0.2 rad reference they
    # total ≈ 4e-5 rad, under the 1e-4 rad claim with margin 2.
    assert deviation_from_closed_form() < 1e-4


def test_the_remaining_deviation_is_the_zero_order_hold():
    # Halving the control period halves the deviation (first order in dt): it is the hold,
    # not a model error (which would not shrink with dt).
    ratio = deviation_from_closed_form(1e-3) / deviation_from_closed_form(5e-4)
    assert 1.8 < ratio < 2.2
    # Nor is it integration error: RK4 at 1 ms has a local error of order (ω h)^5 ≈ 1e-10;
    # four plant substeps per tick change nothing at the 1e-4 scale of the claim.
    fine = deviation_from_closed_form(1e-3, substeps=4)
    assert abs(fine - deviation_from_closed_form(1e-3)) < 1e-7


def test_the_check_catches_a_wrong_model():
    # The plant 2 % heavier than the model: the cancellation is no longer exact and the error
    # leaves the closed form by far more than the hold explains.
    model = load_robot("panda")
    assert deviation_from_closed_form(plant_model=model.perturbed(mass_scale=1.02)) > 1e-3


def test_one_rnea_call_is_the_full_formula():
    # τ = M (q̈_ref + Kp e + Kd ė) + C q̇ + g, formed term by term, at random states.
    model = load_robot("panda")
    rng = np.random.default_rng(7)
    gains = PDGains(kp=rng.uniform(50, 150, 7), kd=rng.uniform(5, 30, 7))
    controller = ComputedTorqueController(model, gains)
    for _ in range(5):
        q, v = random_configuration(model, rng), rng.uniform(-1, 1, 7)
        ref = JointReference(0.0, random_configuration(model, rng), rng.uniform(-1, 1, 7),
                             rng.uniform(-1, 1, 7))  # fmt: skip
        a = ref.a + gains.kp * (ref.q - q) + gains.kd * (ref.v - v)
        terms = model.at(q, v)
        expected = terms.M @ a + terms.C @ v + terms.g
        tau = controller.compute(RobotState(0.0, q, v), ref).tau
        np.testing.assert_allclose(tau, expected, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("velocity", list(FrictionVelocity))
def test_friction_compensation_adds_the_law_at_the_chosen_velocity(velocity):
    description = robot_description("panda")
    model = description.build_model()
    friction = description.friction
    gains = ComputedTorqueController.default_gains(model)
    plain = ComputedTorqueController(model, gains)
    compensated = ComputedTorqueController(
        model, gains, friction=friction, friction_velocity=velocity
    )
    state = RobotState(0.0, model.home, np.full(7, 0.3))
    ref = JointReference(0.0, model.home + 0.01, np.full(7, -0.2), np.zeros(7))
    v = ref.v if velocity is FrictionVelocity.REFERENCE else state.v
    difference = compensated.compute(state, ref).tau - plain.compute(state, ref).tau
    np.testing.assert_allclose(difference, friction.torque(v), rtol=1e-12)


def test_gains_helper_gives_the_second_order_coefficients():
    gains = PDGains.from_natural_frequency(8.0, 0.5)
    np.testing.assert_array_equal(gains.kp, [64.0])  # ω² [1/s²]
    np.testing.assert_array_equal(gains.kd, [8.0])  # 2ζω [1/s]
    defaults = ComputedTorqueController.default_gains(load_robot("ur5"))
    np.testing.assert_array_equal(defaults.kp, np.full(6, 400.0))


def test_gains_are_validated_with_the_offending_field_named():
    with pytest.raises(InvalidGains, match=r"'kp'.*positive"):
        PDGains(kp=[1.0, 0.0], kd=[1.0, 1.0])
    with pytest.raises(InvalidGains, match=r"'kd'.*finite"):
        PDGains(kp=1.0, kd=np.inf)
    with pytest.raises(InvalidGains, match="'kd': has 3 entries but kp has 2"):
        PDGains(kp=[1.0, 2.0], kd=[1.0, 2.0, 3.0])
    with pytest.raises(InvalidGains, match="'kp': has 3 entries for a robot with 7 joints"):
        ComputedTorqueController(load_robot("panda"), PDGains(kp=[1, 2, 3], kd=1))
    with pytest.raises(InvalidGains, match=r"'natural_frequency'.*positive"):
        PDGains.from_natural_frequency(0.0)
    with pytest.raises(InvalidGains, match=r"'damping_ratio'.*non-negative"):
        PDGains.from_natural_frequency(10.0, -1.0)
    with pytest.raises(DimensionMismatch, match="friction"):
        ComputedTorqueController(
            load_robot("ur5"),
            ComputedTorqueController.default_gains(load_robot("ur5")),
            friction=robot_description("panda").friction,
        )


@pytest.mark.parametrize("robot", ROBOTS)
def test_conforms_on_every_robot(robot, rng):
    model = load_robot(robot)
    check_controller(ComputedTorqueController(model, ComputedTorqueController.default_gains(model)),
                     model, rng)  # fmt: skip
