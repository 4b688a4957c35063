"""Values that flow through one control tick: state, reference, command, sensor readings.

All are frozen, slotted dataclasses of NumPy arrays. They are built once per tick on the hot
path, so they do not validate themselves; the boundaries that accept user input (plants,
controllers' ``reset``, trajectories' constructors) do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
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
        task: Desired tool motion for task-space controllers; ``None`` for joint-space tasks.
            With a task, ``q`` is the posture the null space is pulled toward.
    """

    t: float
    q: FloatArray
    v: FloatArray
    a: FloatArray
    task: CartesianReference | None = None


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
        wrench: Force/torque sensor reading at the tool [N, N·m]: the wrench the environment
            exerts on the robot, world axes, linear part first, torque about the tool origin;
            ``None`` when the plant has no force sensor.
    """

    t: float
    q: FloatArray
    v: FloatArray
    tau_applied: FloatArray
    wrench: FloatArray | None = None


@dataclass(frozen=True, slots=True)
class CartesianReference:
    """Desired tool motion at one instant, in the world frame.

    Attributes:
        t: Time [s].
        pose: Tool pose in the world frame (``world_T_tool``: rotation [-] and translation [m]).
        twist: Tool velocity (6,) [m/s, rad/s], linear part first, world-aligned: the linear
            velocity of the tool-frame origin and the angular velocity, both in world axes.
        acceleration: Classical acceleration (6,) [m/s², rad/s²], the time derivative of
            ``twist`` (linear: acceleration of the tool-frame origin; angular: ``ω̇``), world
            axes, linear part first.
    """

    t: float
    pose: pin.SE3
    twist: FloatArray
    acceleration: FloatArray
