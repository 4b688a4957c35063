"""MuJoCo's interactive viewer (passive mode) for a live run or a saved one.

- :func:`view_run` runs a setup through the engine in **real time** (the engine's own pacing,
  :class:`~roboctl.runtime.pacing.RealTimeOptions`) and shows the plant's true state after
  every chunk of ticks (one chunk per viewer frame).
- :func:`replay` shows a saved :class:`~roboctl.runtime.run_log.RunLog`, one frame per
  ``1 / frame_rate_hz`` seconds of the run, paced by a :class:`~roboctl.runtime.pacing.Pacer`
  on an injectable clock, ``speed`` times real time.

Both pause with the space bar: the pacing clock (a :class:`PausableClock`, the engine's
``clock_ns``) stops while paused, so the run resumes on time instead of finding every
deadline missed. Without a display (neither ``$DISPLAY`` nor ``$WAYLAND_DISPLAY`` set, or the
viewer cannot open) both raise :class:`NoDisplay`, whose one-line message suggests a video.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import numpy as np

from roboctl.errors import RoboctlError
from roboctl.experiments.setup import Setup
from roboctl.models.description import RobotDescription
from roboctl.plants.contact import ContactSurface
from roboctl.plants.mujoco_plant import MujocoPlant
from roboctl.plants.plant import SimulatedPlant
from roboctl.rendering.scene import Frame, RenderScene, frame_times, sample_frames
from roboctl.runtime.executor import EngineRun, ExecutorResult, MultiRateExecutor
from roboctl.runtime.pacing import Pacer, PacingStrategy, RealTimeOptions, real_time_process
from roboctl.runtime.run_log import RunLog

#: GLFW's key code of the space bar (pause / resume).
KEY_SPACE = 32

#: Real-time settings of a viewed run: sleep-then-spin pacing, so the viewer's own thread
#: keeps a core (a busy wait would starve it).
VIEWER_REAL_TIME = RealTimeOptions(pacing=PacingStrategy.HYBRID, pause_gc=False)


class NoDisplay(RoboctlError, RuntimeError):
    """The interactive viewer cannot open: there is no display."""


class ViewerHandle(Protocol):
    """What ``mujoco.viewer.launch_passive`` returns (and what a test fakes)."""

    user_scn: Any
    cam: Any

    def is_running(self) -> bool:
        """Whether the viewer window is still open."""
        ...

    def sync(self) -> None:
        """Show the current state of the model's data (and ``user_scn``)."""
        ...

    def lock(self) -> Any:
        """A context manager holding the viewer's lock while the data is changed."""
        ...

    def close(self) -> None:
        """Close the viewer window."""
        ...


Launcher = Callable[..., ViewerHandle]


class PausableClock:
    """A monotonic clock [ns] that stands still while paused.

    Args:
        clock_ns: The underlying monotonic clock [ns] (``time.perf_counter_ns``).
    """

    def __init__(self, clock_ns: Callable[[], int] = time.perf_counter_ns) -> None:
        self._clock = clock_ns
        self._offset = 0
        self._paused_at: int | None = None

    def __call__(self) -> int:
        """The underlying clock's reading [ns] less the time spent paused."""
        now = self._clock() if self._paused_at is None else self._paused_at
        return now - self._offset

    @property
    def paused(self) -> bool:
        """Whether the clock stands still."""
        return self._paused_at is not None

    def toggle(self) -> None:
        """Pause a running clock, or resume a paused one."""
        if self._paused_at is None:
            self._paused_at = self._clock()
        else:
            self._offset += self._clock() - self._paused_at
            self._paused_at = None


def setup_environment(setup: Setup) -> tuple[ContactSurface, ...]:
    """The contact surfaces of a setup's plant (none unless it is a MuJoCo plant with some):
    what ``render_video(..., environment=...)`` should draw for a run of it."""
    plant = setup.plant
    return tuple(plant.environment) if isinstance(plant, MujocoPlant) else ()


def has_display(environ: Mapping[str, str] | None = None) -> bool:
    """Whether ``$DISPLAY`` or ``$WAYLAND_DISPLAY`` is set (in ``environ``, ``os.environ`` by
    default)."""
    env = os.environ if environ is None else environ
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def open_viewer(
    scene: RenderScene,
    clock: PausableClock,
    *,
    launch: Launcher | None = None,
    environ: Mapping[str, str] | None = None,
) -> ViewerHandle:
    """Open the passive viewer on ``scene``'s model, the space bar toggling ``clock``.

    Raises:
        NoDisplay: Without a display, or when the viewer cannot open on it.
    """
    if not has_display(environ):
        raise NoDisplay(
            "no display for the interactive viewer ($DISPLAY and $WAYLAND_DISPLAY are unset); "
            "render the run to a video instead: --video out.mp4"
        )
    if launch is None:
        import mujoco.viewer

        launch = mujoco.viewer.launch_passive

    def on_key(key: int) -> None:
        if key == KEY_SPACE:
            clock.toggle()

    try:
        handle = launch(scene.model, scene.data, key_callback=on_key)
    except Exception as e:  # GLFW reports a missing display in several ways
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise NoDisplay(
            f"the interactive viewer could not open ({first}); render the run to a video "
            "instead: --video out.mp4"
        ) from e
    camera, view = scene.camera, handle.cam
    view.lookat[:] = camera.lookat
    view.distance = camera.distance
    view.azimuth = camera.azimuth
    view.elevation = camera.elevation
    return handle


def _show(handle: ViewerHandle, scene: RenderScene, frame: Frame | None, q: np.ndarray) -> None:
    with handle.lock():
        scene.set_state(q)
        user = handle.user_scn
        if user is not None:
            user.ngeom = 0
            scene.add_overlays(user, frame)
    handle.sync()


def view_run(
    setup: Setup,
    description: RobotDescription,
    *,
    environment: Sequence[ContactSurface] | None = None,
    real_time: RealTimeOptions = VIEWER_REAL_TIME,
    frame_rate_hz: float = 60.0,
    keep_open: bool = True,
    launch: Launcher | None = None,
    environ: Mapping[str, str] | None = None,
    clock_ns: Callable[[], int] = time.perf_counter_ns,
    idle: Callable[[float], None] = time.sleep,
) -> ExecutorResult:
    """Run ``setup`` in real time through the engine and show it in the passive viewer.

    Args:
        setup: The run (a law that learns over trials is refused: it runs in simulated time).
        description: The robot it runs (for the render model).
        environment: Contact surfaces to draw; the plant's own by default.
        real_time: The engine's real-time settings (pacing strategy and process settings).
        frame_rate_hz: Viewer updates per second of the run [Hz].
        keep_open: After the run, wait until the user closes the viewer.
        launch: Opens the viewer (``mujoco.viewer.launch_passive``; a test injects a fake).
        environ: Where to look for a display (``os.environ``).
        clock_ns: The monotonic clock [ns] under the pausable pacing clock.
        idle: Sleeps while paused or held open, in seconds (``time.sleep``).

    Returns:
        The engine's result: the run's log (as :meth:`Setup.run` records it) and its timing
        statistics (on the pausable clock: time spent paused is not counted).

    Raises:
        NoDisplay: Without a display (the message suggests ``--video out.mp4``).
        ValueError: For a law that learns over trials, or a non-positive frame rate.
    """
    if setup.learning is not None:
        raise ValueError(
            f"{setup.name!r} learns over repeated trials, which run in simulated time; watch "
            "it with --video out.mp4 instead of --viewer"
        )
    if not frame_rate_hz > 0:
        raise ValueError(f"frame_rate_hz must be positive [Hz], got {frame_rate_hz!r}")
    plant = setup.plant
    surfaces = setup_environment(setup) if environment is None else tuple(environment)
    scene = RenderScene(description, environment=surfaces, q_frame=np.atleast_2d(setup.start))
    clock = PausableClock(clock_ns)
    handle = open_viewer(scene, clock, launch=launch, environ=environ)
    engine = MultiRateExecutor(
        setup.engine.plant, setup.engine.layers, estimator=setup.engine.estimator, clock_ns=clock
    )
    ticks = engine.ticks(setup.duration)
    chunk = max(1, round(engine.base_rate_hz / frame_rate_hz))
    truth = plant.ground_truth if isinstance(plant, SimulatedPlant) else None
    metadata = {"controller_name": setup.name, **setup.metadata}
    try:
        with real_time_process(real_time) as applied:
            run = EngineRun(engine, ticks, setup.start, None, real_time, applied, True)
            while not run.done and handle.is_running():
                if clock.paused:
                    idle(1.0 / frame_rate_hz)
                    continue
                reading = run.advance(min(chunk, ticks - run.tick))
                q = truth().q if truth is not None else reading.q
                _show(handle, scene, None, np.asarray(q, dtype=float))
            result = run.finish(metadata)
        while keep_open and handle.is_running():
            idle(0.05)
    finally:
        handle.close()
    return result


def replay(
    log: RunLog,
    description: RobotDescription,
    *,
    environment: Sequence[ContactSurface] = (),
    speed: float = 1.0,
    frame_rate_hz: float = 60.0,
    keep_open: bool = True,
    launch: Launcher | None = None,
    environ: Mapping[str, str] | None = None,
    clock_ns: Callable[[], int] = time.perf_counter_ns,
    sleep: Callable[[float], None] = time.sleep,
) -> int:
    """Replay a saved run in the passive viewer, ``speed`` times real time, pausable.

    Args:
        log: The run.
        description: The robot it ran on.
        environment: Contact surfaces to draw.
        speed: Playback speed [-] (1 = real time).
        frame_rate_hz: Frames per second of the run shown [Hz].
        keep_open: After the last frame, wait until the user closes the viewer.
        launch: Opens the viewer (``mujoco.viewer.launch_passive``; a test injects a fake).
        environ: Where to look for a display (``os.environ``).
        clock_ns: The monotonic clock [ns] the frames are paced by.
        sleep: Sleeps a number of seconds (``time.sleep``); with ``clock_ns`` it paces.

    Returns:
        The number of frames shown.

    Raises:
        NoDisplay: Without a display (the message suggests ``--video out.mp4``).
        ValueError: For a non-positive speed or frame rate.
    """
    if not speed > 0 or not frame_rate_hz > 0:
        raise ValueError(
            f"speed and frame_rate_hz must be positive, got {speed!r} and {frame_rate_hz!r} Hz"
        )
    scene = RenderScene(description, log, environment=environment)
    frames = sample_frames(log, frame_times(log, frame_rate_hz))
    clock = PausableClock(clock_ns)
    handle = open_viewer(scene, clock, launch=launch, environ=environ)
    pacer = Pacer(PacingStrategy.HYBRID, clock_ns=clock, sleep=sleep)
    shown = 0
    try:
        start = clock()
        t0 = frames[0].t
        for frame in frames:
            while clock.paused and handle.is_running():
                sleep(1.0 / frame_rate_hz)
            if not handle.is_running():
                break
            pacer.wait_until(start + round((frame.t - t0) / speed * 1e9))
            _show(handle, scene, frame, frame.q)
            shown += 1
        while keep_open and handle.is_running():
            sleep(0.05)
    finally:
        handle.close()
    return shown
