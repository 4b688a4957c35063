"""Robots from Denavit–Hartenberg tables, in the standard or Craig's modified convention.

Standard DH (Spong): ``T(i-1, i) = Rz(θi) Tz(di) Tx(ai) Rx(αi)``; joint i turns about
``z(i-1)`` and link i's inertial data are given in frame i, at the link's far end.

Modified DH (Craig): ``T(i-1, i) = Rx(α(i-1)) Tx(a(i-1)) Rz(θi) Tz(di)``; joint i turns about
``z(i)`` and link i's inertial data are given in frame i, at the joint. Row i of a modified
table therefore carries ``a(i-1)`` and ``α(i-1)`` next to ``di``, as in Craig's book and in Gaz
et al.'s Panda table.

In both conventions ``θi = qi + theta_offset``.

A table can also be written as plain data (a scenario's ``[robot.dh]``), read by
:meth:`DHTable.from_dict` and written back by :meth:`DHTable.to_dict`::

    [robot.dh]
    convention = "standard"   # or "modified"
    units = "deg"             # alpha, theta_offset and the flange's angles; default "rad"

    [[robot.dh.links]]
    a = 0.4318                # [m]
    alpha = 0.0
    d = 0.0                   # [m]
    mass = 17.4               # [kg], >= 0
    com = [-0.3638, 0.006, 0.2275]  # [m] in link frame i; default [0, 0, 0]
    inertia = [0.13, 0.524, 0.539]  # [kg·m²] about the CoM: Ixx, Iyy, Izz; or
                                    # Ixx, Ixy, Ixz, Iyy, Iyz, Izz; or a 3x3 list
    armature = 1.16           # [kg·m²], default 0
    theta_offset = 0.0        # default 0
    name = "shoulder"         # joint name, optional (all links or none)
"""

from __future__ import annotations

import difflib
import enum
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from roboctl._validation import as_vector
from roboctl.errors import RobotDescriptionError
from roboctl.types import FloatArray


class DHConvention(enum.Enum):
    """Which Denavit–Hartenberg convention a table follows."""

    STANDARD = "standard"
    MODIFIED = "modified"


class DHTableError(RobotDescriptionError):
    """A DH table given as data (a scenario's ``[robot.dh]``) that cannot be built.

    The message has one line per problem, each naming its field path.

    Attributes:
        problems: The individual one-line messages.
    """

    def __init__(self, problems: Sequence[str]) -> None:
        self.problems = tuple(problems)
        super().__init__("\n".join(self.problems))


class _Invalid(Exception):
    """A value that breaks its field's rule; the message states the rule, not the field."""


# A published inertia is exactly symmetric; one computed as R I Rᵀ is symmetric to rounding
# (~1e-16 relative). 1e-9 relative accepts any rounding and refuses a mistyped entry.
_SYMMETRY_RTOL = 1e-9
# Eigenvalues of a symmetric 3x3 come out to about 1e-16 of the largest; a principal moment
# of zero (a rod, a point mass) may read as -1e-17. Anything more negative is a real error.
_PSD_RTOL = 1e-12


def _fmt(value: float) -> str:
    return f"{value:.12g}"


def _compact(values: Any) -> str:
    """A number list or matrix on one line, 6 significant digits."""
    array = np.asarray(values, dtype=float)
    if array.ndim == 0:
        return f"{float(array):.6g}"
    return "[" + ", ".join(_compact(row) for row in array) + "]"


def _is_number(raw: Any) -> bool:
    return isinstance(raw, numbers.Real) and not isinstance(raw, bool | np.bool_)


def _number(raw: Any, unit: str, *, minimum: float | None = None) -> float:
    if isinstance(raw, np.ndarray) and raw.shape == () and raw.dtype.kind in "fiu":
        raw = raw.item()
    if not _is_number(raw):
        raise _Invalid(f"expected a number [{unit}], got {raw!r}")
    value = float(raw)
    if not math.isfinite(value):
        raise _Invalid(f"must be a finite number [{unit}], got {_fmt(value)}")
    if minimum is not None and value < minimum:
        raise _Invalid(f"must be >= {_fmt(minimum)} [{unit}], got {_fmt(value)}")
    return value


def _numeric_array(raw: Any) -> FloatArray | None:
    """``raw`` as a float array when it is an array or (nested) list of real numbers."""
    if isinstance(raw, np.ndarray):
        return raw.astype(float) if raw.dtype.kind in "fiu" else None
    if not isinstance(raw, list | tuple):
        return None
    if not all(_is_number(item) or _numeric_array(item) is not None for item in raw):
        return None
    try:
        return np.array(raw, dtype=float)
    except ValueError:  # ragged
        return None


def _vector3(raw: Any, unit: str) -> FloatArray:
    array = _numeric_array(raw)
    if array is None or array.shape != (3,):
        raise _Invalid(f"expected 3 numbers [{unit}], got {raw!r}")
    if not np.isfinite(array).all():
        raise _Invalid(f"must be 3 finite numbers [{unit}], got {_compact(array)}")
    return array


def _checked_inertia(raw: Any) -> FloatArray:
    """A 3x3 rotational inertia about the CoM [kg·m²]: finite, symmetric, PSD."""
    inertia = _numeric_array(raw)
    if inertia is None or inertia.shape != (3, 3):
        shape = getattr(inertia, "shape", None)
        got = f"shape {shape}" if shape is not None else repr(raw)
        raise _Invalid(f"expected a symmetric 3x3 matrix [kg·m²], got {got}")
    if not np.isfinite(inertia).all():
        raise _Invalid(f"must be finite [kg·m²], got {_compact(inertia)}")
    scale = float(np.abs(inertia).max())
    if np.abs(inertia - inertia.T).max() > _SYMMETRY_RTOL * scale:
        raise _Invalid(
            f"must be symmetric [kg·m²], got {_compact(inertia)}; give the principal moments "
            "(Ixx, Iyy, Izz), the six entries (Ixx, Ixy, Ixz, Iyy, Iyz, Izz) or a symmetric matrix"
        )
    inertia = (inertia + inertia.T) / 2
    eigenvalues = np.linalg.eigvalsh(inertia)
    if eigenvalues.min() < -_PSD_RTOL * np.abs(eigenvalues).max():
        raise _Invalid(
            "must be positive semi-definite [kg·m²] (no negative principal moment), got "
            f"eigenvalues {_compact(eigenvalues)}; check the signs of the products of inertia"
        )
    return inertia


def _frozen(array: FloatArray) -> FloatArray:
    array = np.array(array, dtype=float)  # a copy: never freeze the caller's array
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class DHLink:
    """One row of a DH table, with the link's inertial data and motor armature.

    Zero masses and singular inertias are legal (as in URDF and Pinocchio): a massless link
    whose inertia is given about its joint axis only, such as the PUMA 560's first link, is
    fine as long as the robot's joint-space inertia stays positive definite (see
    :func:`roboctl.models.well_posed.check_mass_matrix`).

    Attributes:
        a: Link length [m] (``ai`` standard, ``a(i-1)`` modified).
        alpha: Link twist [rad] (``αi`` standard, ``α(i-1)`` modified).
        d: Link offset [m].
        mass: Link mass [kg], >= 0.
        com: Centre of mass [m] in link frame i, shape (3,).
        inertia: Rotational inertia about the centre of mass [kg·m²], axes of link frame i,
            shape (3, 3), symmetric positive semi-definite.
        theta_offset: Constant added to the joint position [rad].
        armature: Reflected motor rotor inertia [kg·m²] added to the joint's diagonal of M.

    Raises:
        RobotDescriptionError: (a ``ValueError``) naming the first field that breaks its rule.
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
        checks: list[tuple[str, Any]] = [
            ("a", lambda v: _number(v, "m")),
            ("alpha", lambda v: _number(v, "rad")),
            ("d", lambda v: _number(v, "m")),
            ("mass", lambda v: _number(v, "kg", minimum=0.0)),
            ("com", lambda v: _frozen(_vector3(v, "m"))),
            ("inertia", lambda v: _frozen(_checked_inertia(v))),
            ("theta_offset", lambda v: _number(v, "rad")),
            ("armature", lambda v: _number(v, "kg·m²", minimum=0.0)),
        ]
        for name, check in checks:
            try:
                object.__setattr__(self, name, check(getattr(self, name)))
            except _Invalid as e:
                raise RobotDescriptionError(f"DH link {name}: {e}") from None

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, DHLink):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def _key(self) -> tuple[float | tuple[float, ...], ...]:
        return (
            self.a,
            self.alpha,
            self.d,
            self.mass,
            tuple(self.com.tolist()),
            tuple(self.inertia.ravel().tolist()),
            self.theta_offset,
            self.armature,
        )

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


_LINK_KEYS = ("a", "alpha", "d", "mass", "com", "inertia", "theta_offset", "armature", "name")
_TABLE_KEYS = ("convention", "units", "links", "flange", "gravity", "joint_names")
_FLANGE_KEYS = ("a", "alpha", "d", "theta")
_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
_REQUIRED_LINK_KEYS = {
    "a": "the link length [m]",
    "alpha": "the link twist [{units}]",
    "d": "the link offset [m]",
    "mass": "the link mass [kg] (0 for a massless link)",
    "inertia": "the inertia about the CoM [kg·m²] ([0, 0, 0] for a point mass)",
}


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
            raise RobotDescriptionError("a DH table needs at least one link; give one per joint")
        object.__setattr__(self, "links", tuple(self.links))
        object.__setattr__(self, "gravity", _frozen(as_vector("gravity", self.gravity, 3)))
        if self.joint_names is not None:
            names = tuple(self.joint_names)
            object.__setattr__(self, "joint_names", names)
            if len(names) != len(self.links):
                raise RobotDescriptionError(
                    f"joint_names has {len(names)} names for {len(self.links)} links; "
                    "give one name per link"
                )
            if not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names):
                raise RobotDescriptionError(
                    f"joint_names must be distinct non-empty strings, got {list(names)!r}"
                )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, DHTable):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def _key(self) -> tuple[Any, ...]:
        gravity = tuple(self.gravity.tolist())
        return (self.convention, self.links, self.flange, gravity, self.joint_names)

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.links)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], path: str = "robot.dh") -> DHTable:
        """Build a table from plain data, as read from a TOML file (see the module docstring).

        Args:
            data: The table: ``convention``, ``links`` (a list of rows), optional ``units``
                (``"rad"`` or ``"deg"``, for ``alpha``, ``theta_offset`` and the flange's
                ``alpha`` and ``theta``), ``flange``, ``gravity`` [m/s²], ``joint_names``.
            path: Where the data sit, for the messages (links are indexed from 0).

        Raises:
            DHTableError: (a :class:`~roboctl.errors.RobotDescriptionError`) with one line per
                problem, each naming its field path; every problem is reported, not the first.
        """
        problems: list[str] = []
        if not isinstance(data, Mapping):
            raise DHTableError([f"{path}: expected a table (convention, links, ...), got {data!r}"])
        problems += _unknown_keys(path, data, _TABLE_KEYS)

        units = data.get("units", "rad")
        if units not in _UNITS:
            problems.append(_choice(f"{path}.units", units, list(_UNITS)))
            units = "rad"
        scale = _UNITS[units]

        convention: DHConvention | None = None
        if "convention" not in data:
            problems.append(
                f"{path}.convention: missing; say 'standard' (Spong: Rz Tz Tx Rx) or "
                "'modified' (Craig: Rx Tx Rz Tz)"
            )
        else:
            try:
                convention = DHConvention(data["convention"])
            except ValueError:
                choices = [c.value for c in DHConvention]
                problems.append(_choice(f"{path}.convention", data["convention"], choices))

        links: list[DHLink] = []
        link_names: list[str | None] = []
        raw_links = data.get("links")
        if not isinstance(raw_links, list) or not raw_links:
            problems.append(
                f"{path}.links: expected a non-empty list of link tables (one [[{path}.links]] "
                f"per joint, base to tip), got {raw_links!r}"
            )
        else:
            for i, raw in enumerate(raw_links):
                where = f"{path}.links[{i}]"
                link, name = _link_from_dict(raw, where, units, scale, problems)
                if link is not None:
                    links.append(link)
                link_names.append(name)

        flange = DHFlange()
        if "flange" in data:
            flange = _flange_from_dict(data["flange"], f"{path}.flange", units, scale, problems)

        gravity = np.array([0.0, 0.0, -9.81])
        if "gravity" in data:
            try:
                gravity = _vector3(data["gravity"], "m/s²")
            except _Invalid as e:
                problems.append(f"{path}.gravity: {e}")

        joint_names = _joint_names(data, link_names, path, problems)

        if problems or convention is None:  # a missing or bad convention is a problem
            raise DHTableError(problems)
        return cls(convention, tuple(links), flange, gravity, joint_names)

    def to_dict(self) -> dict[str, Any]:
        """The table as plain data (angles in radians): the inverse of :meth:`from_dict`.

        Only TOML types appear (str, float, lists, tables); ``from_dict(t.to_dict()) == t``.
        """
        links: list[dict[str, Any]] = []
        for link in self.links:
            inertia = link.inertia
            if np.array_equal(inertia, np.diag(np.diag(inertia))):
                moments = np.diag(inertia).tolist()
            else:
                moments = [float(inertia[i, j]) for i, j in _UPPER]
            links.append(
                {
                    "a": float(link.a),
                    "alpha": float(link.alpha),
                    "d": float(link.d),
                    "mass": float(link.mass),
                    "com": link.com.tolist(),
                    "inertia": moments,
                    "theta_offset": float(link.theta_offset),
                    "armature": float(link.armature),
                }
            )
        f = self.flange
        data: dict[str, Any] = {
            "convention": self.convention.value,
            "links": links,
            "flange": {k: float(getattr(f, k)) for k in _FLANGE_KEYS},
            "gravity": self.gravity.tolist(),
        }
        if self.joint_names is not None:
            data["joint_names"] = list(self.joint_names)
        return data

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


# Ixx, Ixy, Ixz, Iyy, Iyz, Izz: the order of URDF's <inertia> and of Gaz et al.'s tables.
_UPPER = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def _unknown_keys(path: str, data: Mapping[str, Any], known: Sequence[str]) -> list[str]:
    problems = []
    for key in data:
        if key not in known:
            close = difflib.get_close_matches(str(key), known, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            problems.append(
                f"{path}.{key}: unknown key {key!r}{hint} (known: {', '.join(sorted(known))})"
            )
    return problems


def _choice(path: str, raw: Any, choices: list[str]) -> str:
    close = difflib.get_close_matches(str(raw), choices, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"{path}: expected one of {choices}, got {raw!r}{hint}"


def _inertia_from_data(raw: Any) -> FloatArray:
    """Principal moments (3), upper triangle (6) or a 3x3 list → a checked 3x3 matrix."""
    array = _numeric_array(raw)
    if array is not None and array.shape == (3,):
        array = np.diag(array)
    elif array is not None and array.shape == (6,):
        full = np.zeros((3, 3))
        for value, (i, j) in zip(array, _UPPER, strict=True):
            full[i, j] = full[j, i] = value
        array = full
    elif array is None or array.shape != (3, 3):
        raise _Invalid(
            "expected 3 numbers (Ixx, Iyy, Izz), 6 numbers (Ixx, Ixy, Ixz, Iyy, Iyz, Izz) or "
            f"a 3x3 list [kg·m²], got {raw!r}"
        )
    return _checked_inertia(array)


def _link_from_dict(
    raw: Any, where: str, units: str, scale: float, problems: list[str]
) -> tuple[DHLink | None, str | None]:
    if not isinstance(raw, Mapping):
        problems.append(f"{where}: expected a table (a, alpha, d, mass, inertia, ...), got {raw!r}")
        return None, None
    before = len(problems)
    problems += _unknown_keys(where, raw, _LINK_KEYS)
    for key, what in _REQUIRED_LINK_KEYS.items():
        if key not in raw:
            problems.append(f"{where}.{key}: missing; give {what.format(units=units)}")
    parsers: dict[str, Any] = {
        "a": lambda v: _number(v, "m"),
        "alpha": lambda v: _number(v, units) * scale,
        "d": lambda v: _number(v, "m"),
        "mass": lambda v: _number(v, "kg", minimum=0.0),
        "com": lambda v: _vector3(v, "m"),
        "inertia": _inertia_from_data,
        "theta_offset": lambda v: _number(v, units) * scale,
        "armature": lambda v: _number(v, "kg·m²", minimum=0.0),
    }
    values: dict[str, Any] = {}
    for key, parse in parsers.items():
        if key in raw:
            try:
                values[key] = parse(raw[key])
            except _Invalid as e:
                problems.append(f"{where}.{key}: {e}")
    name = raw.get("name")
    if name is not None and not (isinstance(name, str) and name):
        problems.append(f"{where}.name: expected a non-empty joint name, got {name!r}")
        name = None
    if len(problems) > before:
        return None, name
    values.setdefault("com", np.zeros(3))
    try:
        return DHLink(**values), name
    except RobotDescriptionError as e:  # pragma: no cover - every rule is checked above
        problems.append(f"{where}: {e}")
        return None, name


def _flange_from_dict(
    raw: Any, where: str, units: str, scale: float, problems: list[str]
) -> DHFlange:
    if not isinstance(raw, Mapping):
        problems.append(f"{where}: expected a table (a, alpha, d, theta), got {raw!r}")
        return DHFlange()
    problems += _unknown_keys(where, raw, _FLANGE_KEYS)
    values: dict[str, float] = {}
    for key in _FLANGE_KEYS:
        if key in raw:
            angle = key in ("alpha", "theta")
            try:
                value = _number(raw[key], units if angle else "m")
            except _Invalid as e:
                problems.append(f"{where}.{key}: {e}")
                continue
            values[key] = value * scale if angle else value
    return DHFlange(**values)


def _joint_names(
    data: Mapping[str, Any], link_names: list[str | None], path: str, problems: list[str]
) -> tuple[str, ...] | None:
    given = [n for n in link_names if n is not None]
    names: list[str] | None = None
    if "joint_names" in data:
        raw = data["joint_names"]
        if given:
            problems.append(
                f"{path}.joint_names: the links also have names; give the names either as "
                f"{path}.joint_names or as each link's name, not both"
            )
        elif not (isinstance(raw, list) and all(isinstance(n, str) and n for n in raw)):
            problems.append(f"{path}.joint_names: expected a list of joint names, got {raw!r}")
        else:
            names = list(raw)
            if link_names and len(names) != len(link_names):
                problems.append(
                    f"{path}.joint_names: {len(names)} names for {len(link_names)} links; "
                    "give one name per link"
                )
    elif given:
        if len(given) != len(link_names):
            missing = [i for i, n in enumerate(link_names) if n is None]
            problems.append(
                f"{path}.links[{missing[0]}].name: missing; name every link's joint or none"
            )
        else:
            names = list(given)
    if names is not None and len(set(names)) != len(names):
        duplicates = sorted({n for n in names if names.count(n) > 1})
        problems.append(f"{path}: joint names must be distinct, {duplicates} repeat")
    return tuple(names) if names is not None else None


def _rot_x(angle: float) -> pin.SE3:
    return pin.SE3(pin.utils.rotate("x", angle), np.zeros(3))


def _rot_z(angle: float) -> pin.SE3:
    return pin.SE3(pin.utils.rotate("z", angle), np.zeros(3))


def _trans(x: float, y: float, z: float) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([x, y, z], dtype=float))
