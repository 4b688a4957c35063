"""Video of a run, rendered after it from the logged true states (never on the control loop).

Frame ``k`` shows the run at ``t0 + k / fps`` [s] (joint positions interpolated linearly
between ticks; reference and wrench from the nearest tick), drawn by MuJoCo's offscreen
renderer in the scene of :class:`~roboctl.rendering.scene.RenderScene`, and written as H.264
(``yuv420p``, ``+faststart`` so that browsers play it while loading) by ``imageio`` with its
``imageio-ffmpeg`` package.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Sequence
from pathlib import Path

import mujoco
import numpy as np

from roboctl.models.description import RobotDescription
from roboctl.plants.contact import ContactSurface
from roboctl.rendering._gl import GLContext, select_gl_backend
from roboctl.rendering.scene import OVERLAY_GEOMS, Frame, RenderScene, frame_times, sample_frames
from roboctl.runtime.run_log import RunLog

logger = logging.getLogger(__name__)

#: Largest frame side [pixels] (MuJoCo's offscreen buffer is sized for it).
MAX_SIDE_PX = 1920


class OffscreenRenderer:
    """Renders a :class:`RenderScene` to RGB arrays in its own headless OpenGL context (the
    backend :func:`~roboctl.rendering._gl.select_gl_backend` picks).

    Args:
        scene: What to draw.
        width: Image width [pixels].
        height: Image height [pixels].

    Attributes:
        option: MuJoCo's visualisation options (e.g. ``geomgroup`` hides the added links,
            which are group 1).
    """

    def __init__(self, scene: RenderScene, width: int, height: int) -> None:
        self.backend, factory = select_gl_backend()
        self.scene = scene
        self.width, self.height = width, height
        self._gl: GLContext | None = factory(width, height)
        self._gl.make_current()
        model = scene.model
        self._context: mujoco.MjrContext | None = mujoco.MjrContext(
            model, mujoco.mjtFontScale.mjFONTSCALE_150
        )
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self.mjv_scene = mujoco.MjvScene(model, maxgeom=model.ngeom + OVERLAY_GEOMS + 100)
        self.option = mujoco.MjvOption()
        self._perturb = mujoco.MjvPerturb()
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._pixels = np.empty((height, width, 3), dtype=np.uint8)

    def render(self, frame: Frame | None = None) -> np.ndarray:
        """The scene at ``frame`` (posed already for ``None``) as an (height, width, 3) uint8
        array of RGB values [0-255], top row first; the array is reused by the next call.

        Args:
            frame: The run's state at one time [s]; ``None`` draws the current pose.
        """
        scene = self.scene
        if frame is not None:
            scene.set_state(frame.q)
        if self._gl is None or self._context is None:
            raise RuntimeError("the renderer is closed")
        self._gl.make_current()
        mujoco.mjv_updateScene(
            scene.model, scene.data, self.option, self._perturb, scene.camera,
            mujoco.mjtCatBit.mjCAT_ALL, self.mjv_scene,
        )  # fmt: skip
        scene.add_overlays(self.mjv_scene, frame)
        mujoco.mjr_render(self._rect, self.mjv_scene, self._context)
        mujoco.mjr_readPixels(self._pixels, None, self._rect, self._context)
        flipped: np.ndarray = self._pixels[::-1]
        return flipped

    def close(self) -> None:
        """Free the OpenGL resources (idempotent)."""
        if self._context is not None and self._gl is not None:
            self._gl.make_current()
            self._context.free()
        self._context = None
        if self._gl is not None:
            self._gl.free()
        self._gl = None

    def __enter__(self) -> OffscreenRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def check_size(width: int, height: int, fps: float) -> None:
    """Reject a frame size H.264 (4:2:0) cannot take, or a frame rate that is not positive.

    Args:
        width: Frame width [pixels].
        height: Frame height [pixels].
        fps: Frame rate [frames/s].

    Raises:
        ValueError: With the sizes that would work.
    """
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 16:
            raise ValueError(f"video {name} must be an integer of at least 16 px, got {value!r}")
        if value % 2 or value > MAX_SIDE_PX:
            raise ValueError(
                f"video {name} must be even and at most {MAX_SIDE_PX} px (H.264 4:2:0), got "
                f"{value}; try {min(value + value % 2, MAX_SIDE_PX)}"
            )
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not 0 < fps <= 240:
        raise ValueError(f"fps must be a frame rate in (0, 240] frames/s, got {fps!r}")


def render_frames(
    log: RunLog,
    description: RobotDescription,
    *,
    fps: float = 30.0,
    width: int = 640,
    height: int = 480,
    environment: Sequence[ContactSurface] = (),
) -> Iterator[np.ndarray]:
    """The video's frames as (height, width, 3) uint8 arrays (each a fresh copy), in order.

    Args:
        log: The run (its true joint positions, reference and wrench).
        description: The robot it ran on.
        fps: Frame rate [frames/s].
        width: Frame width [pixels], even.
        height: Frame height [pixels], even.
        environment: Contact surfaces to draw.
    """
    check_size(width, height, fps)
    scene = RenderScene(description, log, environment=environment)
    frames = sample_frames(log, frame_times(log, fps))
    with OffscreenRenderer(scene, width, height) as renderer:
        for frame in frames:
            yield renderer.render(frame).copy()


def render_video(
    log: RunLog,
    description: RobotDescription,
    path: str | Path,
    *,
    fps: float = 30.0,
    width: int = 640,
    height: int = 480,
    environment: Sequence[ContactSurface] = (),
) -> Path:
    """Render a run to an H.264 MP4 from its logged states (see the module docstring).

    Args:
        log: The run (its true joint positions, reference and wrench).
        description: The robot it ran on.
        path: Where to write the video (``.mp4``); its folder is created.
        fps: Frame rate [frames/s]; the video has ``round(duration · fps)`` frames.
        width: Frame width [pixels], even, at most 1920.
        height: Frame height [pixels], even, at most 1920.
        environment: Contact surfaces to draw (the run's ``ContactSurface`` objects).

    Returns:
        The path written.

    Raises:
        RenderingUnavailable: When no headless OpenGL works (the message names the apt
            packages).
        SceneError: When the log's joints are not the robot's.
        ValueError: For an odd or out-of-range size or frame rate.
    """
    import imageio.v2 as imageio  # imported here: only videos need it

    check_size(width, height, fps)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    frames = render_frames(
        log, description, fps=fps, width=width, height=height, environment=environment
    )
    writer = imageio.get_writer(
        str(out), format="FFMPEG", mode="I", fps=float(fps), codec="libx264",
        pixelformat="yuv420p", macro_block_size=2, quality=None,
        output_params=["-crf", "23", "-preset", "veryfast", "-movflags", "+faststart"],
    )  # fmt: skip
    count = 0
    try:
        for image in frames:
            writer.append_data(image)
            count += 1
    finally:
        writer.close()
    logger.info("wrote %s: %d frames, %dx%d at %g fps", out, count, width, height, fps)
    return out
