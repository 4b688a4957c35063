"""Standard metrics of a closed-loop run."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from roboctl.runtime.run_log import RunLog


class RunSummary(NamedTuple):
    """Headline numbers of one run.

    Attributes:
        rms_joint_error_rad: RMS of ``q_ref − q`` over all joints and ticks [rad].
        max_joint_error_rad: Largest ``|q_ref − q|`` of any joint at any tick [rad].
        final_joint_error_rad: Largest ``|q_ref − q|`` at the last tick [rad].
        max_abs_torque_nm: Largest applied ``|τ|`` [N·m].
        compute_us_p50: Median controller compute time per tick [µs].
        compute_us_p99: 99th percentile of the compute time [µs].
        realtime_factor: Simulated time over wall time, logging included.
        steps: Number of control ticks.
        rms_velocity_error_rad_s: RMS of estimated minus true joint velocity [rad/s] when an
            estimator was in the loop, else ``None``.
    """

    rms_joint_error_rad: float
    max_joint_error_rad: float
    final_joint_error_rad: float
    max_abs_torque_nm: float
    compute_us_p50: float
    compute_us_p99: float
    realtime_factor: float
    steps: int
    rms_velocity_error_rad_s: float | None = None


def summarize(log: RunLog) -> RunSummary:
    """The :class:`RunSummary` of ``log`` (errors on the true state)."""
    error = log.joint_error
    compute_us = log.compute_time * 1e6
    return RunSummary(
        rms_joint_error_rad=float(np.sqrt(np.mean(error**2))),
        max_joint_error_rad=float(np.abs(error).max()),
        final_joint_error_rad=float(np.abs(error[-1]).max()),
        max_abs_torque_nm=float(np.abs(log.tau_applied).max()),
        compute_us_p50=float(np.percentile(compute_us, 50)),
        compute_us_p99=float(np.percentile(compute_us, 99)),
        realtime_factor=float(log.metadata.get("realtime_factor", float("nan"))),
        steps=log.steps,
        rms_velocity_error_rad_s=(
            None
            if log.metadata.get("estimator") is None
            else float(np.sqrt(np.mean(log.velocity_error**2)))
        ),
    )
