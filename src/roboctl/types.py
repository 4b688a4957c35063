"""Values that flow through one control tick: state, reference, command, sensor readings.

All are frozen, slotted dataclasses of NumPy arrays. They are built once per tick on the hot
path, so they do not validate themselves; the boundaries that accept user input (plants,
controllers' ``reset``, trajectories' constructors) do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class RobotState:
    """What a controller may know about the robot at one instant.

    Attributes:
        t: Time [s].
        q: Joint positions [rad], shape (n,).
        v: Joint velocities [rad/s], shape (n,); estimated unless the plant is ideal.
        wrench: Measured or estimated external wrench at the tool [N, N·m], shape (6,),
            world-aligned, linear part first; ``None`` when no force sensing is configured.
    """

    t: float
    q: FloatArray
    v: FloatArray
    wrench: FloatArray | None = None


@dataclass(frozen=True, slots=True)
class Reference:
    """Desired joint motion at one instant.

    Attributes:
        t: Time [s].
        q: Desired joint positions [rad], shape (n,).
        v: Desired joint velocities [rad/s], shape (n,).
        a: Desired joint accelerations [rad/s²], shape (n,).
    """

    t: float
    q: FloatArray
    v: FloatArray
    a: FloatArray


@dataclass(frozen=True, slots=True)
class TorqueCommand:
    """Joint torques a controller asks for.

    Attributes:
        tau: Joint torques [N·m], shape (n,).
    """

    tau: FloatArray


@dataclass(frozen=True, slots=True)
class SensorReading:
    """What a plant's sensors report after a step.

    Attributes:
        t: Time [s] of the reading.
        q: Encoder joint positions [rad] (quantised and noisy if so configured).
        v: Measured joint velocities [rad/s] (noisy if so configured).
        tau_applied: Joint torques [N·m] actually applied over the last step, after the
            plant's torque limits.
    """

    t: float
    q: FloatArray
    v: FloatArray
    tau_applied: FloatArray
