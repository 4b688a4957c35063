"""RobotDescription: one robot's description file plus the facts a file cannot carry.

The plant (MuJoCo) and the model (Pinocchio) are both built from the same description, so
they agree by construction; model error is then injected by perturbing one of them.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from roboctl._validation import as_vector
from roboctl.errors import RobotDescriptionError
from roboctl.models.dh import DHTable
from roboctl.models.friction import JointFriction, ViscousCoulombFriction
from roboctl.models.limits import JointLimits
from roboctl.models.packages import PackageResolver
from roboctl.models.robot_model import RobotModel, _limits_from_pinocchio
from roboctl.models.urdf import UrdfFile, read_urdf
from roboctl.models.well_posed import check_mass_matrix
from roboctl.types import FloatArray


@dataclass(frozen=True)
class RobotDescription:
    """A robot as an MJCF or URDF file or a DH table describes it, with the facts a file
    cannot carry (published limits and friction, the tool, a home posture, locked joints).

    Build one from a file with :meth:`from_file` (limits, friction and the tool frame then come
    from the file) or from a table with :meth:`from_dh`.

    Attributes:
        name: Robot name.
        path: The MJCF (``.xml``) or URDF (``.urdf``) file; ``None`` for a DH table.
        limits: Joint limits; read from the file when not given.
        friction: The robot's friction law (published, or the file's joint damping and
            friction), or ``None``.
        home: A comfortable configuration [rad]; ``None`` for the middle of the limits.
        tool_frame: Name of the task frame (any frame of the model).
        source: Where the parameters come from (one line).
        dh: The DH table, for a robot described by one.
        package_paths: Directories searched first for ``package://`` URIs.
        locked_joints: Joints held at a fixed position [rad or m] and left out of the model
            (grippers, fingers, objects), as ``(name, value)`` pairs.
        tool_offset: Offset [m] of the tool centre point from ``tool_offset_frame``, in that
            frame's axes; the task frame is then the new frame ``tcp``.
        tool_offset_frame: The frame ``tool_offset`` is given in (default: the default tool
            frame).
        continuous: Joints the file declares continuous (unbounded revolute joints here).
    """

    name: str
    path: Path | None = None
    limits: JointLimits | None = None
    friction: JointFriction | None = None
    home: FloatArray | None = None
    tool_frame: str = "tool"
    source: str = ""
    dh: DHTable | None = None
    package_paths: tuple[Path, ...] = ()
    locked_joints: tuple[tuple[str, float], ...] = ()
    tool_offset: tuple[float, float, float] | None = None
    tool_offset_frame: str = ""
    continuous: tuple[str, ...] = ()

    @classmethod
    def from_file(
        cls,
        path: str | Path,
        *,
        name: str | None = None,
        package_paths: Sequence[str | Path] = (),
        locked_joints: Mapping[str, float] | None = None,
        tool_frame: str | None = None,
        tool_offset: Sequence[float] | None = None,
        home: Sequence[float] | FloatArray | None = None,
        limits: JointLimits | None = None,
        friction: JointFriction | None = None,
        source: str = "",
    ) -> RobotDescription:
        """Describe the robot in an MJCF or URDF file: limits (torque, velocity, position),
        joint damping and friction come from the file unless given.

        Args:
            path: The file.
            name: Robot name (default: the file's stem).
            package_paths: Directories searched first for ``package://`` URIs.
            locked_joints: Joints to hold at a position [rad or m] (a gripper, fingers); the
                followers of a locked mimic leader are locked with it.
            tool_frame: The task frame; default: a frame called ``tool`` (or ``tcp``, …), else
                the last link of the chain.
            tool_offset: Tool centre point [m] in ``tool_frame``'s axes.
            home: Home posture [rad], one value per remaining joint.
            limits: Published limits to use instead of the file's.
            friction: A published friction law to use instead of the file's damping.
            source: Where the parameters come from (default: the path).

        Raises:
            RobotDescriptionError: If the file is missing, of an unknown kind, malformed, or
                asks for something roboctl cannot model; the message names the file and the
                element.
        """
        path = Path(path)
        base = cls(
            name=name or path.stem,
            path=path,
            source=source or str(path),
            limits=limits,
            friction=friction,
            package_paths=tuple(Path(p) for p in package_paths),
            locked_joints=_locked_pairs(locked_joints),
            tool_offset=_offset(path, tool_offset),
            tool_offset_frame=tool_frame or "",
            tool_frame="",
        )
        return base._completed(tool_frame, home)

    @classmethod
    def from_dh(
        cls,
        table: DHTable,
        *,
        name: str,
        tool_offset: Sequence[float] | None = None,
        home: Sequence[float] | FloatArray | None = None,
        source: str = "",
        limits: JointLimits | None = None,
    ) -> RobotDescription:
        """Describe a robot by its DH table (the MuJoCo plant is generated from it).

        The table's flange frame is the tool, called ``tool``.
        """
        base = cls(
            name=name,
            dh=table,
            limits=limits,
            source=source or f"DH table ({table.convention.value})",
            tool_offset=_offset(Path(name), tool_offset),
            tool_frame="",
        )
        return base._completed("tool", home)

    def _completed(
        self, tool_frame: str | None, home: Sequence[float] | FloatArray | None
    ) -> RobotDescription:
        """This description with the facts read from the parsed model filled in."""
        model = self._parsed.model
        where = self.source or self.name
        if self.tool_offset is not None:
            tool = self._parsed.tcp_frame  # added by the parse, on the frame given
        else:
            tool = tool_frame or _default_tool_frame(model)
            _check_tool_frame(where, model, tool)
        friction = self.friction
        if friction is None and (np.any(model.damping > 0) or np.any(model.friction > 0)):
            friction = ViscousCoulombFriction(
                viscous=np.array(model.damping), coulomb=np.array(model.friction)
            )
        limits = self.limits
        if limits is None:
            limits = _limits_from_pinocchio(model)
            soft = self._parsed.soft_limits
            if soft is not None:
                limits = dataclasses.replace(
                    limits, soft_position_min=soft[0], soft_position_max=soft[1]
                )
        completed = dataclasses.replace(
            self,
            tool_frame=tool,
            tool_offset_frame=self._parsed.offset_frame,
            friction=friction,
            limits=limits,
            home=None if home is None else _home(where, home, model),
            continuous=self._parsed.continuous,
        )
        # The parse depends on none of the fields filled in here: hand it over, not redo it.
        completed.__dict__["_parsed"] = self._parsed
        return completed

    @property
    def is_mjcf(self) -> bool:
        """Whether the file is MJCF (else URDF or a DH table)."""
        return self.path is not None and self.path.suffix.lower() == ".xml"

    @property
    def is_urdf(self) -> bool:
        """Whether the file is a URDF."""
        return self.path is not None and self.path.suffix.lower() == ".urdf"

    @property
    def urdf(self) -> UrdfFile | None:
        """What was read from the URDF besides the model (collisions, soft limits), if any."""
        return self._parsed.urdf

    @property
    def locked(self) -> dict[str, float]:
        """Every locked joint and its position, mimic followers included [rad or m]."""
        return dict(self._parsed.locked)

    def package_resolver(self) -> PackageResolver:
        """The resolver of this file's ``package://`` and ``file://`` URIs."""
        return PackageResolver(self.path or Path("."), self.package_paths)

    def pinocchio_model(self) -> pin.Model:
        """A fresh copy of the robot's Pinocchio model (locked joints removed)."""
        return self._parsed.model.copy()

    @functools.cached_property
    def _parsed(self) -> _Parsed:
        return _parse(self)

    def build_model(self, *, with_friction: bool = False) -> RobotModel:
        """Build the :class:`RobotModel` a controller believes in.

        Args:
            with_friction: Attach the friction law (raises if there is none).
        """
        if with_friction and self.friction is None:
            raise ValueError(
                f"robot {self.name!r} has no published friction model; build it without "
                "friction or attach one with RobotModel(..., friction=...)"
            )
        model = self.pinocchio_model()
        return RobotModel(
            model,
            name=self.name,
            limits=self.limits if self.limits is not None else _limits_from_pinocchio(model),
            friction=self.friction if with_friction else None,
            tool_frame=self.tool_frame,
            home=None if self.home is None else as_vector("home", self.home, model.nv),
            source=self.source,
            continuous=tuple(name in self.continuous for name in model.names[1:]),
        )

    @property
    def dof(self) -> int:
        """Number of joints the laws drive (locked joints excluded)."""
        return int(self._parsed.model.nv)


#: The frame a tool offset adds to the model.
_TCP_FRAME = "tcp"


@dataclass(frozen=True)
class _Parsed:
    model: pin.Model
    urdf: UrdfFile | None
    continuous: tuple[str, ...]
    locked: tuple[tuple[str, float], ...]
    soft_limits: tuple[FloatArray, FloatArray] | None
    offset_frame: str  # the frame a tool offset is given in ("" without one)
    tcp_frame: str  # the frame the offset adds ("" without one)


def _parse(description: RobotDescription) -> _Parsed:
    """Parse the description once: the reduced model and the facts around it."""
    urdf = None
    if description.dh is not None:
        full = description.dh.build_pinocchio_model()
        where = description.source or description.name
    else:
        full, urdf = _parse_file(description.path)
        where = str(description.path)
    _check_joint_kinds(where, full)
    # An MJCF may hold bodies besides the arm (objects, targets) that Pinocchio's parser
    # leaves out; MuJoCo welds their locked joints (roboctl.plants.mujoco_model).
    others = _mjcf_joints(description.path) - set(full.names) if description.is_mjcf else set()
    locked = dict(description.locked_joints)
    outside = {name: value for name, value in locked.items() if name in others}
    locked = _locked_with_mimics(
        where, full, urdf, {k: v for k, v in locked.items() if k not in outside}
    )
    model = _reduced(where, full, locked)
    locked.update(outside)
    offset_frame = tcp = ""
    if description.tool_offset is not None:
        tool = offset_frame = description.tool_offset_frame or _default_tool_frame(model)
        _check_tool_frame(where, model, tool)
        frame = model.frames[model.getFrameId(tool)]
        offset = pin.SE3(np.eye(3), np.array(description.tool_offset))
        tcp = _TCP_FRAME if not model.existFrame(_TCP_FRAME) else f"{tool}_{_TCP_FRAME}"
        placement = frame.placement * offset
        model.addFrame(pin.Frame(tcp, frame.parentJoint, placement, pin.FrameType.OP_FRAME))
    continuous = () if urdf is None else tuple(n for n in urdf.continuous if n not in locked)
    for name in continuous:  # unbounded revolute joints (see roboctl.models.urdf)
        index = model.joints[model.getJointId(name)].idx_q
        model.lowerPositionLimit[index] = -np.inf
        model.upperPositionLimit[index] = np.inf
    soft = None
    if urdf is not None and urdf.soft_limits:
        lo = np.array(model.lowerPositionLimit, dtype=float)
        hi = np.array(model.upperPositionLimit, dtype=float)
        for name, (soft_lo, soft_hi) in urdf.soft_limits.items():
            if name in locked or not model.existJointName(name):
                continue
            index = model.joints[model.getJointId(name)].idx_q
            lo[index], hi[index] = max(lo[index], soft_lo), min(hi[index], soft_hi)
        soft = (lo, hi)
    check_mass_matrix(model, where)
    return _Parsed(model, urdf, continuous, tuple(locked.items()), soft, offset_frame, tcp)


def _parse_file(path: Path | None) -> tuple[pin.Model, UrdfFile | None]:
    if path is not None and path.is_dir():
        raise RobotDescriptionError(
            f"robot description {str(path)!r} is a folder; give the robot's file inside it "
            "(MJCF .xml or URDF .urdf)"
        )
    if path is None or not path.is_file():
        raise RobotDescriptionError(
            f"robot description {str(path)!r} does not exist; give the path of an MJCF "
            "(.xml) or URDF (.urdf) file, or a built-in robot name (see `roboctl robots`)"
        )
    suffix = path.suffix.lower()
    if suffix not in (".xml", ".urdf"):
        raise RobotDescriptionError(
            f"robot description {str(path)!r} has suffix {suffix!r}; roboctl reads MJCF "
            "(.xml) and URDF (.urdf) files"
        )
    root = _parse_xml(path)  # a clear message for broken XML before the parsers see it
    urdf = None
    try:
        if suffix == ".xml":
            model = pin.buildModelFromMJCF(str(path))
            model.gravity = pin.Motion(_mjcf_gravity(path), np.zeros(3))
            # MuJoCo is the authority on its own format (geom-derived inertias).
            from roboctl.plants.mjcf_inertia import fill_geom_inertias

            fill_geom_inertias(model, path, root)
        else:
            urdf = read_urdf(path, root)
            model = pin.buildModelFromXML(urdf.text)
    except RobotDescriptionError:
        raise
    except Exception as e:  # the parsers raise bare RuntimeError/ValueError
        raise RobotDescriptionError(
            f"cannot build a robot from {str(path)!r}: {_parser_message(e)}"
        ) from e
    if model.nv == 0:
        raise RobotDescriptionError(
            f"robot description {str(path)!r} has no joints; roboctl needs an arm with at "
            "least one revolute or prismatic joint"
        )
    return model, urdf


#: Pinocchio joint kinds of a fixed-base arm: one position and one velocity each.
_ONE_DOF_JOINTS = ("JointModelR", "JointModelP")


def _check_joint_kinds(where: str, model: pin.Model) -> None:
    for joint, name in zip(model.joints[1:], model.names[1:], strict=True):
        kind = joint.shortname()
        if joint.nq == 1 and joint.nv == 1 and kind.startswith(_ONE_DOF_JOINTS):
            continue
        what = {
            "JointModelFreeFlyer": "a free (floating) joint",
            "JointModelPlanar": "a planar joint",
            "JointModelSpherical": "a ball joint",
            "JointModelSphericalZYX": "a ball joint",
        }.get(kind, f"a {kind.removeprefix('JointModel')} joint")
        raise RobotDescriptionError(
            f"{where}: joint {name!r} is {what}; roboctl controls fixed-base arms with revolute "
            "and prismatic joints: remove it from the file (a body without a joint is fixed to "
            "its parent)"
        )


def _mjcf_joints(path: Path | None) -> set[str]:
    """Names of every joint in an MJCF file (``<joint>`` and ``<freejoint>``)."""
    if path is None:
        return set()
    root = _parse_xml(path)
    return {
        name
        for tag in ("joint", "freejoint")
        for element in root.iter(tag)
        if (name := element.get("name")) is not None
    }


def _locked_with_mimics(
    where: str, model: pin.Model, urdf: UrdfFile | None, locked: dict[str, float]
) -> dict[str, float]:
    """The locked joints, with every mimic follower of a locked leader added; an unlocked
    mimic joint is refused (roboctl drives each joint on its own)."""
    for name in locked:
        if not model.existJointName(name):
            joints = ", ".join(model.names[1:])
            raise RobotDescriptionError(
                f"{where}: locked joint {name!r} is not a joint of the robot (joints: {joints})"
            )
    mimics = {} if urdf is None else urdf.mimics
    for follower, mimic in mimics.items():
        if follower in locked:
            continue
        if mimic.leader in locked:
            locked[follower] = mimic.multiplier * locked[mimic.leader] + mimic.offset
            continue
        raise RobotDescriptionError(
            f"{where}: joint {follower!r} mimics {mimic.leader!r} (a coupled joint, which "
            f"roboctl does not drive); lock its leader and it follows: --lock "
            f"{mimic.leader}=0.0, or [robot] locked_joints = {{ {mimic.leader} = 0.0 }}"
        )
    for name, value in locked.items():
        index = model.joints[model.getJointId(name)].idx_q
        lo, hi = model.lowerPositionLimit[index], model.upperPositionLimit[index]
        if not lo - 1e-9 <= value <= hi + 1e-9:
            raise RobotDescriptionError(
                f"{where}: locked joint {name!r} = {value:g} lies outside its limits "
                f"[{lo:g}, {hi:g}]; lock it inside them"
            )
    return locked


def _reduced(where: str, model: pin.Model, locked: Mapping[str, float]) -> pin.Model:
    if not locked:
        return model
    if len(locked) >= model.njoints - 1:
        raise RobotDescriptionError(
            f"{where}: every joint is locked ({', '.join(locked)}); leave at least one free"
        )
    q = pin.neutral(model)
    ids = []
    for name, value in locked.items():
        joint = model.getJointId(name)
        q[model.joints[joint].idx_q] = value
        ids.append(joint)
    # A URDF may name a joint and its child link alike (Pinocchio then refuses to make the
    # locked joint a frame): park the link's name while reducing. Both frames sit at the joint.
    for name in locked:
        for i, frame in enumerate(model.frames):
            if frame.name == name and frame.type != pin.FrameType.JOINT:
                frame.name = f"{name}\x00link"
                model.frames[i] = frame
    reduced = pin.buildReducedModel(model, sorted(ids), q)
    for i, frame in enumerate(reduced.frames):
        if frame.name.endswith("\x00link"):
            frame.name = frame.name.removesuffix("\x00link")
            reduced.frames[i] = frame
    reduced.gravity = model.gravity
    return reduced


def _locked_pairs(locked: Mapping[str, float] | None) -> tuple[tuple[str, float], ...]:
    pairs = []
    for name, value in (locked or {}).items():
        if not (isinstance(value, int | float) and math.isfinite(value)):
            raise RobotDescriptionError(
                f"locked joint {name!r}: expected a finite position [rad or m], got {value!r}"
            )
        pairs.append((str(name), float(value)))
    return tuple(pairs)


def _offset(where: Path, offset: Sequence[float] | None) -> tuple[float, float, float] | None:
    if offset is None:
        return None
    values = np.asarray(offset, dtype=float).reshape(-1)
    if values.shape != (3,) or not np.isfinite(values).all():
        raise RobotDescriptionError(
            f"{where}: tool_offset must be three finite numbers [m] (x, y, z in the tool "
            f"frame), got {list(offset)!r}"
        )
    x, y, z = (float(v) for v in values)
    return (x, y, z)


def _home(where: str, home: Sequence[float] | FloatArray, model: pin.Model) -> FloatArray:
    values = np.asarray(home, dtype=float).reshape(-1)
    if values.shape != (model.nv,) or not np.isfinite(values).all():
        raise RobotDescriptionError(
            f"{where}: home needs {model.nv} finite joint positions (one per joint: "
            f"{', '.join(model.names[1:])}), got {list(home)!r}"
        )
    return values


def _check_tool_frame(where: str, model: pin.Model, tool: str) -> None:
    if not model.existFrame(tool):
        names = [f.name for f in model.frames if f.name != "universe"]
        close = difflib.get_close_matches(tool, names, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise RobotDescriptionError(
            f"{where}: tool frame {tool!r} is not a frame of the robot; {hint}"
            f"(frames: {', '.join(names)})"
        )
    if model.frames[model.getFrameId(tool)].parentJoint == 0:
        raise RobotDescriptionError(
            f"{where}: tool frame {tool!r} is fixed to the base, not moved by any joint of the "
            "actuated chain; pick a frame on the arm (e.g. its last link)"
        )


def _parse_xml(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as e:
        raise RobotDescriptionError(f"robot description {str(path)!r} is not valid XML: {e}") from e


def _mjcf_gravity(path: Path) -> FloatArray:
    """MJCF ``<option gravity>`` (Pinocchio's parser ignores it); MuJoCo's default otherwise."""
    option = _parse_xml(path).find("option")
    text = None if option is None else option.get("gravity")
    if text is None:
        return np.array([0.0, 0.0, -9.81])
    try:
        return as_vector("gravity", [float(x) for x in text.split()], 3)
    except ValueError as e:
        raise RobotDescriptionError(
            f"{str(path)!r}: <option gravity={text!r}> must be three numbers [m/s²]"
        ) from e


def _parser_message(error: Exception) -> str:
    """The meaningful line of a Pinocchio parser error (they carry C++ file/line preambles)."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    if "message:" in lines and lines.index("message:") + 1 < len(lines):
        return lines[lines.index("message:") + 1]
    return lines[0] if lines else type(error).__name__


#: Frame names that say "tool centre point", most specific first.
_TOOL_NAMES = ("tool", "tcp", "tool0", "ee_link", "end_effector", "flange", "attachment_site")


def _default_tool_frame(model: pin.Model) -> str:
    """The task frame a user most likely means: a frame named like a tool centre point that
    the last joint moves, else the last link of the chain (the last body frame on the last
    joint)."""
    last = model.njoints - 1
    joint_kinds = (pin.FrameType.JOINT, pin.FrameType.FIXED_JOINT)
    on_last = [f for f in model.frames if f.parentJoint == last and f.type not in joint_kinds]
    on_last = on_last or [f for f in model.frames if f.parentJoint == last]
    names = [str(f.name) for f in on_last]
    for wanted in _TOOL_NAMES:
        for name in names:
            if name == wanted or name.endswith("_" + wanted):
                return name
    bodies = [str(f.name) for f in on_last if f.type == pin.FrameType.BODY]
    return bodies[-1] if bodies else names[-1]
