"""iLQR model predictive control against the claims its design makes: it regulates, its local
policy is the LQR of the linearised model, and its weights make that LQR computed torque."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.linalg

from roboctl.controllers.joint.mpc import MPCController, MPCSettings
from roboctl.errors import DimensionMismatch, InvalidGains
from roboctl.models import load_robot
from roboctl.models.robot_model import Payload
from roboctl.plants import RigidBodyPlant
from roboctl.runtime import simulate
from roboctl.trajectories.setpoint import Setpoint
from roboctl.types import JointReference, RobotState

from ..conftest import ROBOTS
from .test_conformance import check_controller

OFFSET = 0.1 * np.array([1.0, -1.0, 1.0, 1.0, -1.0, 1.0, -1.0])  # [rad] start − goal


@pytest.mark.parametrize("robot", ROBOTS)
def test_mpc_conforms(robot, rng):
    model = load_robot(robot)
    controller = MPCController(model, MPCSettings.defaults(model), control_period=1e-3)
    check_controller(controller, model, rng)


def test_mpc_regulates_panda_to_the_setpoint_within_a_millimetre():
    # Exact model; 0.1 rad on every joint (≈ 11 cm at the tool). With ω = 20 rad/s, ζ = 1 the
    # equivalent loop's error decays like (1 + ωt) e^{−ωt}: below 1e-5 of the start after
    # 1 s, so the 1 mm claim holds with a wide margin; the re-solves every 10 ms must not
    # leave a steady-state offset (the equilibrium u = g(q_goal) is exact in the model).
    model = load_robot("panda")
    goal = model.home
    controller = MPCController(model, MPCSettings.defaults(model), control_period=1e-3)
    log = simulate(RigidBodyPlant(model), controller, Setpoint(goal), duration=1.5,
                   q0=goal + OFFSET)  # fmt: skip
    target = model.frame_pose(goal).translation
    error = [np.linalg.norm(model.frame_pose(q).translation - target) for q in log.q]
    assert error[0] > 0.05
    assert max(error[1000:]) < 1e-3  # [m] from t = 1 s on
    assert error[-1] < 1e-6
    # The torques stay within panda's limits without the problem constraining them.
    assert (np.abs(log.tau).max(axis=0) <= model.limits.torque_max).all()


class GravityError:
    """An exact residual for a regulation task: ``r(q) = g_true(q) − g_model(q)``, with its
    Jacobian by central differences (step 1e-6 rad: error ≈ 1e-10 N·m/rad)."""

    def __init__(self, truth, model):
        self.truth, self.model = truth, model

    def torque(self, q):
        return self.truth.gravity(q) - self.model.gravity(q)

    def torque_and_jacobians(self, q, v):
        n = q.size
        jacobian = np.empty((n, n))
        for i in range(n):
            step = np.zeros(n)
            step[i] = 1e-6
            jacobian[:, i] = (self.torque(q + step) - self.torque(q - step)) / 2e-6
        return self.torque(q), jacobian, np.zeros((n, n))


def test_a_residual_torque_enters_the_mpc_model():
    # Plant: panda + 3 kg payload. MPC on the nominal model holds the setpoint with an offset
    # (its equilibrium torque is the nominal gravity); adding the exact gravity error as the
    # residual makes the model's equilibrium the plant's, so the offset vanishes (the
    # payload's inertia error remains in the model, but only matters while moving).
    model = load_robot("panda")
    truth = model.perturbed(payload=Payload(3.0, (0.0, 0.0, 0.05)))
    goal = model.home
    target = truth.frame_pose(goal).translation
    errors = []
    for residual in (None, GravityError(truth, model)):
        controller = MPCController(model, MPCSettings(), control_period=1e-3, residual=residual)
        log = simulate(RigidBodyPlant(truth), controller, Setpoint(goal), duration=1.5,
                       q0=goal + OFFSET)  # fmt: skip
        errors.append(np.linalg.norm(truth.frame_pose(log.q[-1]).translation - target))
    assert errors[0] > 5e-3  # [m]
    assert errors[1] < 1e-6


def equilibrium_gain(robot: str, settings: MPCSettings) -> tuple[np.ndarray, MPCController]:
    """``K₀`` of the MPC started at rest on its setpoint (``home``), and the controller."""
    model = load_robot(robot)
    controller = MPCController(model, settings, control_period=1e-3)
    q = model.home
    zeros = np.zeros(model.dof)
    state = RobotState(0.0, q, zeros)
    controller.reset(state)
    tau = controller.compute(state, JointReference(0.0, q, zeros, zeros)).tau
    # At the equilibrium the optimum is to hold gravity.
    np.testing.assert_allclose(tau, model.gravity(q), atol=1e-9)
    return controller.policy_gain(), controller


@pytest.mark.parametrize("robot", ["planar2", "panda"])
def test_policy_at_rest_is_the_discrete_lqr_of_the_linearised_model(robot):
    # At rest on the setpoint the iLQR problem is exactly linear-quadratic (the rollout stays
    # put), so its gain is the finite-horizon Riccati gain, which converges to the infinite-
    # horizon one at the rate of the closed-loop poles: |λ|^{2H} ≈ e^{−2·0.2·60} ≈ 4e-11 here.
    # Cross-check against SciPy's DARE on the same discretisation (an independent solver).
    settings = MPCSettings(horizon=60, first_iterations=1)
    K, controller = equilibrium_gain(robot, settings)
    model = controller.model
    n, dt = model.dof, settings.knot_period
    q, zeros = model.home, np.zeros(model.dof)
    A, B = controller._linearisation(q, zeros, model.gravity(q))
    M_inv = np.linalg.inv(model.mass_matrix(q))
    Q, R = dt * controller._Q, dt * (M_inv.T @ M_inv)
    S = scipy.linalg.solve_discrete_are(A, B, Q, R)
    K_dare = -np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
    # Riccati convergence (above) and the DARE solver's own rounding, ~1e-9 on these scales.
    np.testing.assert_allclose(K, K_dare, rtol=1e-6, atol=1e-6 * np.abs(K_dare).max())
    assert n == K.shape[0]


def test_weights_make_the_policy_computed_torque_as_the_knots_shrink():
    # The weights are the LQR of q̈ = u whose law is u = −ω² e − 2ζω ė; with R = M⁻ᵀM⁻¹ the
    # MPC's gain must approach K = −M [ω² I, 2ζω I] as Δt → 0, at first order in ω Δt.
    omega = 20.0
    deviations = []
    for dt in (1e-2, 1e-3):
        horizon = round(0.4 / dt)  # 8 time constants: Riccati fully converged
        settings = MPCSettings(natural_frequency=omega, knot_period=dt, horizon=horizon,
                               replan_every=1, first_iterations=1)  # fmt: skip
        K, controller = equilibrium_gain("planar2", settings)
        M = controller.model.mass_matrix(controller.model.home)
        expected = -np.hstack([omega**2 * M, 2 * omega * M])
        deviations.append(np.abs(K - expected).max() / np.abs(expected).max())
    assert deviations[1] < 0.05  # ω Δt = 0.02
    assert 5 < deviations[0] / deviations[1] < 20  # first order: 10× smaller Δt, ≈ 10×


def test_each_iteration_lowers_the_cost_and_the_first_solve_converges():
    model = load_robot("panda")
    state = RobotState(0.0, model.home + OFFSET, np.zeros(7))
    ref = JointReference(0.0, model.home, np.zeros(7), np.zeros(7))
    costs = []
    for iterations in (1, 2, 4, 8):
        controller = MPCController(model, MPCSettings(first_iterations=iterations),
                                   control_period=1e-3)  # fmt: skip
        controller.reset(state)
        controller.compute(state, ref)
        costs.append(controller.last_cost)
    assert all(later <= earlier for earlier, later in itertools.pairwise(costs))
    # Gauss–Newton on a mildly nonlinear problem: the last steps change little.
    assert (costs[-2] - costs[-1]) < 1e-3 * costs[-1]


def test_settings_and_arguments_are_validated():
    model = load_robot("planar2")
    with pytest.raises(InvalidGains, match=r"'horizon'.*positive integer"):
        MPCSettings(horizon=0)
    with pytest.raises(InvalidGains, match=r"'replan_every'.*positive integer"):
        MPCSettings(replan_every=2.5)
    with pytest.raises(InvalidGains, match=r"'damping_ratio'.*1/√2"):
        MPCSettings(damping_ratio=0.5)
    with pytest.raises(InvalidGains, match=r"'knot_period'.*positive"):
        MPCSettings(knot_period=-1.0)
    assert MPCSettings(horizon=30.0).horizon == 30  # registry overrides arrive as floats
    with pytest.raises(ValueError, match=r"outlasts the 0\.05 s horizon"):
        MPCController(model, MPCSettings(horizon=5, replan_every=100), control_period=1e-3)
    with pytest.raises(ValueError, match="control_period must be a positive number"):
        MPCController(model, MPCSettings(), control_period=0.0)
    controller = MPCController(model, MPCSettings(), control_period=1e-3)
    with pytest.raises(DimensionMismatch):
        controller.reset(RobotState(0.0, np.zeros(3), np.zeros(3)))
