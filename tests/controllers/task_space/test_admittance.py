"""Admittance control: the shaper's compliant reference is the exact solution of the
admittance ODE, and an inner position loop makes the robot follow it."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from roboctl.controllers import Capability, PDGains, PDGravityController
from roboctl.controllers.task_space import (
    AdmittanceController,
    AdmittanceGains,
    AdmittanceShaper,
    CartesianImpedanceController,
    CartesianImpedanceGains,
    CoriolisCompensation,
    ImpedanceController,
    ImpedanceGains,
)
from roboctl.errors import InvalidGains, RoboctlError
from roboctl.models import load_robot, robot_description
from roboctl.plants import ForceTorqueSensor, MujocoPlant
from roboctl.runtime import simulate
from roboctl.trajectories.task_space import PoseHold, TaskSpaceTrajectory
from roboctl.types import CartesianReference, Reference, RobotState, TaskReference, TorqueCommand

from ...conftest import ROBOTS
from .helpers import check_task_space_controller, random_task_reference

PERIOD = 1e-3
WRENCH = np.array([5.0, -4.0, 6.0, 0.3, -0.2, 0.25])  # [N, N·m]


def scalar_step(t: np.ndarray, m: float, d: float, k: float, f: float) -> np.ndarray:
    """Closed-form ``e(t)`` of ``m ë + d ė + k e = f`` from rest, for each damping regime."""
    if k == 0.0:  # a pure damper: creeps at f/d after a time constant m/d
        return f / d * (t - m / d * (1.0 - np.exp(-d * t / m)))
    omega = np.sqrt(k / m)
    zeta = d / (2.0 * np.sqrt(k * m))
    if np.isclose(zeta, 1.0, rtol=1e-12):
        return f / k * (1.0 - (1.0 + omega * t) * np.exp(-omega * t))
    if zeta < 1.0:
        omega_d = omega * np.sqrt(1.0 - zeta**2)
        decay = np.exp(-zeta * omega * t)
        ratio = zeta / np.sqrt(1.0 - zeta**2)
        return f / k * (1.0 - decay * (np.cos(omega_d * t) + ratio * np.sin(omega_d * t)))
    r1, r2 = -omega * (zeta - np.sqrt(zeta**2 - 1)), -omega * (zeta + np.sqrt(zeta**2 - 1))
    return f / k * (1.0 + (r2 * np.exp(r1 * t) - r1 * np.exp(r2 * t)) / (r1 - r2))


def shaper_run(gains: AdmittanceGains, wrench: np.ndarray, ticks: int, reference_pose: pin.SE3):
    """Deviations ``x_c − x_d`` (as ``[Δp; log₃(R_c R_dᵀ)]``) at ``t_k = k h`` for a step of
    ``wrench`` applied from t = 0 (so every reading after the first reports it)."""
    shaper = AdmittanceShaper(gains, PERIOD)
    zero = np.zeros(6)
    deviations = []
    for k in range(ticks):
        reference = CartesianReference(k * PERIOD, reference_pose, zero, zero)
        compliant = shaper.update(reference, wrench)
        deviations.append(np.concatenate([
            compliant.pose.translation - reference_pose.translation,
            pin.log3(compliant.pose.rotation @ reference_pose.rotation.T),
        ]))  # fmt: skip
    return np.arange(ticks) * PERIOD, np.array(deviations)


def test_the_compliant_reference_is_the_exact_step_response():
    # Three regimes at once: critically damped (x, y, z), under-damped (rx, ry) and a pure
    # damper (rz). The matrix exponential is exact for a force held over each period, and a
    # step is held, so the only error is round-off (≈ 1e-15 relative); the claim is 1e-6.
    m = np.array([5.0, 5.0, 5.0, 0.1, 0.1, 0.1])
    k = np.array([500.0, 500.0, 500.0, 40.0, 40.0, 0.0])
    d = np.array([100.0, 100.0, 100.0, 0.8, 0.8, 1.0])
    gains = AdmittanceGains(inertia=m, damping=d, stiffness=k)
    start = pin.SE3(pin.exp3(np.array([0.3, -0.2, 0.1])), np.array([0.4, 0.1, 0.5]))
    t, deviations = shaper_run(gains, WRENCH, 1500, start)
    for axis in range(6):
        expected = scalar_step(t, m[axis], d[axis], k[axis], WRENCH[axis])
        np.testing.assert_allclose(deviations[:, axis], expected, rtol=0, atol=1e-6)
    # And the deviation is not trivially small: the check has something to fail on.
    assert np.abs(deviations[-1, :3]).min() > 5e-3


def test_coupled_gains_match_an_independent_integrator():
    # Full (non-diagonal) M, D, K against scipy's adaptive RK45 at 1e-11 tolerances.
    rng = np.random.default_rng(3)
    A = rng.normal(size=(6, 6))
    m = np.diag([4.0, 5.0, 6.0, 0.1, 0.12, 0.08]) + 0.01 * (A @ A.T)
    k = np.diag([300.0, 400.0, 500.0, 10.0, 12.0, 8.0]) + 0.5 * (A + A.T) ** 2
    d = 2.0 * np.sqrt(np.diag(k) * np.diag(m)) * np.eye(6) + 0.1 * (A @ A.T)
    gains = AdmittanceGains(inertia=m, damping=d, stiffness=k)
    t, deviations = shaper_run(gains, WRENCH, 800, pin.SE3.Identity())

    def dynamics(_t: float, z: np.ndarray) -> np.ndarray:
        return np.concatenate([z[6:], np.linalg.solve(m, WRENCH - d @ z[6:] - k @ z[:6])])

    solution = solve_ivp(dynamics, (0.0, t[-1]), np.zeros(12), t_eval=t, rtol=1e-11,
                         atol=1e-13)  # fmt: skip
    np.testing.assert_allclose(deviations, solution.y[:6].T, rtol=0, atol=1e-6)


class Recording:
    """An inner controller that remembers the tool reference it was asked to track."""

    requires: Capability = Capability.MODEL | Capability.TASK_REFERENCE

    def __init__(self, inner: CartesianImpedanceController) -> None:
        self.inner = inner
        self.poses: list[pin.SE3] = []

    @property
    def dof(self) -> int:
        """Joints of the wrapped controller."""
        return self.inner.dof

    def reset(self, state: RobotState) -> None:
        """Forget the recording."""
        self.inner.reset(state)
        self.poses = []

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """The wrapped law; records ``ref.pose``."""
        assert isinstance(ref, TaskReference)
        self.poses.append(ref.pose)
        return self.inner.compute(state, ref)


def stiff_inner(model) -> CartesianImpedanceController:
    """A position loop ~40× stiffer than the admittance (20000 N/m, 1000 N·m/rad): it yields
    only F / K ≈ 0.4 mm to the wrench the admittance yields ≈ 1 cm to."""
    gains = CartesianImpedanceGains.critically_damped(
        model, translational_stiffness=2e4, rotational_stiffness=1e3
    )
    return CartesianImpedanceController(model, gains, coriolis=CoriolisCompensation.CORIOLIS)


def test_the_robot_tracks_the_compliant_reference_within_a_millimetre():
    description = robot_description("panda")
    model = description.build_model()
    target = model.frame_pose(model.home)
    recording = Recording(stiff_inner(model))
    gains = AdmittanceGains.defaults(model)
    controller = AdmittanceController(recording, gains, PERIOD)
    plant = MujocoPlant(description, force_sensor=ForceTorqueSensor())
    plant.set_external_wrench(WRENCH)
    log = simulate(plant, controller, TaskSpaceTrajectory(PoseHold(target), model.home),
                   duration=1.5)  # fmt: skip
    # The inner loop lags x_c by its own compliance F / K_inner ≈ 0.4 mm plus the dynamic
    # lag Λ ẍ_c / K_inner ≈ 0.1 mm (ẍ_c ≤ ω² |K_d⁻¹ F| ≈ 1.6 m/s²): 1 mm has margin 2.
    lag = np.array([
        model.frame_pose(q).translation - pose.translation
        for q, pose in zip(log.q, recording.poses, strict=True)
    ])  # fmt: skip
    assert np.linalg.norm(lag, axis=1).max() < 1e-3
    # The compliant reference itself settled at x_d + K_d⁻¹ F (the admittance's claim).
    settled = recording.poses[-1].translation - target.translation
    np.testing.assert_allclose(settled, WRENCH[:3] / np.diag(gains.stiffness)[:3], rtol=1e-3)


def test_the_inner_loop_gets_the_task_reference_with_the_compliant_motion(rng):
    # Only pose, twist and acceleration are rewritten: the posture, the desired wrench and the
    # normal reach the inner loop as given, and the motion is the shaper's, bit for bit.
    model = load_robot("panda")
    gains = AdmittanceGains.defaults(model)
    recording = Recording(stiff_inner(model))
    controller = AdmittanceController(recording, gains, PERIOD)
    state = RobotState(0.0, model.home, np.zeros(7), WRENCH)
    ref = random_task_reference(model, rng, 0.0, model.home)
    shaper = AdmittanceShaper(gains, PERIOD)
    controller.reset(state)
    for _ in range(3):
        controller.compute(state, ref)
        expected = shaper.update(ref, WRENCH)
    compliant = controller.compliant_reference
    assert isinstance(compliant, TaskReference)
    assert recording.poses[-1] is compliant.pose
    assert compliant.posture is ref.posture
    assert compliant.wrench is ref.wrench
    assert compliant.normal is ref.normal
    np.testing.assert_array_equal(compliant.pose.homogeneous, expected.pose.homogeneous)
    np.testing.assert_array_equal(compliant.twist, expected.twist)
    np.testing.assert_array_equal(compliant.acceleration, expected.acceleration)
    # And the wrench did move it (F h² / m ≈ 4e-6 m after two periods): a change to see.
    offset = compliant.pose.translation - ref.pose.translation
    assert np.abs(offset).max() > 1e-6


def test_requires_is_what_the_composition_needs():
    model = load_robot("panda")
    gains = AdmittanceGains.defaults(model)
    around_cartesian = AdmittanceController(stiff_inner(model), gains, PERIOD)
    needs = Capability.MODEL | Capability.FT_SENSOR | Capability.TASK_REFERENCE
    assert around_cartesian.requires == needs
    around_impedance = AdmittanceController(
        ImpedanceController(model, ImpedanceGains.defaults(model)), gains, PERIOD
    )
    assert around_impedance.requires == needs
    # Per instance, from the inner loop: not a value the class carries.
    assert "requires" not in vars(around_cartesian)
    with pytest.raises(TypeError, match="task-space controller"):
        AdmittanceController(PDGravityController(model, PDGains.critically_damped(model)), gains,
                             PERIOD)  # fmt: skip
    description = robot_description("panda")
    trajectory = TaskSpaceTrajectory(PoseHold(model.frame_pose(model.home)), model.home)
    with pytest.raises(RoboctlError, match=r"requires .*FT_SENSOR"):
        simulate(MujocoPlant(description), around_cartesian, trajectory, duration=0.01)


def test_gains_are_validated_with_the_offending_field_named():
    with pytest.raises(InvalidGains, match=r"'damping'.*positive definite"):
        AdmittanceGains(inertia=1.0, damping=[1, 1, 1, 1, 1, 0], stiffness=0.0)
    with pytest.raises(InvalidGains, match=r"'control_period'.*positive"):
        AdmittanceShaper(AdmittanceGains.defaults(load_robot("panda")), 0.0)
    with pytest.raises(TypeError, match="inner must be a Controller"):
        AdmittanceController(object(), AdmittanceGains.defaults(load_robot("panda")), PERIOD)  # type: ignore[arg-type]


@pytest.mark.parametrize("robot", ROBOTS)
def test_conforms_on_every_robot(robot, rng):
    model = load_robot(robot)
    inner = CartesianImpedanceController(model, CartesianImpedanceGains.defaults(model))
    controller = AdmittanceController(inner, AdmittanceGains.defaults(model), PERIOD)
    check_task_space_controller(controller, model, rng)
