"""The run logs of N robots run together: one row per tick for every world, then one
:class:`~roboctl.runtime.run_log.RunLog` per world, laid out as the engine's recorder lays
out a single run's (joint references, free space: task series NaN, tool wrench zero)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from roboctl.runtime.run_log import RunLog
from roboctl.types import FloatArray


class BatchRecorder:
    """Preallocated ``(ticks, N, n)`` series of a batched joint-space run.

    Args:
        num_worlds: ``N``.
        dof: Joints per world.
        ticks: Control ticks of the run.
        estimated: Whether an estimator sits between the sensors and the law (the estimate
            series are then recorded apart from the measurements).
    """

    def __init__(self, num_worlds: int, dof: int, ticks: int, estimated: bool) -> None:
        shape = (ticks, num_worlds, dof)
        self.estimated = estimated
        self.t = np.empty(ticks)
        self.q = np.empty(shape)
        self.v = np.empty(shape)
        self.q_measured = np.empty(shape)
        self.v_measured = np.empty(shape)
        self.v_estimated = np.empty(shape) if estimated else self.v_measured
        self.q_ref = np.empty((ticks, dof))
        self.v_ref = np.empty((ticks, dof))
        self.a_ref = np.empty((ticks, dof))
        self.tau = np.empty(shape)
        self.tau_applied = np.empty(shape)
        self.compute_time = np.empty(ticks)

    def record(
        self,
        k: int,
        t: float,
        truth: tuple[FloatArray, FloatArray],
        measured: tuple[FloatArray, FloatArray],
        v_estimated: FloatArray,
        reference: tuple[FloatArray, FloatArray, FloatArray],
        tau: FloatArray,
        compute_s: float,
    ) -> None:
        """Row ``k`` (tick time ``t`` [s]) before the plant steps: the true and measured
        ``(q, v)``, the estimated velocity (the estimator keeps the measured positions), the
        shared joint reference, the commanded torque and the law's compute time per world [s].
        """
        self.t[k] = t
        self.q[k], self.v[k] = truth
        self.q_measured[k], self.v_measured[k] = measured
        if self.estimated:
            self.v_estimated[k] = v_estimated
        self.q_ref[k], self.v_ref[k], self.a_ref[k] = reference
        self.tau[k] = tau
        self.compute_time[k] = compute_s

    def applied(self, k: int, tau_applied: FloatArray) -> None:
        """The torque [N·m] each world's plant applied over tick ``k``."""
        self.tau_applied[k] = tau_applied

    def log(self, world: int, metadata: Mapping[str, Any]) -> RunLog:
        """World ``world``'s run log (fresh arrays) with ``metadata``."""
        ticks = self.t.size
        i = world
        q_measured = self.q_measured[:, i].copy()
        v_measured = self.v_measured[:, i].copy()
        return RunLog(
            t=self.t.copy(),
            q=self.q[:, i].copy(),
            v=self.v[:, i].copy(),
            q_measured=q_measured,
            v_measured=v_measured,
            # The estimators batched keep the measured positions (as the single ones do).
            q_estimated=q_measured.copy() if self.estimated else q_measured,
            v_estimated=self.v_estimated[:, i].copy() if self.estimated else v_measured,
            q_ref=self.q_ref.copy(),
            v_ref=self.v_ref.copy(),
            a_ref=self.a_ref.copy(),
            tau=self.tau[:, i].copy(),
            tau_applied=self.tau_applied[:, i].copy(),
            compute_time=self.compute_time.copy(),
            task_position_ref=np.full((ticks, 3), np.nan),
            task_rotation_ref=np.full((ticks, 9), np.nan),
            task_wrench_ref=np.full((ticks, 6), np.nan),
            task_normal=np.full((ticks, 3), np.nan),
            wrench=np.zeros((ticks, 6)),  # free space: no contact, no external wrench
            wrench_measured=np.full((ticks, 6), np.nan),
            metadata=dict(metadata),
        )
