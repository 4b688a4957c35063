"""Seeing a run: videos rendered headless from the log, and MuJoCo's interactive viewer.

- :func:`render_video` — an H.264 MP4 of a run, rendered after it from the logged true states
  (EGL or OSMesa, chosen automatically: :func:`select_gl_backend`).
- :func:`view_run` — a setup run in real time through the engine, shown in the viewer.
- :func:`replay` — a saved run shown in the viewer, paced in real time.
"""

from typing import TYPE_CHECKING

from roboctl._lazy import lazy_exports

if TYPE_CHECKING:
    from roboctl.rendering._gl import APT_PACKAGES, RenderingUnavailable, select_gl_backend
    from roboctl.rendering.scene import FORCE_ARROW_M_PER_N, RenderScene, SceneError
    from roboctl.rendering.video import OffscreenRenderer, render_frames, render_video
    from roboctl.rendering.viewer import (
        NoDisplay,
        PausableClock,
        has_display,
        replay,
        setup_environment,
        view_run,
    )

__all__ = [
    "APT_PACKAGES",
    "FORCE_ARROW_M_PER_N",
    "NoDisplay",
    "OffscreenRenderer",
    "PausableClock",
    "RenderScene",
    "RenderingUnavailable",
    "SceneError",
    "has_display",
    "render_frames",
    "render_video",
    "replay",
    "select_gl_backend",
    "setup_environment",
    "view_run",
]

lazy_exports(__name__, __file__)
