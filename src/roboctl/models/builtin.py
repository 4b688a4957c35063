"""The built-in robots, shipped as package data with their published parameters.

Sources are cited in each description file and in ``shared/data/robots.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from roboctl.errors import RobotDescriptionError, UnknownName
from roboctl.models.catalog import BUILTIN_CATALOG
from roboctl.models.description import RobotDescription
from roboctl.models.dh import DHConvention, DHFlange, DHLink, DHTable
from roboctl.models.friction import SigmoidFriction
from roboctl.models.limits import JointLimits
from roboctl.models.robot_model import RobotModel

_DESCRIPTIONS = resources.files("roboctl.models") / "descriptions"


def _file(name: str) -> Path:
    return Path(str(_DESCRIPTIONS / f"{name}.xml"))


def _limits(
    q_min: list[float],
    q_max: list[float],
    v_max: list[float],
    tau_max: list[float],
    a_max: list[float] | None = None,
    jerk_max: list[float] | None = None,
    torque_rate_max: list[float] | None = None,
) -> JointLimits:
    n = len(q_min)
    inf = [np.inf] * n
    return JointLimits(
        position_min=np.array(q_min),
        position_max=np.array(q_max),
        velocity_max=np.array(v_max),
        torque_max=np.array(tau_max),
        acceleration_max=np.array(a_max or inf),
        jerk_max=np.array(jerk_max or inf),
        torque_rate_max=np.array(torque_rate_max or inf),
    )


# Gaz et al., RA-L 2019, Table I: τf = φ1/(1 + exp(−φ2(q̇ + φ3))) − φ1/(1 + exp(−φ2 φ3)).
PANDA_FRICTION = SigmoidFriction(
    phi1=np.array([0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489]),
    phi2=np.array([5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336]),
    phi3=np.array([0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526]),
)

# libfranka 0.9.2 (Panda): velocity, acceleration, jerk, torque rate; torques from Franka's
# datasheet; positions as used by Gaz et al.
PANDA_LIMITS = _limits(
    q_min=[-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973],
    q_max=[2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
    v_max=[2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61],
    tau_max=[87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0],
    a_max=[15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0],
    jerk_max=[7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0],
    torque_rate_max=[1000.0 - 1e-3] * 7,
)

UR5_LIMITS = _limits(
    q_min=[-2 * np.pi] * 6,
    q_max=[2 * np.pi] * 6,
    v_max=[np.pi] * 6,
    tau_max=[150.0, 150.0, 150.0, 28.0, 28.0, 28.0],
)

_IIWA_Q = np.deg2rad([170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0])
IIWA14_LIMITS = _limits(
    q_min=list(-_IIWA_Q),
    q_max=list(_IIWA_Q),
    v_max=list(np.deg2rad([85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0])),
    tau_max=[320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0],
)


def _sym(ixx: float, ixy: float, ixz: float, iyy: float, iyz: float, izz: float) -> np.ndarray:
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


# Gaz et al. (RA-L 2019): Craig modified DH (Load_Franka_DH.m), Table VIII masses and CoMs,
# Table IX inertias [Ixx, Ixy, Ixz, Iyy, Iyz, Izz]; armature 0.1 as in MuJoCo Menagerie.
_PANDA_ROWS = [
    # a(i-1), α(i-1), d(i), mass, CoM, inertia about CoM
    (0.0, 0.0, 0.333, 4.970684, [3.875e-3, 2.081e-3, -0.04762],
     _sym(0.70337, -1.39e-4, 6.772e-3, 0.70661, 1.9169e-2, 9.117e-3)),
    (0.0, -np.pi / 2, 0.0, 0.646926, [-3.141e-3, -2.872e-2, 3.495e-3],
     _sym(7.962e-3, -3.925e-3, 1.0254e-2, 2.811e-2, 7.04e-4, 2.5995e-2)),
    (0.0, np.pi / 2, 0.316, 3.228604, [2.7518e-2, 3.9252e-2, -6.6502e-2],
     _sym(3.7242e-2, -4.761e-3, -1.1396e-2, 3.6155e-2, -1.2805e-2, 1.083e-2)),
    (0.0825, np.pi / 2, 0.0, 3.587895, [-5.317e-2, 1.04419e-1, 2.7454e-2],
     _sym(2.5853e-2, 7.796e-3, -1.332e-3, 1.9552e-2, 8.641e-3, 2.8323e-2)),
    (-0.0825, -np.pi / 2, 0.384, 1.225946, [-1.1953e-2, 4.1065e-2, -3.8437e-2],
     _sym(3.5549e-2, -2.117e-3, -4.037e-3, 2.9474e-2, 2.29e-4, 8.627e-3)),
    (0.0, np.pi / 2, 0.0, 1.666555, [6.0149e-2, -1.4117e-2, -1.0517e-2],
     _sym(1.964e-3, 1.09e-4, -1.158e-3, 4.354e-3, 3.41e-4, 5.433e-3)),
    (0.088, np.pi / 2, 0.0, 0.735522, [1.0517e-2, -4.252e-3, 6.1597e-2],
     _sym(1.2516e-2, -4.28e-4, -1.196e-3, 1.0027e-2, -7.41e-4, 4.815e-3)),
]  # fmt: skip

PANDA_DH = DHTable(
    convention=DHConvention.MODIFIED,
    links=tuple(
        DHLink(a=a, alpha=alpha, d=d, mass=m, com=np.array(c), inertia=inertia, armature=0.1)
        for a, alpha, d, m, c, inertia in _PANDA_ROWS
    ),
    flange=DHFlange(d=0.107),
    joint_names=tuple(f"joint{i}" for i in range(1, 8)),
)

# UR's standard DH table and masses/CoMs (physical_parameters.yaml); the inertia tensors are
# roboctl's solid-cylinder approximation documented in ur5.xml.
_UR5_ROWS = [
    # a, α, d, mass, CoM in DH frame i, diagonal inertia about CoM in frame-i axes
    (0.0, np.pi / 2, 0.089159, 3.7, [0.0, -0.02561, 0.00193], [0.0102675, 0.00666, 0.0102675]),
    (-0.425, 0.0, 0.0, 8.393, [0.2125, 0.0, 0.11336], [0.0151074, 0.133886, 0.133886]),
    (-0.39225, 0.0, 0.0, 2.33, [0.15, 0.0, 0.0265], [0.0029125, 0.0313307, 0.0313307]),
    (0.0, np.pi / 2, 0.10915, 1.219, [0.0, -0.0018, 0.01634], [0.00207992, 0.00123424, 0.00207992]),
    (0.0, -np.pi / 2, 0.09465, 1.219, [0.0, 0.0018, 0.01634], [0.00207992, 0.00123424, 0.00207992]),
    (0.0, 0.0, 0.0823, 0.1879, [0.0, 0.0, -0.001159], [8.46959e-05, 8.46959e-05, 0.000132117]),
]  # fmt: skip

UR5_DH = DHTable(
    convention=DHConvention.STANDARD,
    links=tuple(
        DHLink(a=a, alpha=alpha, d=d, mass=m, com=np.array(c), inertia=np.diag(i))
        for a, alpha, d, m, c, i in _UR5_ROWS
    ),
    joint_names=(
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    ),
)

# PUMA 560: Armstrong, Khatib & Burdick, "The explicit dynamic model and inertial parameters
# of the PUMA 560 arm", ICRA 1986, as tabulated in Corke's Robotics Toolbox (mdl_puma560.m;
# Puma560.py in the Python toolbox). Standard DH; CoM r in link frame i [m]; principal inertia
# about the CoM in frame-i axes [kg·m²]; armature Jm·G² [kg·m²] from motor inertia Jm and gear
# ratio G. Link 1 is massless with an inertia about its joint axis only (y1 = z0), as
# published: M(q) stays positive definite. The toolbox's joint limits (qlim, deg) are
# [-160, 160], [-45, 225], [-225, 45], [-110, 170], [-100, 100], [-266, 266].
# As published, links 1 and 3 break the triangle inequality (0 + 0 < 0.35; 0.066 + 0.0125 <
# 0.086), which MuJoCo will not take as is. Moving c·(1 - a aᵀ) across a joint of axis a,
# from parent to child, leaves M(q) and the bias forces unchanged; link 1 → diag(0.175, 0.35,
# 0.175) and 0.004·diag(1, 1, 0) from link 2 to link 3 as 0.004·diag(1, 0, 1) (z2 = -y3) give
# an exactly equivalent, physically consistent table (tests/models/test_dh.py checks it).
_PUMA560_JM = (200e-6, 200e-6, 200e-6, 33e-6, 33e-6, 33e-6)
_PUMA560_G = (-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686)
_PUMA560_ROWS = [
    # a, α, d, mass, CoM in DH frame i, diagonal inertia about CoM in frame-i axes
    (0.0, np.pi / 2, 0.0, 0.0, [0.0, 0.0, 0.0], [0.0, 0.35, 0.0]),
    (0.4318, 0.0, 0.0, 17.4, [-0.3638, 0.006, 0.2275], [0.13, 0.524, 0.539]),
    (0.0203, -np.pi / 2, 0.15005, 4.8, [-0.0203, -0.0141, 0.070], [0.066, 0.086, 0.0125]),
    (0.0, np.pi / 2, 0.4318, 0.82, [0.0, 0.019, 0.0], [1.8e-3, 1.3e-3, 1.8e-3]),
    (0.0, -np.pi / 2, 0.0, 0.34, [0.0, 0.0, 0.0], [0.3e-3, 0.4e-3, 0.3e-3]),
    (0.0, 0.0, 0.0, 0.09, [0.0, 0.0, 0.032], [0.15e-3, 0.15e-3, 0.04e-3]),
]  # fmt: skip

PUMA560_DH = DHTable(
    convention=DHConvention.STANDARD,
    links=tuple(
        DHLink(
            a=a, alpha=alpha, d=d, mass=m, com=np.array(c), inertia=np.diag(i),
            armature=jm * g**2,
        )
        for (a, alpha, d, m, c, i), jm, g in zip(
            _PUMA560_ROWS, _PUMA560_JM, _PUMA560_G, strict=True
        )
    ),
)  # fmt: skip

BUILTIN_ROBOTS: dict[str, RobotDescription] = {
    "planar2": RobotDescription(
        name="planar2",
        path=_file("planar2"),
        limits=JointLimits.unlimited(2),
        home=np.array([0.0, np.pi / 2]),
        source=BUILTIN_CATALOG["planar2"].source,
    ),
    "panda": RobotDescription(
        name="panda",
        path=_file("panda"),
        limits=PANDA_LIMITS,
        friction=PANDA_FRICTION,
        home=np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4]),
        source=BUILTIN_CATALOG["panda"].source,
    ),
    "ur5": RobotDescription(
        name="ur5",
        path=_file("ur5"),
        limits=UR5_LIMITS,
        home=np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0]),
        source=BUILTIN_CATALOG["ur5"].source,
    ),
    "iiwa14": RobotDescription(
        name="iiwa14",
        path=_file("iiwa14"),
        limits=IIWA14_LIMITS,
        home=np.array([0.0, np.pi / 6, 0.0, -np.pi / 2, 0.0, np.pi / 3, 0.0]),
        source=BUILTIN_CATALOG["iiwa14"].source,
    ),
}


def robot_description(
    name_or_path: str | Path,
    *,
    name: str | None = None,
    dh: Mapping[str, Any] | DHTable | None = None,
    package_paths: Sequence[str | Path] = (),
    locked_joints: Mapping[str, float] | None = None,
    tool_frame: str | None = None,
    tool_offset: Sequence[float] | None = None,
    home: Sequence[float] | None = None,
) -> RobotDescription:
    """The description of a built-in robot by name, of an MJCF/URDF file by path, or of a DH
    table, loaded as asked.

    Args:
        name_or_path: A built-in name (``roboctl robots``) or a file path (ignored with
            ``dh``).
        name: The robot's name (default: the built-in name or the file's stem).
        dh: A DH table (or its scenario form, see :meth:`DHTable.from_dict`).
        package_paths: Directories searched first for ``package://`` URIs.
        locked_joints: Joints to hold at a position [rad or m].
        tool_frame: The task frame.
        tool_offset: Tool centre point [m] in the tool frame.
        home: Home posture [rad].

    Raises:
        UnknownName: For a name that is neither built in nor a path to a file.
        RobotDescriptionError: For a file or table that cannot be loaded as asked.
    """
    if dh is not None:
        table = dh if isinstance(dh, DHTable) else DHTable.from_dict(dh, "robot.dh")
        return RobotDescription.from_dh(
            table, name=name or "dh_robot", tool_offset=tool_offset, home=home
        )
    text = str(name_or_path)
    options = bool(package_paths or locked_joints or tool_frame or tool_offset or home)
    if text in BUILTIN_ROBOTS:
        builtin = BUILTIN_ROBOTS[text]
        if not options:
            return builtin
        if locked_joints:
            raise RobotDescriptionError(
                f"robot {text!r} is built in with its published limits for every joint; lock "
                "joints of a robot file instead (robot.file)"
            )
        return RobotDescription.from_file(
            builtin.path or text,
            name=builtin.name,
            tool_frame=tool_frame,
            tool_offset=tool_offset,
            home=home if home is not None else builtin.home,
            limits=builtin.limits,
            friction=builtin.friction,
            source=builtin.source,
        )
    looks_like_path = isinstance(name_or_path, Path) or any(c in text for c in "/\\.")
    if looks_like_path:
        return RobotDescription.from_file(
            text,
            name=name if name and name != Path(text).stem else None,
            package_paths=package_paths,
            locked_joints=locked_joints,
            tool_frame=tool_frame,
            tool_offset=tool_offset,
            home=home,
        )
    raise UnknownName("robot", text, BUILTIN_ROBOTS)


def load_robot(name_or_path: str | Path, *, with_friction: bool = False) -> RobotModel:
    """The :class:`RobotModel` of a built-in robot or of an MJCF/URDF file.

    Args:
        name_or_path: ``planar2``, ``panda``, ``ur5``, ``iiwa14``, or a file path.
        with_friction: Attach the robot's friction law to the model.
    """
    return robot_description(name_or_path).build_model(with_friction=with_friction)
