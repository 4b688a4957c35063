"""run_trials(): repeat one motion, learning a feedforward torque from trial to trial (ILC)."""

from __future__ import annotations

import logging
import math
from typing import Any, NamedTuple

import numpy as np

from roboctl._validation import ArrayLike
from roboctl.controllers.controller import Controller
from roboctl.controllers.joint.ilc import LearnedFeedforwardController
from roboctl.controllers.joint.ilc_update import IterativeLearningUpdate
from roboctl.errors import DimensionMismatch
from roboctl.plants.plant import Plant
from roboctl.runtime.run_log import RunLog
from roboctl.runtime.simulate import simulate
from roboctl.trajectories.trajectory import Trajectory
from roboctl.types import FloatArray

logger = logging.getLogger(__name__)


class TrialResult(NamedTuple):
    """What a series of learning trials produced.

    Attributes:
        logs: The run log of each trial, in order.
        feedforward: The feedforward table ``u_k`` [N·m], (N, n), applied in each trial.
        next_feedforward: ``u`` [N·m], (N, n), learned from the last trial: pass it as
            ``feedforward`` to carry on learning.
        rms_joint_error_rad: RMS of ``q_ref − q`` on the true state over all joints and ticks
            of each trial [rad].
    """

    logs: tuple[RunLog, ...]
    feedforward: tuple[FloatArray, ...]
    next_feedforward: FloatArray
    rms_joint_error_rad: tuple[float, ...]


def run_trials(
    plant: Plant,
    feedback: Controller,
    trajectory: Trajectory,
    update: IterativeLearningUpdate,
    *,
    trials: int,
    duration: float,
    control_period: float = 1e-3,
    q0: ArrayLike | None = None,
    feedforward: ArrayLike | None = None,
    metadata: dict[str, Any] | None = None,
) -> TrialResult:
    """Run ``trajectory`` ``trials`` times, learning a feedforward torque between trials.

    Trial ``k`` runs ``feedback`` plus the table ``u_k`` (a
    :class:`~roboctl.controllers.joint.ilc.LearnedFeedforwardController`) through
    :func:`~roboctl.runtime.simulate`; ``update`` then turns its log into ``u_{k+1}``. Every
    trial starts from the same state — the plant is reset to ``q0`` at rest — and the
    feedback law is reset by the loop, so its memory (integrators, estimates) does not carry
    over: only the table learns. The runtime owns this trial-to-trial loop; the controller
    only replays a table.

    Args:
        plant: The simulated robot.
        feedback: The feedback law, reset at the start of every trial.
        trajectory: The joint reference, the same in every trial.
        update: The learning law.
        trials: Number of trials, ``>= 1``.
        duration: Length of each trial [s].
        control_period: Controller period [s], an integer multiple of ``plant.timestep``.
        q0: Start joint positions [rad] of every trial; the reference at t = 0 by default.
        feedforward: ``u_1`` [N·m], (N, n) with ``N = round(duration / control_period)``;
            zeros by default.
        metadata: Extra entries for each trial's ``RunLog.metadata`` (``trial`` is added).

    Raises:
        ValueError: If ``trials`` is not a positive integer, ``duration`` is shorter than a
            control period, or ``feedforward`` does not have one row per tick.
        DimensionMismatch: If ``feedforward``'s rows do not have one entry per joint.
    """
    if isinstance(trials, bool) or not isinstance(trials, int | np.integer) or trials < 1:
        raise ValueError(f"trials must be a positive integer, got {trials!r}")
    if not (math.isfinite(duration) and math.isfinite(control_period) and control_period > 0):
        raise ValueError(
            f"duration and control_period must be finite seconds, got {duration}, {control_period}"
        )
    if not duration >= control_period:
        raise ValueError(
            f"duration must be at least one control period ({control_period} s), got {duration}"
        )
    ticks, dof = round(duration / control_period), feedback.dof
    if feedforward is None:
        u: FloatArray = np.zeros((ticks, dof))
    else:
        u = np.array(feedforward, dtype=float)
        if u.ndim == 2 and u.shape[0] == ticks and u.shape[1] != dof:
            raise DimensionMismatch("feedforward row", (dof,), u.shape[1:])
        if u.shape != (ticks, dof):
            raise ValueError(
                f"feedforward has shape {u.shape}, expected ({ticks}, {dof}): one row per "
                f"control tick of a {duration:g} s trial at {control_period:g} s, one column "
                "per joint"
            )
    start = None if q0 is None else np.asarray(q0, dtype=float)

    logs: list[RunLog] = []
    tables: list[FloatArray] = []
    rms: list[float] = []
    for trial in range(1, int(trials) + 1):
        controller = LearnedFeedforwardController(feedback, u, control_period)
        log = simulate(
            plant,
            controller,
            trajectory,
            duration=duration,
            control_period=control_period,
            q0=start,
            metadata={
                **(metadata or {}),
                "trial": trial,
                "feedback_controller": type(feedback).__name__,
            },
        )
        error = float(np.sqrt(np.mean(log.joint_error**2)))
        logger.info("trial %d: RMS joint error %.3e rad", trial, error)
        logs.append(log)
        tables.append(controller.feedforward)
        rms.append(error)
        u = update.next_feedforward(u, log)
    return TrialResult(
        logs=tuple(logs),
        feedforward=tuple(tables),
        next_feedforward=u,
        rms_joint_error_rad=tuple(rms),
    )
