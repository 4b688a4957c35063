"""The roboctl error tree.

Every error roboctl raises on purpose derives from :class:`RoboctlError`. Errors about bad
arguments also derive from the matching builtin (``ValueError``, ``FileNotFoundError``), so
callers that catch the builtin keep working. Messages say what was wrong and how to fix it.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray


class RoboctlError(Exception):
    """Root of every error raised by roboctl."""


class UnknownName(RoboctlError, KeyError):
    """A name (robot, controller, frame, ...) that is not registered.

    Attributes:
        kind: What was being looked up ("robot", "frame", ...).
        name: The name that was asked for.
        known: The names that would have been accepted.
    """

    def __init__(self, kind: str, name: str, known: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.known = tuple(sorted(known))
        super().__init__(f"unknown {kind} {name!r}; known: {', '.join(self.known)}")

    def __str__(self) -> str:
        # KeyError.__str__ would quote the whole message; keep it readable.
        return str(self.args[0])


class RobotDescriptionError(RoboctlError, ValueError):
    """A robot description file that is missing, unreadable or malformed."""


class RobotFileWarning(UserWarning):
    """A robot file loads, but not exactly as written: a collision mesh dropped, or model and
    plant disagreeing on some link (the message names the link and the cause)."""


class DimensionMismatch(RoboctlError, ValueError):
    """An array whose shape does not match the robot (e.g. a 6-vector for a 7-DOF arm).

    Attributes:
        name: The argument's name (``q``, ``v``, ``tau``, ...).
        expected: The shape that was required.
        actual: The shape that was given.
    """

    def __init__(self, name: str, expected: tuple[int, ...], actual: tuple[int, ...]) -> None:
        self.name = name
        self.expected = expected
        self.actual = actual
        super().__init__(
            f"{name} has shape {actual}, expected {expected}; "
            f"pass one value per joint of the robot ({expected[0] if expected else 0} joints)"
        )


class NonFiniteValue(RoboctlError, ValueError):
    """A NaN or infinite value where only finite numbers are allowed (never sent to a plant).

    Attributes:
        name: The argument's name.
        indices: Indices of the offending entries.
    """

    def __init__(self, name: str, value: NDArray[np.float64]) -> None:
        import numpy as np  # not at the top: the command line imports this module

        self.name = name
        self.indices = tuple(int(i) for i in np.flatnonzero(~np.isfinite(value)))
        super().__init__(
            f"{name} has non-finite entries at indices {list(self.indices)}: "
            f"{np.asarray(value).tolist()}; check the controller or input that produced it"
        )


class InvalidGains(RoboctlError, ValueError):
    """Controller gains that are non-finite, of the wrong sign, or of the wrong shape.

    Attributes:
        field: Name of the offending gain field.
    """

    def __init__(self, field: str, reason: str) -> None:
        self.field = field
        super().__init__(f"invalid gain {field!r}: {reason}")


class SimulationDiverged(RoboctlError):
    """The simulated plant produced a non-finite or unstable state.

    Raised instead of silently resetting the simulation.

    Attributes:
        t: Simulation time [s] at which divergence was detected.
        q: Last joint positions [rad] before divergence.
        v: Last joint velocities [rad/s] before divergence.
    """

    def __init__(
        self, reason: str, t: float, q: NDArray[np.float64], v: NDArray[np.float64]
    ) -> None:
        import numpy as np  # not at the top: the command line imports this module

        self.t = t
        self.q = np.array(q, dtype=float)
        self.v = np.array(v, dtype=float)
        with np.printoptions(precision=4, suppress=True):
            super().__init__(
                f"simulation diverged at t={t:.6f} s ({reason}); last state q={self.q} rad, "
                f"v={self.v} rad/s; lower the gains, the control period or the plant timestep"
            )


class TrajectoryLimitViolation(RoboctlError, ValueError):
    """A trajectory that would break a joint's position, velocity or acceleration limit.

    Raised when the trajectory is constructed, never while it is sampled.

    Attributes:
        joint: 0-based index of the offending joint.
        quantity: ``"position"``, ``"velocity"`` or ``"acceleration"``.
        value: The offending value [rad, rad/s or rad/s²], signed.
        limit: The limit it breaks, in the same unit (the bound that was crossed for a
            position, the magnitude limit for a velocity or an acceleration).
        t: Time [s] at which the trajectory reaches ``value``.
    """

    def __init__(
        self, joint: int, quantity: str, value: float, limit: float, t: float, remedy: str
    ) -> None:
        self.joint = joint
        self.quantity = quantity
        self.value = value
        self.limit = limit
        self.t = t
        unit = {"position": "rad", "velocity": "rad/s", "acceleration": "rad/s²"}.get(quantity, "")
        if quantity == "position":
            side = "upper" if value > limit else "lower"
            verb = "exceeds" if value > limit else "is below"
            broken = f"{verb} its {side} limit {limit:.6g} {unit}"
        else:
            broken = f"exceeds its limit ±{limit:.6g} {unit}"
        super().__init__(
            f"joint index {joint} {quantity} {value:.4g} {unit} {broken} at t={t:.3f} s; {remedy}"
        )


class CapabilityMissing(RoboctlError, ValueError):
    """A controller (or layer) requires what nothing in the setup provides.

    Raised when a setup or an engine is built, before anything runs.

    Attributes:
        missing: The missing capabilities (a ``Capability`` flag).
    """

    def __init__(self, message: str, *, missing: object) -> None:
        self.missing = missing
        super().__init__(message)


class CommunicationFault(RoboctlError):
    """The robot link lost contact: too many ticks without a state, or the robot reported
    its own communication safe state. The engine trips the servo's safety layer
    (``TripSource.COMMUNICATION``) and ends the run: there is no robot left to command."""
