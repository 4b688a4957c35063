"""RunLog: the time series of one closed-loop run, saved to and loaded from ``.npz``."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from roboctl.errors import RoboctlError
from roboctl.types import FloatArray

_EXTRA = "extra_"
_SERIES = (
    "t",
    "q",
    "v",
    "q_measured",
    "v_measured",
    "q_estimated",
    "v_estimated",
    "q_ref",
    "v_ref",
    "a_ref",
    "tau",
    "tau_applied",
    "compute_time",
    "task_position_ref",
    "task_rotation_ref",
    "task_wrench_ref",
    "task_normal",
    "wrench",
    "wrench_measured",
)


@dataclass(frozen=True)
class RunLog:
    """One sample per control tick, taken when the controller ran.

    Attributes:
        t: Tick times [s], (N,).
        q: True joint positions [rad], (N, n).
        v: True joint velocities [rad/s], (N, n).
        q_measured: Joint positions the sensors reported [rad], (N, n).
        v_measured: Joint velocities the sensors reported [rad/s], (N, n).
        q_estimated: Joint positions the controller used [rad], (N, n): the estimator's output,
            or the measurement when no estimator is configured.
        v_estimated: Joint velocities the controller used [rad/s], (N, n).
        q_ref: Reference positions [rad], (N, n).
        v_ref: Reference velocities [rad/s], (N, n).
        a_ref: Reference accelerations [rad/s²], (N, n).
        tau: Commanded torques [N·m], (N, n).
        tau_applied: Torques the plant applied after its limits [N·m], (N, n).
        compute_time: Wall time of each ``Controller.compute`` call [s], (N,).
        task_position_ref: Tool position reference [m], world, (N, 3); NaN for joint tasks.
        task_rotation_ref: Tool orientation reference, row-major 3×3 rotation, (N, 9); NaN
            for joint tasks.
        task_wrench_ref: Desired wrench the environment exerts on the tool [N, N·m], world
            axes, linear first, (N, 6) (``TaskReference.wrench``); NaN where none was set.
        task_normal: Unit contact-surface normal of the task reference, world, (N, 3); NaN
            in free space.
        wrench: True wrench on the tool [N, N·m], world axes, linear first, (N, 6).
        wrench_measured: F/T sensor reading [N, N·m], (N, 6); NaN without a sensor.
        extras: Series the controller chose to log (e.g. an adaptive law's parameter
            estimates), by name, each with one row per tick.
        metadata: Run settings (robot, controller, periods, wall time, ...), JSON-serialisable.
    """

    t: FloatArray
    q: FloatArray
    v: FloatArray
    q_measured: FloatArray
    v_measured: FloatArray
    q_estimated: FloatArray
    v_estimated: FloatArray
    q_ref: FloatArray
    v_ref: FloatArray
    a_ref: FloatArray
    tau: FloatArray
    tau_applied: FloatArray
    compute_time: FloatArray
    task_position_ref: FloatArray
    task_rotation_ref: FloatArray
    task_wrench_ref: FloatArray
    task_normal: FloatArray
    wrench: FloatArray
    wrench_measured: FloatArray
    extras: dict[str, FloatArray] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def steps(self) -> int:
        """Number of control ticks."""
        return int(self.t.size)

    @property
    def joint_error(self) -> FloatArray:
        """Tracking error ``q_ref − q`` [rad], (N, n), on the true state."""
        result: FloatArray = self.q_ref - self.q
        return result

    @property
    def has_task(self) -> bool:
        """Whether the run tracked a tool (task-space) reference."""
        return bool(np.isfinite(self.task_position_ref).any())

    @property
    def has_contact_target(self) -> bool:
        """Whether the task reference carried a contact normal and a desired wrench."""
        return bool(np.isfinite(self.task_normal).any() and np.isfinite(self.task_wrench_ref).any())

    @property
    def velocity_error(self) -> FloatArray:
        """Velocity the controller used minus the true velocity [rad/s], (N, n)."""
        result: FloatArray = self.v_estimated - self.v
        return result

    def save(self, path: str | Path) -> Path:
        """Write the log as a compressed ``.npz`` file; returns the path written."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(path.suffix + ".npz")
        arrays = {name: getattr(self, name) for name in _SERIES}
        arrays.update({_EXTRA + name: value for name, value in self.extras.items()})
        np.savez_compressed(path, metadata=np.array(json.dumps(self.metadata)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> RunLog:
        """Read a log written by :meth:`save`.

        Raises:
            RoboctlError: If the file is missing or is not a roboctl run log.
        """
        path = Path(path)
        if not path.is_file():
            raise RoboctlError(f"run log {str(path)!r} does not exist")
        try:
            with np.load(path, allow_pickle=False) as archive:
                missing = [name for name in (*_SERIES, "metadata") if name not in archive]
                if missing:
                    raise RoboctlError(
                        f"{str(path)!r} is not a roboctl run log: it lacks {', '.join(missing)}"
                    )
                arrays = {name: np.array(archive[name]) for name in _SERIES}
                extras = {
                    name[len(_EXTRA) :]: np.array(archive[name])
                    for name in archive.files
                    if name.startswith(_EXTRA)
                }
                metadata = json.loads(str(archive["metadata"]))
        except (OSError, ValueError) as e:
            raise RoboctlError(f"cannot read run log {str(path)!r}: {e}") from e
        return cls(**arrays, extras=extras, metadata=metadata)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, RunLog):
            return NotImplemented
        if self.metadata != other.metadata or self.extras.keys() != other.extras.keys():
            return False
        return all(
            np.array_equal(getattr(self, name), getattr(other, name), equal_nan=True)
            for name in _SERIES
        ) and all(np.array_equal(self.extras[k], other.extras[k]) for k in self.extras)

    __hash__ = None  # type: ignore[assignment]
