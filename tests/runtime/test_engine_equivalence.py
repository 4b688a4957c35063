"""The engine in simulated time is a plain loop of the same parts, to rounding.

``plain_loop`` below is the closed loop written out by hand — read the sensors, estimate,
sample the reference, compute, log, step — as ``simulate`` ran before it became a mode of the
engine. On the setups of the laws' theory-claim tests (computed-torque error dynamics,
PD + gravity regulation, Cartesian impedance stiffness, iterative learning) the engine's
trajectories and torques match it to 1e-12: the only difference is the tick time, ``k / rate``
in the engine and ``k · period`` here, which differ by an ulp (~1e-16 s) and move a quintic's
sample by ~1e-15 rad — orders of magnitude below the tolerance.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from roboctl.capability import Capability
from roboctl.controllers import PDGains, PDGravityController
from roboctl.controllers.controller import Controller
from roboctl.controllers.joint.computed_torque import ComputedTorqueController
from roboctl.controllers.joint.ilc import LearnedFeedforwardController
from roboctl.controllers.joint.ilc_update import IterativeLearningUpdate
from roboctl.controllers.task_space.cartesian_impedance import (
    CartesianImpedanceController,
    CartesianImpedanceGains,
)
from roboctl.estimators.kalman import KalmanVelocityEstimator
from roboctl.models import load_robot, robot_description
from roboctl.plants import JointSensors, MujocoPlant, RigidBodyPlant
from roboctl.runtime import control_loop, run_trials, simulate
from roboctl.trajectories import QuinticTrajectory, Setpoint
from roboctl.trajectories.task_space import PoseHold, TaskSpaceTrajectory
from roboctl.types import FloatArray, JointReference, RobotState

#: Engine vs plain loop: the same floating-point operations but for the tick time's last bit.
TOLERANCE = 1e-12


def plain_loop(
    plant, controller: Controller, trajectory, *, duration: float, period: float = 1e-3,
    estimator=None, feedforward: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """True joint positions and commanded torques at every tick of a hand-written loop."""
    ticks = round(duration / period)
    substeps = round(period / plant.timestep)
    start = trajectory.sample(0.0)
    q0 = start.q if isinstance(start, JointReference) else start.posture
    reading = plant.reset(q0)
    pass_wrench = bool(controller.requires & Capability.FT_SENSOR)

    def observe(reading, first: bool) -> RobotState:
        if estimator is not None:
            return estimator.reset(reading) if first else estimator.update(reading)
        return RobotState(reading.t, reading.q, reading.v, reading.wrench if pass_wrench else None)

    state = observe(reading, True)
    controller.reset(state)
    qs, taus = [], []
    for k in range(ticks):
        if k > 0:
            state = observe(reading, False)
        tau = controller.compute(state, trajectory.sample(k * period)).tau
        if feedforward is not None:
            tau = tau + feedforward[min(k, len(feedforward) - 1)]
        qs.append(plant.ground_truth().q.copy())
        taus.append(tau)
        reading = plant.step(tau, substeps)
    return np.array(qs), np.array(taus)


def assert_same(log, plain: tuple[FloatArray, FloatArray]) -> None:
    q, tau = plain
    np.testing.assert_allclose(log.q, q, rtol=TOLERANCE, atol=TOLERANCE)
    np.testing.assert_allclose(log.tau, tau, rtol=TOLERANCE, atol=TOLERANCE)


def test_computed_torque_error_dynamics_setup():
    model = load_robot("planar2")
    trajectory = QuinticTrajectory(model.home, model.home + 0.5, 1.0)

    def law() -> Controller:
        return ComputedTorqueController(model, ComputedTorqueController.default_gains(model))

    log = simulate(RigidBodyPlant(model), law(), trajectory, duration=1.5)
    assert_same(log, plain_loop(RigidBodyPlant(model), law(), trajectory, duration=1.5))


@pytest.mark.parametrize("estimated", [False, True], ids=["measured", "kalman"])
def test_pd_gravity_regulation_setup(estimated):
    description = robot_description("panda")
    model = description.build_model()
    setpoint = Setpoint(model.home + 0.2)
    sensors = JointSensors.from_counts(2**18, seed=3)

    def parts():
        plant = MujocoPlant(description, friction=description.friction, sensors=sensors)
        estimator = KalmanVelocityEstimator(1e-3, measurement_noise_std=1e-5) if estimated else None
        return plant, PDGravityController(model, PDGains.critically_damped(model)), estimator

    plant, law, estimator = parts()
    log = simulate(plant, law, setpoint, duration=1.0, estimator=estimator)
    plant, law, estimator = parts()
    assert_same(log, plain_loop(plant, law, setpoint, duration=1.0, estimator=estimator))


def test_cartesian_impedance_stiffness_setup():
    description = robot_description("panda")
    model = description.build_model()
    hold = TaskSpaceTrajectory(PoseHold(model.frame_pose(model.home)), model.home)
    push = np.array([5.0, -3.0, 8.0, 0.0, 0.0, 0.0])  # a constant wrench on the tool [N]

    def parts():
        plant = MujocoPlant(description)
        plant.set_external_wrench(push)
        law = CartesianImpedanceController(model, CartesianImpedanceGains.defaults(model))
        return plant, law

    plant, law = parts()
    log = simulate(plant, law, hold, duration=1.0)
    plant, law = parts()
    assert_same(log, plain_loop(plant, law, hold, duration=1.0))
    # The run is the one the stiffness test measures: the tool moved under the push.
    moved = model.frame_pose(log.q[-1]).translation - model.frame_pose(model.home).translation
    assert np.linalg.norm(moved) > 1e-4
    assert isinstance(hold.sample(0.0).pose, pin.SE3)


def test_iterative_learning_trials_setup():
    model = load_robot("planar2")
    trajectory = QuinticTrajectory(model.home, model.home + 0.4, 0.5)
    gains = PDGains.critically_damped(model, natural_frequency=20.0)
    update = IterativeLearningUpdate.matched_to_pd(
        gains, natural_frequency=20.0, control_period=1e-3
    )
    learner = LearnedFeedforwardController(
        PDGravityController(model, gains), np.zeros((1, model.dof)), 1e-3
    )
    engine = control_loop(RigidBodyPlant(model), learner, trajectory)
    result = run_trials(engine, learner, update, trials=3, duration=0.8, q0=model.home)
    # The same three trials by hand: run, learn, run again.
    u = np.zeros((800, model.dof))
    for trial, log in enumerate(result.logs):
        plain = plain_loop(
            RigidBodyPlant(model), PDGravityController(model, gains), trajectory,
            duration=0.8, feedforward=u,
        )  # fmt: skip
        assert_same(log, plain)
        u = update.next_feedforward(u, log)
        assert trial == 0 or result.rms_joint_error_rad[trial] < result.rms_joint_error_rad[0]
