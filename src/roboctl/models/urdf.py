"""Reading a URDF as users have it: joint kinds, mimic couplings, soft limits and collisions.

Pinocchio parses the kinematics and inertias; this module reads what it leaves out or what
roboctl treats differently, and rewrites the file's joints for it:

- ``continuous`` joints become revolute joints without position limits (``nq = nv``: an
  unbounded angle, exactly as MuJoCo imports them), so every law, trajectory, estimator and
  metric works on them unchanged; the model remembers which joints they are.
- ``floating`` and ``planar`` joints are refused by name: roboctl controls fixed-base arms.
- ``<mimic>`` couplings are read so a follower can be locked with its leader.
- ``<safety_controller>`` soft limits and ``<collision>`` shapes are read for the safety layer
  and the plant.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from roboctl.errors import RobotDescriptionError
from roboctl.types import FloatArray


@dataclass(frozen=True)
class Mimic:
    """A joint that copies another: ``q_follower = multiplier · q_leader + offset``.

    Attributes:
        leader: The joint copied.
        multiplier: Factor on the leader's position [-] (rad/rad, m/rad, ...).
        offset: Added to the product [rad or m].
    """

    leader: str
    multiplier: float
    offset: float


@dataclass(frozen=True)
class CollisionShape:
    """One ``<collision>`` element of a link.

    Attributes:
        link: The link it belongs to.
        origin: Its pose in the link frame.
        kind: ``box``, ``cylinder``, ``sphere`` or ``mesh``.
        size: Box edge lengths, (radius, length) or (radius,) [m]; the mesh scale for meshes.
        mesh: The mesh URI as written in the file (``package://…``, ``file://…`` or a path).
    """

    link: str
    origin: pin.SE3
    kind: str
    size: tuple[float, ...]
    mesh: str = ""


@dataclass(frozen=True)
class UrdfFile:
    """What roboctl reads from one URDF besides Pinocchio's model.

    Attributes:
        path: The file.
        text: The URDF with continuous joints rewritten as unbounded revolute ones (what
            Pinocchio parses).
        continuous: Names of the joints that were continuous.
        mimics: Follower joint name → its coupling.
        soft_limits: Joint name → ``(soft_lower, soft_upper)`` [rad or m] of its
            ``<safety_controller>``.
        collisions: Every ``<collision>`` element, in file order.
    """

    path: Path
    text: str
    continuous: tuple[str, ...]
    mimics: dict[str, Mimic]
    soft_limits: dict[str, tuple[float, float]]
    collisions: tuple[CollisionShape, ...]


#: The position bound written into a continuous joint for the parser; ``_limits_from_pinocchio``
#: reads anything beyond 1e10 as "no limit".
_UNBOUNDED = "1e12"


def read_urdf(path: Path, root: ET.Element) -> UrdfFile:
    """Read a parsed URDF (``root`` is its ``<robot>`` element).

    Raises:
        RobotDescriptionError: For a floating or planar joint, or a malformed number, naming
            the file and the element.
    """
    where = str(path)
    continuous: list[str] = []
    mimics: dict[str, Mimic] = {}
    soft: dict[str, tuple[float, float]] = {}
    for joint in root.findall("joint"):  # not the <joint> of a <transmission>
        name = joint.get("name", "")
        kind = joint.get("type", "")
        if kind in ("floating", "planar"):
            raise RobotDescriptionError(
                f"{where}: <joint name={name!r} type={kind!r}>: roboctl controls fixed-base arms; "
                "remove this joint (make the arm's base the root link, or fix it with "
                "type='fixed')"
            )
        if kind == "continuous":
            continuous.append(name)
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = ET.SubElement(joint, "limit", effort="0", velocity="0")
            limit.set("lower", "-" + _UNBOUNDED)
            limit.set("upper", _UNBOUNDED)
        mimic = joint.find("mimic")
        if mimic is not None:
            element = f"<joint name={name!r}><mimic>"
            mimics[name] = Mimic(
                leader=mimic.get("joint", ""),
                multiplier=_number(where, element, mimic, "multiplier", 1.0),
                offset=_number(where, element, mimic, "offset", 0.0),
            )
        safety = joint.find("safety_controller")
        if safety is not None and kind != "continuous":
            element = f"<joint name={name!r}><safety_controller>"
            lower = _number(where, element, safety, "soft_lower_limit", -math.inf)
            upper = _number(where, element, safety, "soft_upper_limit", math.inf)
            if lower < upper:
                soft[name] = (lower, upper)
    collisions = tuple(
        shape
        for link in root.iter("link")
        for element in link.findall("collision")
        if (shape := _collision(where, link.get("name", ""), element)) is not None
    )
    return UrdfFile(
        path=path,
        text=ET.tostring(root, encoding="unicode"),
        continuous=tuple(continuous),
        mimics=mimics,
        soft_limits=soft,
        collisions=collisions,
    )


def _number(
    where: str, element: str, node: ET.Element, attribute: str, default: float | None = None
) -> float:
    """Attribute ``attribute`` of ``node`` as a number; ``default`` when absent (``None``: the
    attribute is required)."""
    text = node.get(attribute)
    if text is None:
        if default is None:
            raise RobotDescriptionError(f"{where}: {element} needs a {attribute!r} attribute")
        return default
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if math.isnan(value):
        raise RobotDescriptionError(f"{where}: {element} {attribute}={text!r} is not a number")
    return value


def _numbers(where: str, element: str, text: str, count: int) -> FloatArray:
    try:
        values = np.array([float(x) for x in text.split()])
    except ValueError:
        values = np.array([])
    if values.shape != (count,) or not np.isfinite(values).all():
        raise RobotDescriptionError(f"{where}: {element} needs {count} numbers, got {text!r}")
    return values


def _origin(where: str, element: str, node: ET.Element) -> pin.SE3:
    origin = node.find("origin")
    if origin is None:
        return pin.SE3.Identity()
    xyz = _numbers(where, f"{element}<origin xyz>", origin.get("xyz", "0 0 0"), 3)
    rpy = _numbers(where, f"{element}<origin rpy>", origin.get("rpy", "0 0 0"), 3)
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)


def _collision(where: str, link: str, node: ET.Element) -> CollisionShape | None:
    element = f"<link name={link!r}><collision>"
    geometry = node.find("geometry")
    if geometry is None or len(geometry) == 0:
        return None
    shape = geometry[0]
    origin = _origin(where, element, node)
    if shape.tag == "box":
        size = _numbers(where, f"{element}<box size>", shape.get("size", ""), 3)
        return CollisionShape(link, origin, "box", tuple(size.tolist()))
    if shape.tag == "cylinder":
        radius = _number(where, f"{element}<cylinder>", shape, "radius")
        length = _number(where, f"{element}<cylinder>", shape, "length")
        return CollisionShape(link, origin, "cylinder", (radius, length))
    if shape.tag == "sphere":
        radius = _number(where, f"{element}<sphere>", shape, "radius")
        return CollisionShape(link, origin, "sphere", (radius,))
    if shape.tag == "mesh":
        scale = _numbers(where, f"{element}<mesh scale>", shape.get("scale", "1 1 1"), 3)
        uri = shape.get("filename", "")
        return CollisionShape(link, origin, "mesh", tuple(scale.tolist()), uri)
    return None
