"""run_trials(): repeat one motion, learning a feedforward torque from trial to trial (ILC)."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from roboctl._validation import ArrayLike
from roboctl.controllers.joint.ilc import LearnedFeedforwardController
from roboctl.controllers.joint.ilc_update import IterativeLearningUpdate
from roboctl.errors import DimensionMismatch
from roboctl.runtime.executor import MultiRateExecutor
from roboctl.runtime.run_log import RunLog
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
    engine: MultiRateExecutor,
    learner: LearnedFeedforwardController,
    update: IterativeLearningUpdate,
    *,
    trials: int,
    duration: float,
    q0: ArrayLike,
    feedforward: ArrayLike | None = None,
    metadata: Mapping[str, Any] | None = None,
) -> TrialResult:
    """Run the engine's reference ``trials`` times, learning a feedforward torque between
    trials (iterative learning control).

    Trial ``k`` runs the engine — whose servo layer is ``learner``, a feedback law plus the
    table ``u_k`` — for ``duration``; ``update`` then turns its log into ``u_{k+1}``. Every
    trial starts from the same state — the plant is reset to ``q0`` at rest — and the
    feedback law is reset by the engine, so its memory (integrators, estimates) does not carry
    over: only the table learns. The runtime owns this trial-to-trial loop; the controller
    only replays a table.

    Args:
        engine: The engine, with ``learner`` as (or inside) its servo layer.
        learner: The feedback law plus feed-forward table the engine runs.
        update: The learning law.
        trials: Number of trials, ``>= 1``.
        duration: Length of each trial [s], a whole number of control periods.
        q0: Start joint positions [rad] of every trial.
        feedforward: ``u_1`` [N·m], (N, n) with ``N`` the ticks of a trial; zeros by default.
        metadata: Extra entries for each trial's ``RunLog.metadata`` (``trial`` is added).

    Raises:
        ValueError: If ``trials`` is not a positive integer, ``duration`` is not a whole
            number of control periods, or ``feedforward`` does not have one row per tick.
        DimensionMismatch: If ``feedforward``'s rows do not have one entry per joint.
    """
    if isinstance(trials, bool) or not isinstance(trials, int | np.integer) or trials < 1:
        raise ValueError(f"trials must be a positive integer, got {trials!r}")
    ticks, dof = engine.ticks(duration), learner.dof
    if feedforward is None:
        u: FloatArray = np.zeros((ticks, dof))
    else:
        u = np.array(feedforward, dtype=float)
        if u.ndim == 2 and u.shape[0] == ticks and u.shape[1] != dof:
            raise DimensionMismatch("feedforward row", (dof,), u.shape[1:])
        if u.shape != (ticks, dof):
            raise ValueError(
                f"feedforward has shape {u.shape}, expected ({ticks}, {dof}): one row per "
                f"control tick of a {duration:g} s trial, one column per joint"
            )
    logs: list[RunLog] = []
    tables: list[FloatArray] = []
    rms: list[float] = []
    for trial in range(1, int(trials) + 1):
        learner.set_feedforward(u)
        result = engine.run(
            duration,
            q0=q0,
            metadata={
                **(metadata or {}),
                "trial": trial,
                "feedback_controller": type(learner.feedback).__name__,
            },
        )
        log = result.log
        if log is None:  # pragma: no cover - run() records a log by default
            raise RuntimeError("the engine recorded no log")
        error = float(np.sqrt(np.mean(log.joint_error**2)))
        logger.info("trial %d: RMS joint error %.3e rad", trial, error)
        logs.append(log)
        tables.append(learner.feedforward)
        rms.append(error)
        u = update.next_feedforward(u, log)
    return TrialResult(
        logs=tuple(logs),
        feedforward=tuple(tables),
        next_feedforward=u,
        rms_joint_error_rad=tuple(rms),
    )
