"""The MuJoCo model of a robot description: the file itself, or one generated from its model.

- **MJCF** files are MuJoCo's own: MuJoCo loads them (geoms, contact, options and all); locked
  joints are removed by welding their body at the locked position, and the tool frame gets a
  site when the file has none.
- **URDF** files and **DH tables** reach MuJoCo through the Pinocchio model roboctl built from
  them (locked joints removed, continuous joints as unbounded hinges): one body per joint with
  the same placement, inertia and armature, and a site for every frame. Model and plant then
  agree by construction (``roboctl.plants.agreement`` checks it), and the dynamics never need
  the meshes. Collision geometry is added only on request (``collision="meshes"``), from the
  URDF's ``<collision>`` shapes: binary STL and OBJ as they are, ASCII STL and COLLADA
  converted by trimesh (the ``meshes`` extra); a mesh that cannot be found or read is dropped
  with one warning.

MuJoCo refuses a moving body without mass or rotational inertia, which URDF and Pinocchio
allow (a massless link between two joints): such a body gets :data:`MIN_MASS` and
:data:`MIN_INERTIA`, far below anything that shows in the dynamics. An inertia that violates
the triangle inequality (which MuJoCo also refuses) is mended by an exact transfer across its
joint (:func:`physically_consistent_inertias`), or raised just enough where that is not
possible; the agreement check then says whether it shows.
"""

from __future__ import annotations

import enum
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from roboctl.errors import RobotDescriptionError, RobotFileWarning
from roboctl.models.description import RobotDescription
from roboctl.models.packages import PackageResolver
from roboctl.models.robot_model import parsed_position_limits
from roboctl.models.urdf import CollisionShape
from roboctl.types import FloatArray

#: Mass [kg] given to a massless moving body (MuJoCo's floor is 1e-15).
MIN_MASS = 1e-12
#: Principal inertia [kg·m²] given to a body without rotational inertia.
MIN_INERTIA = 1e-12

#: Mesh formats MuJoCo reads.
_MESH_FORMATS = (".stl", ".obj", ".msh")


class CollisionGeometry(enum.Enum):
    """Which collision geometry a generated plant carries."""

    NONE = "none"
    """No geoms: the tool's contact with the environment is roboctl's own contact model."""
    MESHES = "meshes"
    """The URDF's ``<collision>`` shapes: primitives, and the meshes that can be read."""


def mujoco_model(
    description: RobotDescription, collision: CollisionGeometry = CollisionGeometry.NONE
) -> mujoco.MjModel:
    """Compile the MuJoCo model of ``description`` (see the module docstring).

    Raises:
        RobotDescriptionError: If MuJoCo cannot compile it (the message names the file).
    """
    where = description.source or description.name
    spec = mujoco_spec(description, collision)
    try:
        return spec.compile()
    except ValueError as e:
        message = str(e).strip().splitlines()[0]
        if spec.meshes and not description.is_mjcf:
            # A mesh file MuJoCo cannot decode: the plant goes without collision geometry.
            warnings.warn(
                f"{where}: a collision mesh could not be read ({message}); the plant has no "
                "collision geometry (the dynamics do not need it)",
                RobotFileWarning,
                stacklevel=2,
            )
            return mujoco_model(description, CollisionGeometry.NONE)
        raise RobotDescriptionError(f"MuJoCo cannot load {where!r}: {message}") from e


def mujoco_spec(
    description: RobotDescription, collision: CollisionGeometry = CollisionGeometry.NONE
) -> mujoco.MjSpec:
    """The MjSpec :func:`mujoco_model` compiles (``spec.to_xml()`` writes it as MJCF)."""
    if description.is_mjcf:
        return _mjcf_spec(description)
    return pinocchio_spec(
        description.pinocchio_model(),
        name=description.name,
        collisions=() if collision is CollisionGeometry.NONE else _collisions(description),
        resolver=description.package_resolver(),
    )


# ------------------------------------------------------------------------------ from Pinocchio


def pinocchio_spec(
    model: pin.Model,
    *,
    name: str,
    collisions: Iterable[CollisionShape] = (),
    resolver: PackageResolver | None = None,
) -> mujoco.MjSpec:
    """An MjSpec with the same kinematic tree, inertias and armature as a Pinocchio model of
    a fixed-base arm (one-DOF joints), and one site per frame.

    Joint damping and friction are not written: the plant sets them from its friction law.
    """
    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.gravity = np.array(model.gravity.linear)
    bodies: dict[int, mujoco.MjsBody] = {0: spec.worldbody}
    body_names = _body_names(model)
    inertias = physically_consistent_inertias(model)
    for j in range(1, model.njoints):
        placement = model.jointPlacements[j]
        body = bodies[model.parents[j]].add_body(
            name=body_names[j],
            pos=np.array(placement.translation),
            quat=_wxyz(placement.rotation),
        )
        _set_inertia(body, inertias[j])
        _add_joint(body, model, j)
        bodies[j] = body
    sites = {"universe"}
    for frame in model.frames:
        if frame.type in (pin.FrameType.JOINT, pin.FrameType.FIXED_JOINT) or frame.name in sites:
            continue  # MuJoCo names are unique: the first frame of a name gets the site
        sites.add(frame.name)
        bodies[frame.parentJoint].add_site(
            name=frame.name,
            pos=np.array(frame.placement.translation),
            quat=_wxyz(frame.placement.rotation),
        )
    shapes = list(collisions)
    if shapes:
        _add_collisions(spec, model, bodies, shapes, resolver)
    return spec


def _body_names(model: pin.Model) -> dict[int, str]:
    """Each joint's body: the link frame at the joint's origin (a URDF child link), else the
    joint's own name."""
    names = {j: f"{model.names[j]}_body" for j in range(1, model.njoints)}
    for frame in reversed(list(model.frames)):
        if frame.type == pin.FrameType.BODY and frame.placement.isIdentity(1e-12):
            names[frame.parentJoint] = frame.name
    return names


def _add_joint(body: mujoco.MjsBody, model: pin.Model, j: int) -> None:
    joint = model.joints[j]
    axis = joint_axis(model, j)
    revolute = joint.shortname().startswith("JointModelR")
    index = joint.idx_q
    lower, upper = parsed_position_limits(model)
    lo, hi = float(lower[index]), float(upper[index])
    limited = bool(np.isfinite(lo) and np.isfinite(hi))
    body.add_joint(
        name=model.names[j],
        type=mujoco.mjtJoint.mjJNT_HINGE if revolute else mujoco.mjtJoint.mjJNT_SLIDE,
        axis=axis,
        range=[lo, hi] if limited else [0.0, 0.0],
        limited=mujoco.mjtLimited.mjLIMITED_TRUE if limited else mujoco.mjtLimited.mjLIMITED_FALSE,
        armature=float(model.armature[joint.idx_v]),
    )


def physically_consistent_inertias(model: pin.Model) -> list[pin.Inertia]:
    """The model's link inertias, each made to satisfy the triangle inequality without
    changing the dynamics where that is possible.

    A massless rotor ``c (1 − a aᵀ)`` about a joint's axis ``a`` has no inertia about ``a``: it
    contributes the same kinetic energy (and no gravity) on either side of the joint, so it
    can move from the parent link to the child exactly. A child that violates the inequality
    gets the smallest such ``c`` that mends it, taken from its parent (from nothing, for a link
    on the fixed base); where the parent cannot spare it, the child is mended alone, which
    the agreement check then reports.
    """
    inertias = [pin.Inertia(i.mass, i.lever.copy(), i.inertia.copy()) for i in model.inertias]
    for j in range(1, model.njoints):
        rotational = inertias[j].inertia
        if _consistent(rotational):
            continue
        axis = joint_axis(model, j)
        rotor = np.eye(3) - np.outer(axis, axis)
        c = _smallest_mend(rotational, rotor)
        parent = int(model.parents[j])
        if parent != 0:
            # The same rotor in the parent's frame (the joint's placement turns its axes).
            rotation = model.jointPlacements[j].rotation
            reduced = inertias[parent].inertia - c * rotation @ rotor @ rotation.T
            if not _consistent(reduced):
                continue  # cannot be moved exactly; _set_inertia mends the child alone
            inertias[parent] = pin.Inertia(inertias[parent].mass, inertias[parent].lever, reduced)
        inertias[j] = pin.Inertia(inertias[j].mass, inertias[j].lever, rotational + c * rotor)
    return inertias


def _consistent(rotational: FloatArray) -> bool:
    """Positive semi-definite and ``A + B ≥ C`` for the principal moments."""
    moments = np.linalg.eigvalsh(rotational)
    return bool(moments[0] >= -1e-15 and moments[0] + moments[1] >= moments[2] * (1 - 1e-12))


def _smallest_mend(rotational: FloatArray, rotor: FloatArray) -> float:
    """The smallest ``c ≥ 0`` with ``rotational + c·rotor`` consistent (bisection)."""
    high = max(float(np.trace(rotational)), 1e-12)
    while not _consistent(rotational + high * rotor):
        high *= 2
    low = 0.0
    for _ in range(60):
        middle = 0.5 * (low + high)
        low, high = (low, middle) if _consistent(rotational + middle * rotor) else (middle, high)
    return high


def joint_axis(model: pin.Model, j: int) -> FloatArray:
    """The unit axis [-] of one-DOF joint ``j``, in the joint's own frame."""
    joint = model.joints[j]
    kind = joint.shortname()
    if kind.endswith("Unaligned"):
        axis: FloatArray = np.array(joint.extract().axis, dtype=float)
        return axis / np.linalg.norm(axis)
    unit: FloatArray = np.eye(3)["XYZ".index(kind[-1])]
    return unit


def _set_inertia(body: mujoco.MjsBody, inertia: pin.Inertia) -> None:
    """Mass, centre of mass and rotational inertia, floored and balanced as MuJoCo needs."""
    moments, axes = np.linalg.eigh(np.array(inertia.inertia))
    moments = np.maximum(moments, MIN_INERTIA)
    deficit = moments[2] - moments[0] - moments[1]  # eigh sorts: moments[2] is the largest
    if deficit > 0:
        moments[:2] += deficit / 2
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    body.mass = max(float(inertia.mass), MIN_MASS)
    body.ipos = np.array(inertia.lever)
    body.iquat = _wxyz(axes)
    body.inertia = moments
    body.explicitinertial = True


def _wxyz(rotation: FloatArray) -> FloatArray:
    x, y, z, w = pin.Quaternion(np.asarray(rotation)).coeffs()
    return np.array([w, x, y, z])


# --------------------------------------------------------------------------- collision shapes


def _collisions(description: RobotDescription) -> tuple[CollisionShape, ...]:
    urdf = description.urdf
    return () if urdf is None else urdf.collisions


def _add_collisions(
    spec: mujoco.MjSpec,
    model: pin.Model,
    bodies: dict[int, mujoco.MjsBody],
    shapes: list[CollisionShape],
    resolver: PackageResolver | None,
) -> None:
    dropped: list[str] = []
    converted: dict[str, bytes] = {}
    for i, shape in enumerate(shapes):
        if not model.existFrame(shape.link):
            continue
        frame = model.frames[model.getFrameId(shape.link)]
        pose = frame.placement * shape.origin
        geom = bodies[frame.parentJoint].add_geom(
            pos=np.array(pose.translation), quat=_wxyz(pose.rotation)
        )
        if shape.kind == "box":
            geom.type = mujoco.mjtGeom.mjGEOM_BOX
            geom.size = np.array(shape.size) / 2  # URDF: edge lengths; MuJoCo: half-sizes
        elif shape.kind == "cylinder":
            geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
            geom.size = [shape.size[0], shape.size[1] / 2, 0.0]
        elif shape.kind == "sphere":
            geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
            geom.size = [shape.size[0], 0.0, 0.0]
        else:
            path = None if resolver is None else resolver.resolve(shape.mesh)
            name = f"collision_mesh_{i}"
            if path is not None and path.suffix.lower() in _MESH_FORMATS and not _ascii_stl(path):
                file = str(path)
            elif path is not None and (stl := _as_stl(path)) is not None:
                file = converted_name = f"{name}.stl"  # handed to MuJoCo as an asset
                converted[converted_name] = stl
            else:
                spec.delete(geom)
                dropped.append(shape.mesh)
                continue
            mesh = spec.add_mesh(name=name, file=file, scale=shape.size)
            geom.type = mujoco.mjtGeom.mjGEOM_MESH
            geom.meshname = mesh.name
    if converted:
        spec.assets = {**spec.assets, **converted}
    if dropped:
        warnings.warn(
            f"{len(dropped)} collision mesh(es) could not be found or read (e.g. "
            f"{dropped[0]!r}; MuJoCo reads {', '.join(_MESH_FORMATS)}, and DAE and other "
            "formats with the `meshes` extra, pip install 'roboctl[meshes]'): the plant has no "
            "collision geometry for them; the dynamics do not need it (give --package-path "
            "to resolve package:// URIs)",
            RobotFileWarning,
            stacklevel=3,
        )


def _ascii_stl(path: Path) -> bool:
    """Whether an STL file is ASCII (MuJoCo reads binary STL only): a binary file's size is
    fixed by the face count in its header."""
    if path.suffix.lower() != ".stl":
        return False
    size = path.stat().st_size
    with path.open("rb") as stream:
        head = stream.read(84)
    faces = int.from_bytes(head[80:84], "little") if len(head) == 84 else -1
    return head.startswith(b"solid") and size != 84 + 50 * faces


def _as_stl(path: Path) -> bytes | None:
    """A mesh MuJoCo cannot read (COLLADA ``.dae``, ``.ply``, …) as binary STL, by trimesh
    (the ``meshes`` extra); ``None`` when trimesh is missing or cannot read it either."""
    try:
        import trimesh
    except ImportError:
        return None
    try:
        mesh: Any = trimesh.load(str(path), force="mesh")  # a Trimesh (its stubs say less)
        data = mesh.export(file_type="stl")
    except Exception:  # trimesh raises many kinds for unreadable files
        return None
    return data if isinstance(data, bytes) and len(data) > 84 else None  # 84: header, no faces


# -------------------------------------------------------------------------------- MJCF files


def _mjcf_spec(description: RobotDescription) -> mujoco.MjSpec:
    path = description.path
    assert path is not None  # is_mjcf
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as e:
        raise RobotDescriptionError(
            f"MuJoCo cannot load {str(path)!r}: {str(e).strip().splitlines()[0]}"
        ) from e
    locked = description.locked
    if locked:
        _weld_locked(spec, path, locked)
    tool = description.tool_frame
    if spec.site(tool) is None:
        _add_tool_site(spec, description, tool)
    return spec


def _weld_locked(spec: mujoco.MjSpec, path: Path, locked: dict[str, float]) -> None:
    """Remove each locked joint, fixing its body at the locked position."""
    compiled = spec.compile()
    data = mujoco.MjData(compiled)
    data.qpos[:] = compiled.qpos0
    for name, value in locked.items():
        joint = mujoco.mj_name2id(compiled, mujoco.mjtObj.mjOBJ_JOINT, name)
        data.qpos[compiled.jnt_qposadr[joint]] = value
    mujoco.mj_kinematics(compiled, data)
    welded: set[int] = set()
    for name in locked:
        joint = mujoco.mj_name2id(compiled, mujoco.mjtObj.mjOBJ_JOINT, name)
        body_id = int(compiled.jnt_bodyid[joint])
        first = int(compiled.body_jntadr[body_id])
        siblings = [
            mujoco.mj_id2name(compiled, mujoco.mjtObj.mjOBJ_JOINT, j)
            for j in range(first, first + int(compiled.body_jntnum[body_id]))
        ]
        unlocked = [sibling for sibling in siblings if sibling not in locked]
        if unlocked:
            raise RobotDescriptionError(
                f"{str(path)!r}: locked joint {name!r} moves a body with joint "
                f"{unlocked[0]!r}, which is not locked; lock every joint of that body"
            )
        spec.delete(spec.joint(name))
        if body_id in welded:
            continue
        welded.add(body_id)
        parent = int(compiled.body_parentid[body_id])
        parent_rotation = data.xmat[parent].reshape(3, 3)
        position = parent_rotation.T @ (data.xpos[body_id] - data.xpos[parent])
        rotation = parent_rotation.T @ data.xmat[body_id].reshape(3, 3)
        quaternion = np.zeros(4)
        mujoco.mju_mat2Quat(quaternion, rotation.reshape(-1))
        body = spec.body(mujoco.mj_id2name(compiled, mujoco.mjtObj.mjOBJ_BODY, body_id))
        if body.frame is not None:  # the pose computed is relative to the parent body itself
            body.set_frame(body.parent.add_frame())
        body.pos = position
        body.quat = quaternion
        body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT


def _add_tool_site(spec: mujoco.MjSpec, description: RobotDescription, tool: str) -> None:
    """A site for the tool frame: on the body of that name, or, for a tool offset, on the
    body or next to the site the offset is given in."""
    frame = description.tool_offset_frame if description.tool_offset is not None else tool
    offset = np.zeros(3) if description.tool_offset is None else np.array(description.tool_offset)
    site = spec.site(frame) if frame else None
    if site is not None:
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, np.array(site.quat, dtype=float))
        position = np.array(site.pos) + rotation.reshape(3, 3) @ offset
        site.parent.add_site(name=tool, pos=position, quat=np.array(site.quat))
        return
    body = spec.body(frame) if frame else None
    if body is not None:
        body.add_site(name=tool, pos=offset)
    # else: the plant says that contact and force sensing need a site
