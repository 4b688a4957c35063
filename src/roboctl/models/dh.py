"""Robots from Denavit–Hartenberg tables, in the standard or Craig's modified convention.

Standard DH (Spong): ``T(i-1, i) = Rz(θi) Tz(di) Tx(ai) Rx(αi)``; joint i turns about
``z(i-1)`` and link i's inertial data are given in frame i, at the link's far end.

Modified DH (Craig): ``T(i-1, i) = Rx(α(i-1)) Tx(a(i-1)) Rz(θi) Tz(di)``; joint i turns about
``z(i)`` and link i's inertial data are given in frame i, at the joint. Row i of a modified
table therefore carries ``a(i-1)`` and ``α(i-1)`` next to ``di``, as in Craig's book and in Gaz
et al.'s Panda table.

In both conventions ``θi = qi + theta_offset``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from roboctl._validation import as_vector
from roboctl.types import FloatArray


class DHConvention(enum.Enum):
    """Which Denavit–Hartenberg convention a table follows."""

    STANDARD = "standard"
    MODIFIED = "modified"


@dataclass(frozen=True)
class DHLink:
    """One row of a DH table, with the link's inertial data and motor armature.

    Attributes:
        a: Link length [m] (``ai`` standard, ``a(i-1)`` modified).
        alpha: Link twist [rad] (``αi`` standard, ``α(i-1)`` modified).
        d: Link offset [m].
        mass: Link mass [kg], positive.
        com: Centre of mass [m] in link frame i, shape (3,).
        inertia: Rotational inertia about the centre of mass [kg·m²], axes of link frame i,
            shape (3, 3), symmetric positive definite.
        theta_offset: Constant added to the joint position [rad].
        armature: Reflected motor rotor inertia [kg·m²] added to the joint's diagonal of M.
    """

    a: float
    alpha: float
    d: float
    mass: float
    com: FloatArray
    inertia: FloatArray
    theta_offset: float = 0.0
    armature: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "com", as_vector("com", self.com, 3))
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape != (3, 3) or not np.allclose(inertia, inertia.T, atol=1e-12):
            raise ValueError(f"inertia must be a symmetric 3x3 matrix [kg·m²], got {inertia}")
        if not np.isfinite(inertia).all() or np.linalg.eigvalsh(inertia).min() <= 0:
            raise ValueError(f"inertia must be positive definite [kg·m²], got {inertia}")
        object.__setattr__(self, "inertia", inertia)
        if not (np.isfinite(self.mass) and self.mass > 0):
            raise ValueError(f"link mass must be positive [kg], got {self.mass}")
        if not (np.isfinite(self.armature) and self.armature >= 0):
            raise ValueError(f"armature must be non-negative [kg·m²], got {self.armature}")

    def spatial_inertia(self) -> pin.Inertia:
        """The link's spatial inertia in link frame i."""
        return pin.Inertia(self.mass, self.com, self.inertia)


@dataclass(frozen=True)
class DHFlange:
    """The fixed transform from the last link frame to the flange (tool mounting) frame.

    In the modified convention it is one more row (``a``, ``alpha``, ``d``); in the standard
    convention the flange defaults to frame n itself.
    """

    a: float = 0.0
    alpha: float = 0.0
    d: float = 0.0
    theta: float = 0.0


@dataclass(frozen=True)
class DHTable:
    """A serial revolute arm described by a DH table.

    Attributes:
        convention: Standard or modified.
        links: One row per joint, base to tip.
        flange: Fixed transform to the flange frame, named ``tool``.
        gravity: Gravity vector in the base frame [m/s²].
        joint_names: Optional names, one per joint (default ``joint1`` …).
    """

    convention: DHConvention
    links: tuple[DHLink, ...]
    flange: DHFlange = field(default_factory=DHFlange)
    gravity: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    joint_names: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if not self.links:
            raise ValueError("a DH table needs at least one link")
        object.__setattr__(self, "gravity", as_vector("gravity", self.gravity, 3))
        if self.joint_names is not None and len(self.joint_names) != len(self.links):
            raise ValueError(
                f"joint_names has {len(self.joint_names)} names for {len(self.links)} links"
            )

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.links)

    def build_pinocchio_model(self) -> pin.Model:
        """Build the Pinocchio model: one revolute-z joint per row and a ``tool`` frame."""
        model = pin.Model()
        model.name = "dh"
        model.gravity = pin.Motion(self.gravity, np.zeros(3))
        names = self.joint_names or tuple(f"joint{i + 1}" for i in range(self.dof))
        parent = 0
        # For the standard convention, joint i sits at frame i-1, reached from joint i-1 by
        # the previous row's Tz(d) Tx(a) Rx(α); link i's inertia must be moved from frame i
        # back to the joint frame by the row's own transform.
        previous_row = pin.SE3.Identity()
        for name, link in zip(names, self.links, strict=True):
            offset = _rot_z(link.theta_offset)
            if self.convention is DHConvention.MODIFIED:
                placement = _rot_x(link.alpha) * _trans(link.a, 0, 0) * offset
                placement = placement * _trans(0, 0, link.d)
                link_in_joint = pin.SE3.Identity()
            else:
                placement = previous_row * offset
                link_in_joint = _trans(0, 0, link.d) * _trans(link.a, 0, 0) * _rot_x(link.alpha)
                previous_row = link_in_joint
            joint = model.addJoint(parent, pin.JointModelRZ(), placement, name)
            model.appendBodyToJoint(joint, link.spatial_inertia(), link_in_joint)
            model.addFrame(pin.Frame(f"link{joint}", joint, pin.SE3.Identity(), pin.FrameType.BODY))
            parent = joint
        # pin.Model.armature is exposed by value: assign the whole vector.
        model.armature = np.array([link.armature for link in self.links])
        f = self.flange
        if self.convention is DHConvention.MODIFIED:
            tool = _rot_x(f.alpha) * _trans(f.a, 0, 0) * _rot_z(f.theta) * _trans(0, 0, f.d)
        else:
            tool = previous_row * _rot_z(f.theta) * _trans(0, 0, f.d) * _trans(f.a, 0, 0)
            tool = tool * _rot_x(f.alpha)
        model.addFrame(pin.Frame("tool", parent, tool, pin.FrameType.OP_FRAME))
        return model


def _rot_x(angle: float) -> pin.SE3:
    return pin.SE3(pin.utils.rotate("x", angle), np.zeros(3))


def _rot_z(angle: float) -> pin.SE3:
    return pin.SE3(pin.utils.rotate("z", angle), np.zeros(3))


def _trans(x: float, y: float, z: float) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([x, y, z], dtype=float))
