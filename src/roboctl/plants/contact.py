"""Compliant contact surfaces in physical units: walls, tables and inclines.

MuJoCo's soft constraints are parameterised by a time constant and an impedance, normalised by
the configuration-dependent effective mass, so they cannot express "a table of 5e4 N/m".
roboctl therefore models environment contact at the tool as a penalty spring–damper with
regularised Coulomb friction, computed from the tool's MuJoCo state at every plant step and
applied through MuJoCo's ``xfrc_applied``:

* penetration ``d = −((p_tool − r n) − p_surface) · n`` (``r``: tool-tip radius, ``n``: the
  surface's outward normal);
* normal force ``f_n = max(0, K d + D ḋ)`` — never pulls (no sticky contact);
* friction ``f_t = −μ f_n v_t / sqrt(|v_t|² + v_ε²)`` opposing the tangential slip ``v_t``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roboctl._validation import ArrayLike, as_vector
from roboctl.types import FloatArray

#: Slip speed [m/s] below which friction is smoothed (keeps the friction law Lipschitz).
SLIP_REGULARISATION = 1e-3


@dataclass(frozen=True)
class ContactSurface:
    """An infinite plane the tool can press on.

    Attributes:
        name: Label used in logs.
        point: A point of the plane, world frame [m].
        normal: Outward unit normal (pointing to free space), world frame.
        stiffness: Normal stiffness ``K`` [N/m].
        damping: Normal damping ``D`` [N·s/m].
        friction: Coulomb coefficient ``μ`` [-].
    """

    name: str
    point: FloatArray
    normal: FloatArray
    stiffness: float = 5e4
    damping: float = 200.0
    friction: float = 0.3

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", as_vector("point", self.point, 3))
        normal = as_vector("normal", self.normal, 3)
        length = float(np.linalg.norm(normal))
        if length < 1e-9:
            raise ValueError("a contact surface needs a non-zero normal vector")
        object.__setattr__(self, "normal", normal / length)
        for name in ("stiffness", "damping", "friction"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"surface {name} must be a non-negative number, got {value}")
        if self.stiffness == 0:
            raise ValueError("surface stiffness must be positive [N/m]")

    def penetration(self, tip: FloatArray) -> float:
        """Depth [m] of the point ``tip`` below the surface (negative when above)."""
        return float(-(tip - self.point) @ self.normal)

    def force(self, tip: FloatArray, velocity: FloatArray) -> FloatArray:
        """Force [N] the surface exerts on a point at ``tip`` moving at ``velocity`` [m/s]."""
        n = self.normal
        depth = -(tip - self.point) @ n
        if depth <= 0:
            return np.zeros(3)
        normal_speed = velocity @ n
        f_n = self.stiffness * depth - self.damping * normal_speed
        if f_n <= 0:
            return np.zeros(3)
        slip = velocity - normal_speed * n
        scale = self.friction * f_n / math.sqrt(slip @ slip + SLIP_REGULARISATION**2)
        result: FloatArray = f_n * n - scale * slip
        return result


def table(
    *,
    height: float = 0.0,
    stiffness: float = 5e4,
    damping: float = 200.0,
    friction: float = 0.3,
) -> ContactSurface:
    """A horizontal table top at ``height`` [m], normal +z."""
    return ContactSurface(
        "table", np.array([0.0, 0.0, height]), np.array([0.0, 0.0, 1.0]), stiffness, damping,
        friction,
    )  # fmt: skip


def wall(
    *,
    point: ArrayLike = (0.7, 0.0, 0.0),
    normal: ArrayLike = (-1.0, 0.0, 0.0),
    stiffness: float = 5e4,
    damping: float = 200.0,
    friction: float = 0.3,
) -> ContactSurface:
    """A vertical wall through ``point`` [m] facing ``normal`` (default: facing the robot)."""
    normal = as_vector("normal", normal, 3)
    if abs(normal[2]) > 1e-9:
        raise ValueError(f"a wall's normal must be horizontal, got {normal.tolist()}")
    return ContactSurface(
        "wall", as_vector("point", point, 3), normal, stiffness, damping, friction
    )


def incline(
    *,
    point: ArrayLike = (0.5, 0.0, 0.2),
    angle: float = math.radians(20.0),
    axis: ArrayLike = (0.0, 1.0, 0.0),
    stiffness: float = 5e4,
    damping: float = 200.0,
    friction: float = 0.3,
) -> ContactSurface:
    """A plane through ``point`` [m] tilted by ``angle`` [rad] about the horizontal ``axis``."""
    axis = as_vector("axis", axis, 3)
    axis = axis / np.linalg.norm(axis)
    up = np.array([0.0, 0.0, 1.0])
    # Rodrigues: rotate +z about the axis.
    normal = (
        up * math.cos(angle) + np.cross(axis, up) * math.sin(angle)
        + axis * (axis @ up) * (1 - math.cos(angle))
    )  # fmt: skip
    return ContactSurface(
        "incline", as_vector("point", point, 3), normal, stiffness, damping, friction
    )
