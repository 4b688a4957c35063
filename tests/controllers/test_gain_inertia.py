"""The inertia that scales torque gains (``gain_inertia``) and what it promises: the default
gains and the safety layer's hold keep the loop sampled at 1 kHz stable on any arm, also one
whose joints couple into a mode far lighter than each joint alone.

The claims are the linear ones at the home pose, at rest, with gravity compensated: the loop
``M ë = −Kp e − Kd ė`` with the torque held over each control period (a zero-order hold, as
the engine does) is stable when the spectral radius of its exact discretisation is below 1.
The xArm7's URDF (joints 1 and 3 in line at its home) and the Kinova's (light wrist) are the
cases where the plain ``diag M`` loses that; the built-in arms keep ``diag M`` exactly.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from roboctl.capability import Capability
from roboctl.controllers.gains import MODE_SPEED_UP_MAX, PDGains, gain_inertia, mode_speed_ups
from roboctl.controllers.joint.joint_impedance import JointImpedanceGains
from roboctl.controllers.joint.pid import PIDGains
from roboctl.models import robot_description
from roboctl.models.description import RobotDescription
from roboctl.models.robot_model import RobotModel
from roboctl.plants.rigid_body_plant import RigidBodyPlant
from roboctl.runtime import simulate
from roboctl.runtime.safety import SafetyController
from roboctl.runtime.safety_events import TripSource
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.trajectories.setpoint import Setpoint
from roboctl.types import Reference, RobotState, TorqueCommand

from ..models.test_robot_corpus import ROBOTS

#: Arms whose plain diagonal drives a coupled mode more than 16 times faster than one joint.
LIGHT_MODES = {
    "xarm7": ROBOTS / "xarm_description/urdf/xarm7.urdf",
    "kinova": ROBOTS / "kinova_description/robots/kinova.urdf",
}
BUILTIN = ("panda", "planar2", "ur5", "iiwa14")
DT = 1e-3  # the default control period [s]


def model_of(name: str) -> RobotModel:
    if name in LIGHT_MODES:
        return RobotDescription.from_file(LIGHT_MODES[name]).build_model()
    return robot_description(name).build_model()


def sampled_radius(mass: np.ndarray, kp: np.ndarray, kd: np.ndarray, dt: float = DT) -> float:
    """Spectral radius of ``M ë = −Kp e − Kd ė`` with the torque held over ``dt``: exactly
    ``x⁺ = (Φ − Γ K) x`` for the double integrator, ``Φ = [[I, dt I], [0, I]]`` and
    ``Γ = [[dt²/2 M⁻¹], [dt M⁻¹]]``."""
    n = mass.shape[0]
    inverse = np.linalg.inv(mass)
    eye, zero = np.eye(n), np.zeros((n, n))
    phi = np.block([[eye, dt * eye], [zero, eye]])
    gamma = np.vstack([0.5 * dt * dt * inverse, dt * inverse])
    gain = np.hstack([np.diag(kp), np.diag(kd)])
    return float(np.max(np.abs(np.linalg.eigvals(phi - gamma @ gain))))


@pytest.mark.parametrize("name", BUILTIN)
def test_the_built_in_arms_keep_the_plain_diagonal(name):
    model = model_of(name)
    mass = model.mass_matrix(model.home)
    np.testing.assert_array_equal(gain_inertia(model), np.diag(mass))
    assert mode_speed_ups(mass, np.diag(mass))[-1] <= MODE_SPEED_UP_MAX


@pytest.mark.parametrize("name", sorted(LIGHT_MODES))
def test_a_light_coupled_mode_is_held_to_the_bound_and_no_joint_gets_heavier(name):
    model = model_of(name)
    mass = model.mass_matrix(model.home)
    plain, scale = np.diag(mass), gain_inertia(model)
    assert mode_speed_ups(mass, plain)[-1] > 2 * MODE_SPEED_UP_MAX  # the case is real
    fastest = mode_speed_ups(mass, scale)[-1]
    # The bisection's largest admissible cap: at the bound, to its 60 halvings of the range.
    assert MODE_SPEED_UP_MAX * (1 - 1e-9) <= fastest <= MODE_SPEED_UP_MAX
    assert np.all(scale <= plain)
    assert np.any(scale == plain)  # the joints outside the light mode keep their Mii


def test_the_xarm7s_joints_in_line_are_the_ones_lowered():
    # At home joint 2 is at 0.018 rad: joints 1 and 3 turn about nearly the same axis, and
    # turning them against each other moves link 2 alone. Those two joints, no other.
    model = model_of("xarm7")
    lowered = gain_inertia(model) < np.diag(model.mass_matrix(model.home))
    assert np.flatnonzero(lowered).tolist() == [0, 2]


@pytest.mark.parametrize("name", [*BUILTIN, *sorted(LIGHT_MODES)])
def test_default_torque_gains_keep_the_loop_sampled_at_1khz_stable(name):
    model = model_of(name)
    mass = model.mass_matrix(model.home)
    pd = PDGains.critically_damped(model)
    impedance = JointImpedanceGains.defaults(model)
    assert sampled_radius(mass, pd.kp, pd.kd) < 1.0
    assert sampled_radius(mass, impedance.stiffness, impedance.damping) < 1.0


def test_the_plain_diagonal_would_have_made_the_xarm7s_loop_unstable():
    # What the test above guards against: ω = 20 rad/s on diag M, the default before. (On
    # the Kinova it sat at dt·λ(M⁻¹Kd) = 1.7, just inside the limit of 2.)
    model = model_of("xarm7")
    mass = model.mass_matrix(model.home)
    plain = np.diag(mass)
    assert sampled_radius(mass, 400.0 * plain, 40.0 * plain) > 1.0


@pytest.mark.parametrize("name", [*BUILTIN, *sorted(LIGHT_MODES)])
def test_pid_defaults_pass_every_modes_routh_condition_with_a_margin_of_three(name):
    # With Kp, Ki, Kd all ∝ D, mode j obeys s³ + (Kd/D)λ s² + (Kp/D)λ s + (Ki/D)λ: stable
    # iff (Kd/D)(Kp/D)λ > Ki/D (Routh), for every λ of M⁻¹D.
    model = model_of(name)
    gains = PIDGains.defaults(model)
    scale = gain_inertia(model)
    a, b, c = gains.kd / scale, gains.kp / scale, gains.ki / scale
    slowest = mode_speed_ups(model.mass_matrix(model.home), scale)[0]
    assert np.all(a * b * slowest >= 3.0 * c * (1 - 1e-12))


@pytest.mark.parametrize("name", [*BUILTIN, *sorted(LIGHT_MODES)])
def test_the_safety_holds_damping_and_wall_stay_inside_the_sampling_limit(name):
    # The hold τ = g − D q̇ on its own: q̇⁺ = (I − dt M⁻¹D) q̇, whose eigenvalues are
    # 1 − dt·λ(M⁻¹D); the documented bound is dt·λ ≤ 0.5 (the hold never overshoots).
    # The wall K alone: ω·dt ≤ 0.5 for every mode of M⁻¹K.
    model = model_of(name)
    mass = model.mass_matrix(model.home)
    limits = SafetyLimits.from_model(model, control_period=DT)
    assert DT * mode_speed_ups(mass, limits.hold_damping)[-1] <= 0.5 * (1 + 1e-9)
    walls = limits.position_stiffness > 0
    if walls.any():
        assert DT * np.sqrt(mode_speed_ups(mass, limits.position_stiffness)[-1]) <= 0.5 + 1e-9


def test_the_kinovas_torque_based_hold_would_have_shaken_it():
    # A fifth of the torque over the speed limit, the hold damping before: unstable sampled.
    model = model_of("kinova")
    mass = model.mass_matrix(model.home)
    torque_based = 0.2 * model.limits.torque_max / model.limits.velocity_max
    assert DT * mode_speed_ups(mass, torque_based)[-1] > 2.0


def hold_after_a_trip(hold_damping: np.ndarray | None) -> tuple[np.ndarray, int]:
    """The Kinova on the exact-model plant, pushed at its wrist until the velocity guard
    trips, then held: the kinetic energy ``½ q̇ᵀ M q̇`` [J] every tick, and the trip's tick."""
    model = model_of("kinova")
    limits = SafetyLimits.from_model(model, control_period=DT)
    if hold_damping is not None:
        limits = dataclasses.replace(limits, hold_damping=hold_damping)
    push = model.gravity(model.home)
    push[4] += 0.5  # [N·m] on the light wrist: past its 0.84 rad/s within 10 ms
    guarded = SafetyController(Pushing(push), model, limits, control_period=DT)
    log = simulate(RigidBodyPlant(model), guarded, Setpoint(model.home), duration=0.3)
    (trip,) = guarded.trips
    assert trip.source is TripSource.VELOCITY_LIMIT
    q, v = np.asarray(log.q), np.asarray(log.v)
    energy = np.array([0.5 * vk @ model.mass_matrix(qk) @ vk for qk, vk in zip(q, v, strict=True)])
    return energy, round(trip.t / DT)


def test_the_hold_after_a_trip_takes_the_energy_out_of_a_light_wristed_arm():
    # The hold τ = g(q) − D q̇ on the exact-model plant: d/dt ½ q̇ᵀMq̇ = −q̇ᵀ D q̇ ≤ 0, so the
    # sampled hold must not add energy. It may lag the continuous decay by the terms the
    # frozen-M picture leaves out (M changes as the wrist turns): a 1 % allowance.
    energy, tick = hold_after_a_trip(None)
    assert np.max(energy[tick:]) <= 1.01 * energy[tick]
    assert energy[-1] < 0.01 * energy[tick]  # and brings the arm nearly to rest
    # The torque-based damping, the default before, drives the wrist to tens of rad/s.
    model = model_of("kinova")
    before, tick = hold_after_a_trip(0.2 * model.limits.torque_max / model.limits.velocity_max)
    assert np.max(before[tick:]) > 100 * before[tick]


class Pushing:
    """A law that commands the same torque every tick (the arm's gravity plus a push)."""

    requires = Capability.NONE

    def __init__(self, tau: np.ndarray) -> None:
        self.tau = tau

    @property
    def dof(self) -> int:
        return self.tau.size

    def reset(self, state: RobotState) -> None:
        pass

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        return TorqueCommand(self.tau.copy())
