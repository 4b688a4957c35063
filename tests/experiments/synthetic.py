"""Hand-made RunLogs: a few ticks of chosen series, everything else zero (or NaN where the
simulator writes NaN: task references of joint runs, the desired wrench and contact normal in
free space, a missing F/T sensor)."""

from __future__ import annotations

import numpy as np

from roboctl.runtime.run_log import RunLog


def synthetic_log(t, q, *, metadata=None, **series) -> RunLog:
    """A RunLog with times ``t`` [s] and true positions ``q`` [rad] (N, n); any other series by
    keyword (``q_ref``, ``v``, ``tau``, ``tau_applied``, ``wrench``, ``task_wrench_ref``,
    ``task_normal``, ``compute_time``, ...) and the run's ``metadata`` dict."""
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        q = q[:, None]
    steps, n = q.shape
    zeros = np.zeros((steps, n))
    arrays = {
        name: zeros
        for name in (
            "v", "q_measured", "v_measured", "q_estimated", "v_estimated", "q_ref", "v_ref",
            "a_ref", "tau", "tau_applied",
        )
    }  # fmt: skip
    arrays.update(
        compute_time=np.full(steps, 1e-6),
        task_position_ref=np.full((steps, 3), np.nan),
        task_rotation_ref=np.full((steps, 9), np.nan),
        task_wrench_ref=np.full((steps, 6), np.nan),
        task_normal=np.full((steps, 3), np.nan),
        wrench=np.zeros((steps, 6)),
        wrench_measured=np.full((steps, 6), np.nan),
    )
    for name, value in series.items():
        value = np.asarray(value, dtype=float)
        if value.ndim == 1 and name not in ("compute_time",):
            value = value[:, None]
        arrays[name] = value
    return RunLog(t=t, q=q, **arrays, metadata=dict(metadata or {}))
