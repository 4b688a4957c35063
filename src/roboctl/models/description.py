"""RobotDescription: one robot's description file plus the facts a file cannot carry.

The plant (MuJoCo) and the model (Pinocchio) are both built from the same description, so
they agree by construction; model error is then injected by perturbing one of them.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from roboctl._validation import as_vector
from roboctl.errors import RobotDescriptionError
from roboctl.models.friction import JointFriction
from roboctl.models.limits import JointLimits
from roboctl.models.robot_model import RobotModel, _limits_from_pinocchio
from roboctl.types import FloatArray


@dataclass(frozen=True)
class RobotDescription:
    """A robot as described by an MJCF or URDF file, with its published limits and friction.

    Attributes:
        name: Robot name.
        path: The MJCF (``.xml``) or URDF (``.urdf``) file.
        limits: Joint limits; read from the file when not given.
        friction: The robot's published friction law, or ``None``.
        home: A comfortable configuration [rad]; ``None`` for the middle of the limits.
        tool_frame: Name of the default task frame in the file.
        source: Where the parameters come from (one line).
    """

    name: str
    path: Path
    limits: JointLimits | None = None
    friction: JointFriction | None = None
    home: FloatArray | None = None
    tool_frame: str = "tool"
    source: str = ""

    @classmethod
    def from_file(cls, path: str | Path, *, name: str | None = None) -> RobotDescription:
        """Describe the robot in an MJCF or URDF file; limits come from the file.

        Raises:
            RobotDescriptionError: If the file is missing, of an unknown kind, or malformed.
        """
        path = Path(path)
        untitled = cls(name=name or path.stem, path=path, source=str(path))
        tool = _default_tool_frame(untitled.pinocchio_model())
        return cls(name=untitled.name, path=path, tool_frame=tool, source=str(path))

    @property
    def is_mjcf(self) -> bool:
        """Whether the file is MJCF (else URDF)."""
        return self.path.suffix.lower() == ".xml"

    def pinocchio_model(self) -> pin.Model:
        """Parse the file into a fresh Pinocchio model."""
        path = self.path
        if not path.is_file():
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
        try:
            _parse_xml(path)  # a clear message for broken XML before the parsers see it
            if suffix == ".xml":
                model = pin.buildModelFromMJCF(str(path))
                model.gravity = pin.Motion(_mjcf_gravity(path), np.zeros(3))
            else:
                model = pin.buildModelFromUrdf(str(path))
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
        return model

    def build_model(self, *, with_friction: bool = False) -> RobotModel:
        """Build the :class:`RobotModel` a controller believes in.

        Args:
            with_friction: Attach the published friction law (raises if there is none).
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
        )

    @property
    def dof(self) -> int:
        """Number of joints (parses the file)."""
        return int(self.pinocchio_model().nv)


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


def _default_tool_frame(model: pin.Model) -> str:
    """A frame called ``tool`` if present, else the last frame of the chain."""
    names = [f.name for f in model.frames]
    return "tool" if "tool" in names else names[-1]
