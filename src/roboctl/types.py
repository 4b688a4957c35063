"""Values that flow through one control tick: state, reference, command, sensor readings.

All are immutable named tuples of NumPy arrays (the arrays they hold are never written to
after the tuple is built). They are built several times per tick on the hot path, so they do
not validate themselves — the boundaries that accept user input (plants, controllers'
``reset``, trajectories' constructors) do — and they are named tuples rather than frozen
dataclasses because a frozen dataclass costs four times as much to build (about 1.6 µs
against 0.4 µs here), which on a 1 kHz tick with five of them is a tenth of the engine's
budget. Use ``value._replace(field=...)`` for a modified copy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    import pinocchio as pin  # annotations only: the command line imports this module

FloatArray = NDArray[np.float64]


class RobotState(NamedTuple):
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


class JointReference(NamedTuple):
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


class TaskReference(NamedTuple):
    """Desired tool motion and interaction at one instant, in the world frame.

    Attributes:
        t: Time [s].
        pose: Tool pose in the world frame (``world_T_tool``: rotation [-], translation [m]).
        twist: Tool velocity (6,) [m/s, rad/s], linear part first, world-aligned: the linear
            velocity of the tool-frame origin and the angular velocity, both in world axes.
        acceleration: Classical acceleration (6,) [m/s², rad/s²], the time derivative of
            ``twist``, world axes, linear part first.
        posture: Joint posture [rad], shape (n,), that redundant arms are pulled toward in
            the null space.
        wrench: Desired wrench (6,) [N, N·m] that the environment exerts on the tool (the F/T
            sensor's convention: world axes, linear first, torque about the tool origin), e.g.
            ``[0, 0, 10, 0, 0, 0]`` to press with 10 N on a table whose normal is +z; ``None``
            in free space.
        normal: Unit contact-surface normal (3,) in the world frame, pointing out of the
            surface toward the tool; ``None`` in free space.
    """

    t: float
    pose: pin.SE3
    twist: FloatArray
    acceleration: FloatArray
    posture: FloatArray
    wrench: FloatArray | None = None
    normal: FloatArray | None = None

    @property
    def target_force(self) -> float | None:
        """Desired normal contact force ``wrench · normal`` [N] (positive: pressing), or
        ``None`` without a contact normal or desired wrench."""
        if self.normal is None or self.wrench is None:
            return None
        return float(self.wrench[:3] @ self.normal)


#: What a controller tracks: a joint motion, or a tool motion with its interaction.
Reference = JointReference | TaskReference


class TorqueCommand(NamedTuple):
    """Joint torques a controller asks for.

    Attributes:
        tau: Joint torques [N·m], shape (n,).
    """

    tau: FloatArray


class SensorReading(NamedTuple):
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


class CartesianReference(NamedTuple):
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
