"""The scene a run is drawn in: a render-only MuJoCo model of the robot, a framing camera, and
the reference and contact force drawn as extra geoms each frame.

The render model is compiled from :func:`roboctl.plants.mujoco_model.mujoco_spec` (a fresh
MjSpec, so the plant is untouched) with what the plant does without:

- **Visual geometry.** A body without geoms of its own gets capsules from its origin to each
  child body's origin and to each of its sites, and a sphere at its origin (the joint) — the
  world body too, which draws the base's column up to the first joint; the
  radius is :data:`LINK_RADIUS_SHARE` of the arm's reach. A body with geoms keeps them. The
  added geoms never collide (render-only).
- No shadows and no multisampling (the cost on a software renderer; see ``_decorate``).
- A floor (checker plane at the base's height, or below the lowest point the arm reaches), a
  sky gradient, a headlight and two directional lights.
- A fixed camera (an ``MjvCamera``) aimed at the centre of the bounding box of every link
  origin over the logged motion, far enough back for the box to fill ~80 % of the view.

The overlays, added to the renderer's scene after ``mjv_updateScene`` (not bodies):

- the **target tool frame**: a sphere and three axes (x red, y green, z blue) at
  ``task_position_ref`` with ``task_rotation_ref`` (task-space runs only);
- the **reference path**: a polyline through the tool positions of the reference — the
  logged ``task_position_ref``, or for joint runs the tool site's position at ``q_ref`` —
  bright up to the frame's time, faint after it;
- **contact surfaces** (:class:`~roboctl.plants.contact.ContactSurface`): a translucent
  square patch of the plane;
- the **contact force** on the tool (``RunLog.wrench``, linear part) as an arrow from the
  tool, :data:`FORCE_ARROW_M_PER_N` metres per newton (shortened for the whole video so that
  the largest force spans at most half the reach); forces under :data:`FORCE_ARROW_MIN_N` are
  not drawn.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from roboctl.errors import RoboctlError
from roboctl.models.description import RobotDescription
from roboctl.plants.contact import ContactSurface
from roboctl.plants.mujoco_model import mujoco_spec
from roboctl.runtime.run_log import RunLog
from roboctl.types import FloatArray

#: Capsule radius of an added link, as a share of the arm's reach [-].
LINK_RADIUS_SHARE = 0.035
#: Contact-force arrow length per newton [m/N] (1 cm per N: 20 N draws 20 cm).
FORCE_ARROW_M_PER_N = 0.01
#: Smallest contact force drawn [N].
FORCE_ARROW_MIN_N = 0.1
#: Most segments of the drawn reference path.
PATH_SEGMENTS = 120
#: Width of the reference path's line [pixels].
PATH_WIDTH_PX = 3.0
#: Extra geoms the overlays may add per frame (path, target frame, surfaces, arrow).
OVERLAY_GEOMS = PATH_SEGMENTS + 32
#: Vertical field of view of the camera [deg] (MuJoCo's default).
FOVY_DEG = 45.0

_LINK_RGBA = (np.array([0.93, 0.93, 0.95, 1.0]), np.array([0.95, 0.55, 0.15, 1.0]))
_JOINT_RGBA = np.array([0.25, 0.27, 0.32, 1.0])
_AXIS_RGBA = (
    np.array([0.9, 0.1, 0.1, 1.0], np.float32),
    np.array([0.1, 0.8, 0.1, 1.0], np.float32),
    np.array([0.1, 0.3, 0.95, 1.0], np.float32),
)
_TARGET_RGBA = np.array([0.1, 0.85, 0.3, 0.6], np.float32)
_PATH_BEHIND_RGBA = np.array([0.1, 0.6, 1.0, 1.0], np.float32)
_PATH_AHEAD_RGBA = np.array([0.1, 0.6, 1.0, 0.35], np.float32)
_SURFACE_RGBA = np.array([0.3, 0.5, 0.9, 0.35], np.float32)
_FORCE_RGBA = np.array([0.95, 0.1, 0.6, 1.0], np.float32)


class SceneError(RoboctlError, ValueError):
    """A log that cannot be drawn with this robot (joints or sizes that do not match)."""


@dataclass(frozen=True)
class Frame:
    """What one video frame shows, sampled from a run log.

    Attributes:
        t: Time of the frame [s].
        q: True joint positions [rad], interpolated between the logged ticks.
        index: The logged tick nearest to ``t`` (for the reference and the wrench).
    """

    t: float
    q: FloatArray
    index: int


def frame_times(log: RunLog, fps: float) -> FloatArray:
    """Frame ``k`` at ``t0 + k / fps`` [s], covering the run: ``round(duration · fps)`` frames,
    where the duration is the span of the ticks plus one control period (a 2 s run at 1 kHz
    logs ticks 0…1.999 s and gives 60 frames at 30 fps).

    Args:
        log: The run.
        fps: Frame rate [frames/s].
    """
    t = np.asarray(log.t, dtype=float)
    if t.size == 0:
        raise SceneError("the run log has no ticks; there is nothing to render")
    period = float(np.median(np.diff(t))) if t.size > 1 else 1.0 / fps
    duration = float(t[-1] - t[0]) + period
    count = max(1, round(duration * fps + 1e-9))
    times: FloatArray = t[0] + np.arange(count) / fps
    return times


def sample_frames(log: RunLog, times: FloatArray) -> list[Frame]:
    """The log's true joint positions at ``times`` [s] (linear interpolation, held at the
    ends), each with the nearest logged tick."""
    t = np.asarray(log.t, dtype=float)
    q = np.asarray(log.q, dtype=float)
    columns = [np.interp(times, t, q[:, j]) for j in range(q.shape[1])]
    qs = np.stack(columns, axis=1) if columns else np.zeros((times.size, 0))
    nearest = np.clip(np.searchsorted(t, times, side="left"), 0, t.size - 1)
    earlier = np.clip(nearest - 1, 0, t.size - 1)
    closer = np.abs(t[earlier] - times) < np.abs(t[nearest] - times)
    nearest = np.where(closer, earlier, nearest)
    return [
        Frame(float(tk), qs[k], int(nearest[k])) for k, tk in enumerate(np.asarray(times, float))
    ]


class RenderScene:
    """A robot's render-only model, its framing camera and the run's overlays.

    Args:
        description: The robot.
        log: The run to draw (reference, path, wrench, framing); ``None`` draws the robot
            alone, framed at ``q_frame``.
        environment: Contact surfaces to draw.
        q_frame: Joint positions [rad], (M, n), to frame when there is no log (e.g. the
            start posture of a live run).

    Attributes:
        model: The render model (never stepped).
        data: Its data; :meth:`set_state` poses it.
        camera: The fixed camera framing the arm and its workspace.
        reach: Largest distance of a link origin from the base over the motion [m].
    """

    def __init__(
        self,
        description: RobotDescription,
        log: RunLog | None = None,
        *,
        environment: Sequence[ContactSurface] = (),
        q_frame: FloatArray | None = None,
    ) -> None:
        robot = description.build_model()
        self.joint_names = tuple(robot.joint_names)
        self.tool_frame = str(robot.tool_frame)
        self.environment = tuple(environment)
        self.log = log
        plain = mujoco_spec(description).compile()
        self._qpos_index = _qpos_index(plain, self.joint_names, description.name)
        if log is not None and log.q.shape[1] != len(self.joint_names):
            raise SceneError(
                f"the log has {log.q.shape[1]} joints but {description.name!r} has "
                f"{len(self.joint_names)} ({', '.join(self.joint_names)}); render it with the "
                "robot it was run on"
            )
        motion = log.q if log is not None else q_frame
        if motion is None:
            motion = np.zeros((1, len(self.joint_names)))
        motion = np.atleast_2d(np.asarray(motion, dtype=float))
        stride = max(1, motion.shape[0] // 200)
        samples = motion[::stride]
        points = _origins(plain, self._qpos_index, samples)
        base = np.array(plain.body_pos[1] if plain.nbody > 1 else np.zeros(3), dtype=float)
        self.reach = max(float(np.max(np.linalg.norm(points - base, axis=1))), 0.05)
        self.radius = LINK_RADIUS_SHARE * self.reach
        spec = mujoco_spec(description)
        floor_z = min(0.0, float(points[:, 2].min()) - self.radius)
        _decorate(spec, plain, self.radius, self.reach, floor_z)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self._tool_site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, self.tool_frame)
        self.path = self._reference_path(samples if log is None else None)
        lo, hi = points.min(axis=0), points.max(axis=0)
        if self.path.size:
            lo = np.minimum(lo, self.path.min(axis=0))
            hi = np.maximum(hi, self.path.max(axis=0))
        self.camera = framing_camera(lo - self.radius, hi + self.radius)
        self._force_scale = self._arrow_scale()

    # ------------------------------------------------------------------------- posing

    def set_state(self, q: FloatArray) -> None:
        """Pose the render model at joint positions ``q`` [rad] (kinematics only)."""
        self.data.qpos[self._qpos_index] = q
        mujoco.mj_kinematics(self.model, self.data)

    def tool_position(self) -> FloatArray:
        """World position [m] of the tool site in the current pose (the last body's origin
        when the model has no tool site)."""
        if self._tool_site >= 0:
            return np.array(self.data.site_xpos[self._tool_site])
        return np.array(self.data.xpos[-1])

    # ------------------------------------------------------------------------- overlays

    def add_overlays(self, scene: mujoco.MjvScene, frame: Frame | None) -> None:
        """Append the reference, surfaces and force arrow for ``frame`` to ``scene``'s geoms
        (after ``mjv_updateScene``; the pose must be the frame's, see :meth:`set_state`)."""
        for surface in self.environment:
            self._surface(scene, surface)
        t = math.inf if frame is None else frame.t
        self._path(scene, t)
        log = self.log
        if log is None or frame is None:
            return
        k = frame.index
        position = np.asarray(log.task_position_ref[k], dtype=float)
        if np.all(np.isfinite(position)):
            rotation = np.asarray(log.task_rotation_ref[k], dtype=float).reshape(3, 3)
            self._target(scene, position, rotation)
        force = np.asarray(log.wrench[k, :3], dtype=float)
        magnitude = float(np.linalg.norm(force))
        if np.isfinite(magnitude) and magnitude >= FORCE_ARROW_MIN_N:
            start = self.tool_position()
            end = start + force * self._force_scale
            _connector(
                scene, mujoco.mjtGeom.mjGEOM_ARROW, 0.7 * self.radius, start, end, _FORCE_RGBA
            )

    def _target(self, scene: mujoco.MjvScene, position: FloatArray, rotation: FloatArray) -> None:
        size = 0.6 * self.radius
        _geom(scene, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([size, size, size]), position,
              np.eye(3), _TARGET_RGBA)  # fmt: skip
        length = 4.0 * self.radius
        for axis in range(3):
            end = position + length * rotation[:, axis]
            _connector(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.12 * self.radius, position, end,
                       _AXIS_RGBA[axis])  # fmt: skip

    def _path(self, scene: mujoco.MjvScene, t: float) -> None:
        path, times = self.path, self._path_times
        for i in range(len(path) - 1):
            rgba = _PATH_BEHIND_RGBA if times[i + 1] <= t else _PATH_AHEAD_RGBA
            # Lines [pixels], not capsules: 120 capsules cost ~14 ms a frame in software GL.
            _connector(scene, mujoco.mjtGeom.mjGEOM_LINE, PATH_WIDTH_PX, path[i], path[i + 1], rgba)

    def _surface(self, scene: mujoco.MjvScene, surface: ContactSurface) -> None:
        normal = np.asarray(surface.normal, dtype=float)
        normal = normal / np.linalg.norm(normal)
        centre = np.asarray(self.camera.lookat, dtype=float)
        point = np.asarray(surface.point, dtype=float)
        on_plane = centre - float(np.dot(centre - point, normal)) * normal
        half = 0.6 * self.reach
        _geom(scene, mujoco.mjtGeom.mjGEOM_BOX, np.array([half, half, 0.002]), on_plane,
              _frame_with_z(normal), _SURFACE_RGBA)  # fmt: skip

    # ------------------------------------------------------------------------- internals

    def _reference_path(self, q_samples: FloatArray | None) -> FloatArray:
        """Tool positions [m] along the reference, at most PATH_SEGMENTS + 1 of them."""
        log = self.log
        self._path_times: FloatArray = np.zeros(0)
        if log is None:
            return np.zeros((0, 3))
        count = log.steps
        picks = np.unique(np.linspace(0, count - 1, min(count, PATH_SEGMENTS + 1)).astype(int))
        self._path_times = np.asarray(log.t, dtype=float)[picks]
        positions: FloatArray = np.asarray(log.task_position_ref, dtype=float)[picks]
        if np.all(np.isfinite(positions)):
            return positions
        q_ref = np.asarray(log.q_ref, dtype=float)[picks]
        if not np.all(np.isfinite(q_ref)):
            self._path_times = np.zeros(0)
            return np.zeros((0, 3))
        points = []
        for q in q_ref:
            self.set_state(q)
            points.append(self.tool_position())
        return np.array(points)

    def _arrow_scale(self) -> float:
        """Metres per newton of the force arrow for this video (see the module docstring)."""
        if self.log is None:
            return FORCE_ARROW_M_PER_N
        forces = np.linalg.norm(np.asarray(self.log.wrench, dtype=float)[:, :3], axis=1)
        finite = forces[np.isfinite(forces)]
        largest = float(finite.max()) if finite.size else 0.0
        if largest * FORCE_ARROW_M_PER_N > 0.5 * self.reach:
            return 0.5 * self.reach / largest
        return FORCE_ARROW_M_PER_N


def framing_camera(lo: FloatArray, hi: FloatArray) -> mujoco.MjvCamera:
    """A free camera looking at the box ``[lo, hi]`` [m] from the front-right, above, far
    enough for the box's bounding sphere to fill ~80 % of the vertical field of view."""
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    centre = 0.5 * (np.asarray(lo) + np.asarray(hi))
    radius = max(0.5 * float(np.linalg.norm(np.asarray(hi) - np.asarray(lo))), 0.05)
    camera.lookat[:] = centre
    camera.distance = radius / math.sin(math.radians(0.8 * FOVY_DEG / 2.0))
    camera.azimuth = 135.0
    camera.elevation = -25.0
    return camera


def _qpos_index(model: mujoco.MjModel, joint_names: Sequence[str], robot: str) -> np.ndarray:
    names = [model.joint(i).name for i in range(model.njnt)]
    index = []
    for name in joint_names:
        if name not in names:
            raise SceneError(
                f"{robot!r}: joint {name!r} is not in its MuJoCo model (joints: "
                f"{', '.join(names)}); the robot file and its model disagree"
            )
        index.append(int(model.jnt_qposadr[names.index(name)]))
    return np.array(index, dtype=int)


def _origins(model: mujoco.MjModel, qpos_index: np.ndarray, samples: FloatArray) -> FloatArray:
    """The world origin, every body origin and site [m] at each sample posture, stacked."""
    data = mujoco.MjData(model)
    points = []
    for q in samples:
        data.qpos[qpos_index] = q
        mujoco.mj_kinematics(model, data)
        points.append(np.array(data.xpos))  # the world origin too: the base stands there
        if model.nsite:
            points.append(np.array(data.site_xpos))
    return np.concatenate(points) if points else np.zeros((1, 3))


def _decorate(
    spec: mujoco.MjSpec, plain: mujoco.MjModel, radius: float, reach: float, floor_z: float
) -> None:
    """Add the visual geometry, floor, sky and lights to ``spec`` (see the module docstring)."""
    spec.visual.global_.offwidth = max(int(spec.visual.global_.offwidth), 1920)
    spec.visual.global_.offheight = max(int(spec.visual.global_.offheight), 1080)
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    spec.visual.headlight.specular = [0.1, 0.1, 0.1]
    spec.visual.map.znear = 0.01
    # No multisampling and no shadows: with Mesa's software EGL they cost 3x and 1.7x per
    # frame (640x480, 2-core VM: ~30 ms without either, ~150 ms with both; measured with the
    # scene of benchmarks/bench_rendering.py before the path became lines).
    spec.visual.quality.offsamples = 0
    spec.stat.extent = 2.0 * reach
    spec.add_texture(
        name="roboctl_sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.75, 0.82, 0.9], rgb2=[0.2, 0.25, 0.3],
        width=256, height=256,
    )  # fmt: skip
    spec.add_texture(
        name="roboctl_grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.82, 0.83, 0.85],
        rgb2=[0.68, 0.7, 0.73], width=64, height=64,
    )  # fmt: skip
    floor = spec.add_material(name="roboctl_floor", texrepeat=[8, 8], reflectance=0.05)
    floor.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "roboctl_grid"
    links = [
        spec.add_material(name=f"roboctl_link{i}", rgba=rgba, specular=0.4, shininess=0.4)
        for i, rgba in enumerate(_LINK_RGBA)
    ]
    spec.add_material(name="roboctl_joint", rgba=_JOINT_RGBA, specular=0.3)
    del links
    world = spec.worldbody
    size = 3.0 * reach
    world.add_geom(
        name="roboctl_floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[size, size, 0.05],
        pos=[0.0, 0.0, floor_z], material="roboctl_floor", contype=0, conaffinity=0,
    )  # fmt: skip
    world.add_light(
        name="roboctl_key", pos=[reach, -reach, 3.0 * reach], dir=[-1.0, 1.0, -3.0],
        diffuse=[0.6, 0.6, 0.6], castshadow=False,
    )  # fmt: skip
    world.add_light(
        name="roboctl_fill", pos=[-reach, reach, 2.0 * reach], dir=[1.0, -1.0, -2.0],
        diffuse=[0.3, 0.3, 0.3], castshadow=False,
    )  # fmt: skip
    owned = np.bincount(plain.geom_bodyid, minlength=plain.nbody) if plain.ngeom else None
    for b in range(plain.nbody):  # the world body too: the base's column to the first joint
        if owned is not None and owned[b] > 0:
            continue  # the file's own geometry
        body = spec.worldbody if b == 0 else spec.body(plain.body(b).name)
        ends = [np.array(plain.body_pos[c]) for c in range(1, plain.nbody)
                if plain.body_parentid[c] == b]  # fmt: skip
        if b > 0:
            ends += [
                np.array(plain.site_pos[s]) for s in range(plain.nsite) if plain.site_bodyid[s] == b
            ]
        material = f"roboctl_link{b % 2}"
        for end in ends:
            if float(np.linalg.norm(end)) < 1e-6:
                continue
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0.0, 0.0, 0.0, *end],
                size=[radius, 0.0, 0.0], material=material, contype=0, conaffinity=0,
                group=1, mass=0.0,
            )  # fmt: skip
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1.25 * radius, 0.0, 0.0],
            material="roboctl_joint", contype=0, conaffinity=0, group=1, mass=0.0,
        )  # fmt: skip


def _frame_with_z(z: FloatArray) -> FloatArray:
    """A rotation whose z column is the unit vector ``z``."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def _next_geom(scene: mujoco.MjvScene) -> mujoco.MjvGeom | None:
    if scene.ngeom >= scene.maxgeom:
        return None  # the scene is full: drop the overlay rather than fail the frame
    geom = scene.geoms[scene.ngeom]
    scene.ngeom += 1
    return geom


def _geom(
    scene: mujoco.MjvScene,
    kind: mujoco.mjtGeom,
    size: FloatArray,
    pos: FloatArray,
    mat: FloatArray,
    rgba: np.ndarray,
) -> None:
    geom = _next_geom(scene)
    if geom is not None:
        mujoco.mjv_initGeom(geom, kind, size, np.asarray(pos, float),
                            np.asarray(mat, float).reshape(9), rgba)  # fmt: skip


def _connector(
    scene: mujoco.MjvScene,
    kind: mujoco.mjtGeom,
    width: float,
    start: FloatArray,
    end: FloatArray,
    rgba: np.ndarray,
) -> None:
    if float(np.linalg.norm(np.asarray(end) - np.asarray(start))) < 1e-9:
        return
    geom = _next_geom(scene)
    if geom is not None:
        mujoco.mjv_initGeom(geom, kind, np.zeros(3), np.zeros(3), np.eye(3).reshape(9), rgba)
        mujoco.mjv_connector(geom, kind, width, np.asarray(start, float), np.asarray(end, float))
