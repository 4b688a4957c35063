"""run_trials(): iterative learning control on the Panda with a 20 % mass error."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.controllers import PDGains, PDGravityController
from roboctl.controllers.joint.ilc import LearnedFeedforwardController
from roboctl.controllers.joint.ilc_update import IterativeLearningUpdate, LearningLaw
from roboctl.models import robot_description
from roboctl.plants import MujocoPlant
from roboctl.runtime import control_loop, simulate
from roboctl.runtime.trials import TrialResult, run_trials
from roboctl.trajectories import QuinticTrajectory

from ..test_bad_input import one_line

DURATION = 1.5  # [s] per trial: a 1 s quintic, then 0.5 s of hold at the goal
MASS_ERROR = 1.2  # the plant's links are 20 % heavier than the controller's model says


def setup():
    description = robot_description("panda")
    model = description.build_model()
    gains = PDGains.critically_damped(model)  # ω = 20 rad/s, on the nominal model
    feedback = PDGravityController(model, gains)
    signs = np.where(np.arange(model.dof) % 2 == 0, 1.0, -1.0)
    goal = model.home + 0.4 * signs  # inside the joint limits
    motion = QuinticTrajectory(model.home, goal, duration=1.0)
    plant = MujocoPlant(description, mass_scale=MASS_ERROR)
    return model, gains, feedback, motion, plant


def learn(plant, feedback, motion, update, *, q0=None, **options) -> TrialResult:
    """run_trials on the engine whose servo layer is ``feedback`` plus a learned table,
    starting every trial at ``q0`` (the motion's start by default)."""
    period = 1e-3
    learner = LearnedFeedforwardController(feedback, np.zeros((1, feedback.dof)), period)
    engine = control_loop(plant, learner, motion, control_period=period)
    start = motion.sample(0.0).q if q0 is None else q0
    return run_trials(engine, learner, update, q0=start, **options)


@pytest.fixture(scope="module", params=list(LearningLaw), ids=lambda law: law.name)
def learned(request):
    model, gains, feedback, motion, plant = setup()
    update = IterativeLearningUpdate.matched_to_pd(gains, law=request.param)
    result = learn(plant, feedback, motion, update, trials=10, duration=DURATION)
    return model, feedback, motion, update, result


def test_error_shrinks_every_trial_to_under_a_tenth(learned):
    *_, result = learned
    rms = np.array(result.rms_joint_error_rad)
    assert rms.shape == (10,)
    assert (np.diff(rms) < 0).all(), rms
    assert rms[-1] < 0.1 * rms[0], rms  # 0.7 % (P) and 1.2 % (PD) in practice


def test_learned_torque_at_rest_is_the_unmodelled_weight(learned):
    # At rest at the goal the plant needs g_plant = 1.2 g_model (the links are 20 % heavier,
    # centres of mass unchanged) and the feedback supplies g_model + Kp e: once e ≈ 0 the
    # table must hold the missing 0.2 g(q_goal). The residual Kp e is ~1e-2 N·m.
    model, _, motion, _, result = learned
    missing = (MASS_ERROR - 1.0) * model.gravity(motion.q_goal)
    learned_at_rest = result.feedforward[-1][-1]
    np.testing.assert_allclose(learned_at_rest, missing, atol=0.02 * np.abs(missing).max())


def test_trials_repeat_the_same_start_and_chain_the_tables(learned):
    model, feedback, motion, update, result = learned
    assert len(result.logs) == len(result.feedforward) == 10
    np.testing.assert_array_equal(result.feedforward[0], np.zeros((1500, model.dof)))
    for k, log in enumerate(result.logs):
        assert log.metadata["trial"] == k + 1
        np.testing.assert_array_equal(log.q[0], model.home)
        np.testing.assert_array_equal(log.v[0], np.zeros(model.dof))
    for k in range(9):
        np.testing.assert_array_equal(
            result.feedforward[k + 1],
            update.next_feedforward(result.feedforward[k], result.logs[k]),
        )
    np.testing.assert_array_equal(
        result.next_feedforward, update.next_feedforward(result.feedforward[-1], result.logs[-1])
    )
    # Trial 1 has no feedforward: it is the feedback law alone, torque for torque.
    _, _, _, _, plant = setup()
    alone = simulate(plant, feedback, motion, duration=DURATION)
    np.testing.assert_array_equal(result.logs[0].tau, alone.tau)


def test_without_advance_or_q_filter_learning_stops_converging():
    # P-type learning on the same-tick error, unfiltered: the error first drops (the slow
    # part is learnt), then grows again — the high-frequency part, where the loop lags by
    # more than 90°, is amplified trial after trial (see IterativeLearningUpdate).
    _, gains, feedback, motion, plant = setup()
    update = IterativeLearningUpdate(
        law=LearningLaw.P, gamma_p=gains.kp, advance_ticks=0, cutoff_hz=None
    )
    result = learn(plant, feedback, motion, update, trials=10, duration=DURATION)
    errors = np.array(result.rms_joint_error_rad)
    best = int(np.argmin(errors))
    assert 0 < best < 9
    assert errors[-1] > 1.3 * errors[best]  # ×1.7 in practice


def test_warm_start_and_start_pose():
    model, gains, feedback, motion, plant = setup()
    update = IterativeLearningUpdate.matched_to_pd(gains)
    q0 = model.home + 0.05
    first = learn(plant, feedback, motion, update, trials=1, duration=0.2, q0=q0)
    np.testing.assert_array_equal(first.logs[0].q[0], q0)
    again = learn(
        plant,
        feedback,
        motion,
        update,
        trials=1,
        duration=0.2,
        q0=q0,
        feedforward=first.next_feedforward,
    )
    np.testing.assert_array_equal(again.feedforward[0], first.next_feedforward)


@pytest.mark.parametrize("trials", [0, -3, 2.5, True])
def test_trials_must_be_a_positive_integer(trials):
    _, gains, feedback, motion, plant = setup()
    update = IterativeLearningUpdate.matched_to_pd(gains)
    with pytest.raises(ValueError, match="trials must be a positive integer") as info:
        learn(plant, feedback, motion, update, trials=trials, duration=0.1)
    one_line(info.value)


def test_bad_feedforward_and_duration_are_rejected():
    _, gains, feedback, motion, plant = setup()
    update = IterativeLearningUpdate.matched_to_pd(gains)
    with pytest.raises(ValueError, match=r"shape \(99, 7\), expected \(100, 7\)") as info:
        learn(
            plant, feedback, motion, update, trials=2, duration=0.1, feedforward=np.zeros((99, 7))
        )
    one_line(info.value)
    with pytest.raises(ValueError, match=r"feedforward row has shape \(6,\)") as info:
        learn(
            plant, feedback, motion, update, trials=2, duration=0.1, feedforward=np.zeros((100, 6))
        )
    one_line(info.value)
    with pytest.raises(ValueError, match="not a whole number of 1000 Hz base ticks") as info:
        learn(plant, feedback, motion, update, trials=2, duration=1e-4)
    one_line(info.value)
