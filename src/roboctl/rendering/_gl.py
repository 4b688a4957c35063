"""Headless OpenGL for MuJoCo's renderer: EGL first, then OSMesa, chosen by trying them.

MuJoCo's Python bindings fix their OpenGL backend when ``mujoco`` is first imported (from
``MUJOCO_GL``), and roboctl imports ``mujoco`` long before anything renders; so the renderer
here creates its own context from the backend this module picks, instead of relying on the
one fixed at import:

1. ``MUJOCO_GL`` set by the user (``egl``, ``osmesa``, ``glfw``): that backend and no other —
   if it fails, the error says so and how to change it.
2. Otherwise EGL (GPU or Mesa's software rasteriser, no display needed), then OSMesa; the
   first whose context can be created and made current wins, once per process.

Each backend's Debian/Ubuntu packages are in :data:`APT_PACKAGES`.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable, Mapping
from typing import Protocol

from roboctl.errors import RoboctlError

#: Backends tried, in order, when the user has not set ``MUJOCO_GL``.
HEADLESS_BACKENDS = ("egl", "osmesa")

#: Debian/Ubuntu packages each backend needs (``apt-get install …``).
APT_PACKAGES = {
    "egl": "libegl1 libegl-mesa0 libgl1-mesa-dri",
    "osmesa": "libosmesa6",
    "glfw": "libglfw3 libgl1-mesa-dri (and a display)",
}

_MODULES = {"egl": "mujoco.egl", "osmesa": "mujoco.osmesa", "glfw": "mujoco.glfw"}
_DISABLED = ("disable", "disabled", "off", "false", "0")


class RenderingUnavailable(RoboctlError, RuntimeError):
    """No OpenGL context can be created for offscreen rendering."""


class GLContext(Protocol):
    """What MuJoCo's context classes (``mujoco.egl.GLContext``, …) provide."""

    def make_current(self) -> None: ...

    def free(self) -> None: ...


GLContextFactory = Callable[[int, int], GLContext]

_chosen: tuple[str, GLContextFactory] | None = None


def _import_backend(name: str) -> GLContextFactory:
    factory: GLContextFactory = importlib.import_module(_MODULES[name]).GLContext
    return factory


def select_gl_backend(
    environ: Mapping[str, str] | None = None,
    importer: Callable[[str], GLContextFactory] = _import_backend,
) -> tuple[str, GLContextFactory]:
    """The OpenGL backend the renderer uses, and its context class (see the module docstring).

    Args:
        environ: The environment to read ``MUJOCO_GL`` from (``os.environ`` by default).
        importer: Returns a backend's context class (a test may inject a failing one).

    Returns:
        The backend's name (``"egl"``, ``"osmesa"`` or ``"glfw"``) and its context class,
        called as ``cls(width, height)`` with sizes in pixels.

    Raises:
        RenderingUnavailable: When no backend works: the one-line message names each
            backend's failure and the apt packages that provide them.
    """
    global _chosen
    env = os.environ if environ is None else environ
    requested = env.get("MUJOCO_GL", "").strip().lower()
    cache = environ is None and importer is _import_backend
    if cache and _chosen is not None and (not requested or requested == _chosen[0]):
        return _chosen
    if requested in _DISABLED:
        raise RenderingUnavailable(
            f"MUJOCO_GL={requested} disables MuJoCo's rendering; unset it (EGL or OSMesa is "
            "then chosen automatically) or set MUJOCO_GL=egl"
        )
    if requested and requested not in _MODULES:
        raise RenderingUnavailable(
            f"MUJOCO_GL={requested!r} is not a backend roboctl can render with; set it to one of "
            f"{', '.join(_MODULES)}, or unset it to choose EGL or OSMesa automatically"
        )
    candidates = (requested,) if requested else HEADLESS_BACKENDS
    failures: list[str] = []
    for name in candidates:
        platform = os.environ.get("PYOPENGL_PLATFORM")
        try:
            factory = importer(name)
            context = factory(16, 16)
            context.make_current()
            context.free()
        except Exception as e:  # a missing library shows as many error types
            failures.append(f"{name}: {_first_line(e)}")
            # mujoco.egl/osmesa set PyOpenGL's platform on import; let the next one set its own.
            if platform is None:
                os.environ.pop("PYOPENGL_PLATFORM", None)
            continue
        if cache:
            _chosen = (name, factory)
        return name, factory
    if requested:
        raise RenderingUnavailable(
            f"MUJOCO_GL={requested} cannot render ({'; '.join(failures)}); install "
            f"{APT_PACKAGES[requested]} with apt-get, or unset MUJOCO_GL to try EGL and OSMesa"
        )
    raise RenderingUnavailable(
        f"no headless OpenGL for MuJoCo ({'; '.join(failures)}); install EGL "
        f"(apt-get install {APT_PACKAGES['egl']}) or OSMesa (apt-get install "
        f"{APT_PACKAGES['osmesa']})"
    )


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return (text.splitlines()[0] if text else type(error).__name__)[:200]
