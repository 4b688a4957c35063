"""report.html in a real browser: headless Chromium loads every embedded image and every video,
plays the videos in step, and shows the metrics tables without sideways scrolling.

These tests need Chromium (``apt-get install -y chromium``); without it they FAIL, never skip.
Chromium is run offline-minded (no network services, a throw-away profile) with ``--dump-dom``:
a small probe script, added to a copy of the page, waits for the load event (and for every
video's first frame, or its error), then writes what it found as JSON into ``document.title``.
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from roboctl.experiments.metrics import summarize
from roboctl.experiments.report import write_report
from roboctl.models import load_robot

from .synthetic import synthetic_log
from .test_report import VIDEO_FPS, run_videos

pytestmark = pytest.mark.browser

#: Executables tried in order; ROBOCTL_CHROMIUM overrides.
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
#: Seconds Chromium may take to start, load and dump (it needs ~1 s; CI machines are slow).
CHROMIUM_TIMEOUT_S = 120

PROBE = """<script>
window.addEventListener("load", async () => {
  const videos = Array.from(document.querySelectorAll("video"));
  // A video that has not shown its first frame yet gets until its loadeddata or error event.
  await Promise.all(videos.map((v) => v.readyState >= 2 || v.error ? null : new Promise((done) => {
    v.addEventListener("loadeddata", done, { once: true });
    v.addEventListener("error", done, { once: true });
  })));
  const images = Array.from(document.images);
  const root = document.documentElement;
  const result = {
    images: images.length,
    imagesLoaded: images.filter((i) => i.complete && i.naturalWidth > 0).length,
    videos: videos.map((v) => ({ src: v.getAttribute("src"), readyState: v.readyState,
                                 duration: v.duration, error: v.error ? v.error.code : null })),
    pageOverflow: root.scrollWidth - root.clientWidth,
    tablesOverflowing: Array.from(document.querySelectorAll(".table-wrap"))
      .filter((w) => w.scrollWidth > w.clientWidth).length,
  };
  const seek = document.getElementById("sync-seek");
  const play = document.getElementById("sync-play");
  if (seek && play) {
    seek.value = "900";
    seek.dispatchEvent(new Event("input"));
    result.afterSeek = videos.map((v) => v.currentTime);
    play.click();
    result.playingAfterPlay = videos.map((v) => !v.paused);
    play.click();
    result.pausedAfterPause = videos.map((v) => v.paused);
  }
  document.title = "probe:" + JSON.stringify(result);
});
</script>"""
PROBE_RESULT = re.compile(r"<title>probe:(.*?)</title>", flags=re.S)


def chromium() -> str:
    """The Chromium executable, or a failed test saying how to install it."""
    override = os.environ.get("ROBOCTL_CHROMIUM")
    candidates = [override] if override else list(CHROMIUM_NAMES)
    for name in candidates:
        found = shutil.which(name)
        if found:
            return found
    pytest.fail(
        f"Chromium not found (tried {', '.join(candidates)}); the browser tests need it: "
        "install it with `apt-get install -y chromium` or set ROBOCTL_CHROMIUM to its path"
    )


def probe(page: Path, tmp_path: Path, *, width: int = 1280) -> dict[str, Any]:
    """What headless Chromium, in a window ``width`` CSS pixels wide, finds on ``page``."""
    text = page.read_text(encoding="utf-8")
    # The report's policy forbids scripts but its own (allowed by hash); allow inline ones for
    # the probe too (the first script-src wins). Its image and media policies stay, so an image
    # or video from anywhere else would still fail to load.
    policy = "default-src 'none';"
    assert policy in text, "the report lost its Content-Security-Policy"
    text = text.replace(policy, policy + " script-src 'unsafe-inline';", 1)
    assert "</body>" in text
    # Beside the page, so that its relative video paths resolve as they do for the original.
    probed = page.parent / f"probed-{tmp_path.name}.html"
    probed.write_text(text.replace("</body>", PROBE + "</body>", 1), encoding="utf-8")
    command = [
        chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
        "--no-first-run", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--autoplay-policy=no-user-gesture-required", "--mute-audio",
        f"--window-size={width},900", f"--user-data-dir={tmp_path / 'profile'}",
        "--virtual-time-budget=30000", "--dump-dom", probed.as_uri(),
    ]  # fmt: skip
    try:
        result = subprocess.run(
            command, capture_output=True, text=True, timeout=CHROMIUM_TIMEOUT_S, check=False
        )
    finally:
        probed.unlink()
    match = PROBE_RESULT.search(result.stdout)
    if match is None:
        pytest.fail(
            f"Chromium (exit {result.returncode}) did not report the probe; "
            f"stderr tail: {result.stderr[-500:]!r}"
        )
    found: dict[str, Any] = json.loads(html.unescape(match.group(1)))
    return found


def images_loaded(page: Path, tmp_path: Path) -> tuple[int, int]:
    """(loaded, total) images of ``page`` as headless Chromium sees them."""
    found = probe(page, tmp_path)
    return found["imagesLoaded"], found["images"]


@dataclass(frozen=True)
class VideoReport:
    path: Path
    durations_s: dict[str, float]


@pytest.fixture(scope="session")
def video_report(comparison_report, tmp_path_factory) -> VideoReport:
    """The comparison report's runs again, each with an MP4 as long as the run."""
    folder = tmp_path_factory.mktemp("video-report")
    runs, metrics = comparison_report.runs, comparison_report.metrics
    videos = run_videos(runs, metrics, folder / "renders")
    path = write_report(
        folder / "report", runs, comparison_report.model, title="videos", metrics=metrics,
        save_logs=False, videos=videos,
    )  # fmt: skip
    return VideoReport(path, {name: metrics[name].duration_s for name in runs})


def test_report_renders_with_every_image_loaded(comparison_report, tmp_path):
    loaded, total = images_loaded(comparison_report.path, tmp_path)
    assert total == 5  # joint error, Cartesian error, path, torques, forces
    assert loaded == total


def test_every_video_loads_with_the_runs_duration_and_plays_in_step(video_report, tmp_path):
    found = probe(video_report.path, tmp_path)
    assert found["images"] == 5
    assert found["imagesLoaded"] == 5
    durations = list(video_report.durations_s.values())
    assert sorted(durations) == [1.5, 1.5, 2.0]  # conftest's runs, one period past the last tick
    videos = found["videos"]
    assert len(videos) == 3
    # The page lists the videos in table order (by kind, then rank): match them by file.
    by_src = {v["src"]: v for v in videos}
    assert len(by_src) == 3
    for name, duration in video_report.durations_s.items():
        stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._")  # as the .npz logs
        video = by_src[f"videos/{stem}.mp4"]
        assert video["error"] is None, (name, video)
        assert video["readyState"] >= 2, (name, video)  # HAVE_CURRENT_DATA: a frame to show
        # The MP4 holds round(duration · fps) frames of 1/fps each: its length is the run's to
        # within the container's timestamp rounding (far below one frame, 0.1 s).
        assert video["duration"] == pytest.approx(duration, abs=0.5 / VIDEO_FPS), name
    # One seek bar moves every video to 90 % of the longest (1.8 s); a shorter one holds its
    # last frame. One button plays all of them, and pauses all of them.
    longest = max(v["duration"] for v in videos)
    expected = [min(0.9 * longest, v["duration"]) for v in videos]
    np.testing.assert_allclose(found["afterSeek"], expected, atol=1e-3)  # set, not decoded
    assert found["playingAfterPlay"] == [True, True, True]
    assert found["pausedAfterPause"] == [True, True, True]


def test_a_wide_comparison_fits_the_page_without_sideways_scrolling(tmp_path):
    # Fifteen laws of one kind with long names, settings logged (the runs table too): every
    # table wraps its headers and fits a 1024-pixel-wide window.
    model = load_robot("panda")
    t = np.arange(5) * 1e-3
    home = np.tile(model.home, (5, 1))
    runs = {
        f"computed_torque variant {i} (trial {i + 1})": synthetic_log(
            t, home - 1e-3 * (i + 1) / 7, q_ref=home, tau_applied=np.full((5, 7), 12.3456789),
            compute_time=np.full(5, 2.3456e-3 if i % 4 == 0 else 1.2e-5),
            metadata={"control_period": 1e-3, "controller_name": f"computed_torque_{i}",
                      "controller": "ComputedTorqueController", "plant": "mujoco",
                      "estimator": "kalman", "trial": i + 1},
        )
        for i in range(15)
    }  # fmt: skip
    metrics = {name: summarize(log, model) for name, log in runs.items()}
    page = write_report(tmp_path / "wide", runs, model, title="wide", metrics=metrics)
    found = probe(page, tmp_path, width=1024)
    assert found["tablesOverflowing"] == 0
    assert found["pageOverflow"] <= 0


def test_probe_detects_a_broken_image_and_a_broken_video(tmp_path):
    # The probe can fail: a corrupt data URI and an external image (blocked by the policy,
    # and unreachable offline) are both counted as not loaded; a missing video reports an
    # error and never reaches readyState 2.
    page = tmp_path / "broken.html"
    page.write_text(
        "<!DOCTYPE html><html><head>"
        '<meta http-equiv="Content-Security-Policy" content="default-src \'none\'; '
        "img-src data:; media-src 'self'\"><title>t</title></head><body>"
        '<img src="data:image/png;base64,iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR4'
        '2mP8z8BQDwAEhQGAhKmMIQAAAABJRU5ErkJggg==">'
        '<img src="data:image/png;base64,bm90IGEgcG5n">'
        '<img src="https://example.invalid/plot.png">'
        '<video src="videos/missing.mp4" preload="auto" muted></video>'
        "</body></html>",
        encoding="utf-8",
    )
    found = probe(page, tmp_path)
    assert (found["imagesLoaded"], found["images"]) == (1, 3)
    (video,) = found["videos"]
    assert video["readyState"] < 2
    assert video["error"] is not None
