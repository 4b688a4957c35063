"""The viewer path without a GUI: the "no display" message, and the real-time pacing of a live
run (through the engine) and of a replay, on a fake clock that only moves when read or slept
on — so the checks are exact and hold on a loaded machine."""

from __future__ import annotations

from collections.abc import Callable
from contextlib import nullcontext
from typing import Any

import numpy as np
import pytest

from roboctl.experiments.scenario import Scenario, run_scenario
from roboctl.experiments.setup import build_setup
from roboctl.rendering import NoDisplay, PausableClock, replay, setup_environment, view_run
from roboctl.rendering.viewer import KEY_SPACE
from roboctl.runtime.pacing import PacingStrategy, RealTimeOptions

DISPLAY = {"DISPLAY": ":0"}
#: The fake clock advances this much at every reading [ns]: far below the 1 ms control period,
#: so that a tick's own work (a few dozen readings) never makes it late.
CLOCK_STEP_NS = 5_000


class FakeClock:
    """Monotonic [ns]: each reading advances it by CLOCK_STEP_NS; ``sleep`` advances it."""

    def __init__(self) -> None:
        self.now = 0

    def __call__(self) -> int:
        self.now += CLOCK_STEP_NS
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += round(seconds * 1e9)


class FakeViewer:
    """Stands in for ``mujoco.viewer.launch_passive``'s handle; records each sync's time."""

    def __init__(self, clock: FakeClock, on_sync: Callable[[FakeViewer], None] | None = None):
        self.clock = clock
        self.syncs: list[int] = []
        self.user_scn = None
        self.cam = type("Cam", (), {"lookat": np.zeros(3)})()
        self.key_callback: Callable[[int], None] | None = None
        self.on_sync = on_sync
        self.closed = False

    def launch(self, model: Any, data: Any, *, key_callback: Callable[[int], None]) -> FakeViewer:
        self.key_callback = key_callback
        return self

    def is_running(self) -> bool:
        return not self.closed

    def lock(self) -> Any:
        return nullcontext()

    def sync(self) -> None:
        self.syncs.append(self.clock.now)
        if self.on_sync is not None:
            self.on_sync(self)

    def close(self) -> None:
        self.closed = True


def _scenario(duration: float) -> Scenario:
    return Scenario().with_overrides({"duration": duration})


@pytest.mark.parametrize("environ", [{}, {"DISPLAY": ""}, {"WAYLAND_DISPLAY": ""}])
def test_no_display_says_so_and_suggests_a_video(environ: dict[str, str]) -> None:
    scenario = _scenario(1.0)
    setup = build_setup(scenario)
    with pytest.raises(NoDisplay) as info:
        view_run(setup, scenario.robot.description(), environ=environ)
    message = str(info.value)
    assert "\n" not in message
    assert "no display" in message
    assert "--video out.mp4" in message
    log = run_scenario(scenario).log
    with pytest.raises(NoDisplay, match=r"no display.*--video out\.mp4"):
        replay(log, scenario.robot.description(), environ=environ)


def test_a_viewer_that_cannot_open_says_so() -> None:
    scenario = _scenario(1.0)

    def failing(*args: Any, **kwargs: Any) -> Any:
        raise RuntimeError("GLFW: failed to open display :0")

    with pytest.raises(NoDisplay, match=r"could not open \(GLFW: failed.*--video out\.mp4"):
        view_run(
            build_setup(scenario), scenario.robot.description(), environ=DISPLAY, launch=failing
        )


def test_live_run_is_paced_in_real_time_by_the_engine_and_pauses() -> None:
    scenario = _scenario(1.0)
    setup = build_setup(scenario)
    clock = FakeClock()
    pause_at, idles = 10, []

    def on_sync(viewer: FakeViewer) -> None:
        if len(viewer.syncs) == pause_at:
            assert viewer.key_callback is not None
            viewer.key_callback(KEY_SPACE)  # pause

    def idle(seconds: float) -> None:
        idles.append(seconds)
        clock.sleep(0.25)
        if len(idles) == 4:
            assert viewer.key_callback is not None
            viewer.key_callback(KEY_SPACE)  # resume after 1 s of (fake) wall time

    viewer = FakeViewer(clock, on_sync)
    result = view_run(
        setup,
        scenario.robot.description(),
        real_time=RealTimeOptions(pacing=PacingStrategy.BUSY_WAIT, pause_gc=False),
        frame_rate_hz=50.0,  # a sync every 20 ticks of 1 ms
        keep_open=False,
        launch=viewer.launch,
        environ=DISPLAY,
        clock_ns=clock,
        idle=idle,
    )
    assert result.log is not None
    assert result.log.steps == 1000
    syncs = np.array(viewer.syncs) * 1e-9
    assert len(syncs) == 50
    gaps = np.diff(syncs)
    paused = gaps[pause_at - 1]
    # Each chunk of 20 ticks takes 20 ms of wall time: the engine waits for every deadline, and
    # a tick's work (a few dozen clock readings of 5 µs) finishes well before the next one.
    running = np.delete(gaps, pause_at - 1)
    assert np.allclose(running, 0.020, atol=0.5e-3)
    # The pause lasted 1 s, and the engine's clock did not count it: no tick was late.
    assert paused == pytest.approx(1.0 + 0.020, abs=1e-3)
    overall = result.timing.overall
    assert overall.deadline_misses == 0
    assert overall.overruns == 0
    assert result.timing.wall_time_s == pytest.approx(1.0, abs=2e-3)
    assert viewer.closed


def test_replay_shows_each_frame_at_its_time_at_any_speed() -> None:
    log = run_scenario(_scenario(1.0)).log
    description = _scenario(1.0).robot.description()
    for speed in (1.0, 2.0):
        clock = FakeClock()
        viewer = FakeViewer(clock)
        shown = replay(
            log,
            description,
            speed=speed,
            frame_rate_hz=20.0,
            keep_open=False,
            launch=viewer.launch,
            environ=DISPLAY,
            clock_ns=clock,
            sleep=clock.sleep,
        )
        assert shown == 20
        elapsed = (np.array(viewer.syncs) - viewer.syncs[0]) * 1e-9
        # frame k at k / 20 s of the run, shown k / (20 · speed) s after the first
        expected = np.arange(20) / 20.0 / speed
        assert np.allclose(elapsed, expected, atol=0.2e-3)


def test_replay_pauses_on_the_space_bar() -> None:
    log = run_scenario(_scenario(1.0)).log
    clock = FakeClock()

    def on_sync(viewer: FakeViewer) -> None:
        if len(viewer.syncs) == 3:
            assert viewer.key_callback is not None
            viewer.key_callback(KEY_SPACE)

    sleeps: list[float] = []

    def sleep(seconds: float) -> None:
        sleeps.append(seconds)
        clock.sleep(seconds)
        if viewer.key_callback is not None and len(sleeps) == 30:
            viewer.key_callback(KEY_SPACE)

    viewer = FakeViewer(clock, on_sync)
    shown = replay(
        log,
        _scenario(1.0).robot.description(),
        frame_rate_hz=20.0,
        keep_open=False,
        launch=viewer.launch,
        environ=DISPLAY,
        clock_ns=clock,
        sleep=sleep,
    )
    assert shown == 20
    gaps = np.diff(np.array(viewer.syncs)) * 1e-9
    assert gaps[2] > 0.5  # held while paused (30 sleeps of 1/20 s, less the frame's own)
    assert np.allclose(np.delete(gaps, 2), 0.05, atol=0.2e-3)  # and on time around it


def test_pausable_clock_stands_still_while_paused() -> None:
    clock = FakeClock()
    pausable = PausableClock(clock)
    a = pausable()
    pausable.toggle()
    clock.sleep(3.0)
    b = pausable()
    pausable.toggle()
    clock.sleep(1.0)
    c = pausable()
    assert pausable.paused is False
    assert b - a < 2 * CLOCK_STEP_NS
    assert (c - b) * 1e-9 == pytest.approx(1.0, abs=1e-4)


def test_setup_environment_is_the_press_tasks_table() -> None:
    press = Scenario().with_overrides(
        {"controller.name": "hybrid", "reference.task": "press", "duration": 2.0}
    )
    (surface,) = setup_environment(build_setup(press))
    assert np.allclose(surface.normal, [0.0, 0.0, 1.0])
    assert setup_environment(build_setup(_scenario(1.0))) == ()
