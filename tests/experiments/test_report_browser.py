"""report.html in a real browser: headless Chromium loads every embedded image.

These tests need Chromium (``apt-get install -y chromium``); without it they FAIL, never skip.
Chromium is run offline-minded (no network services, a throw-away profile) with ``--dump-dom``:
a small probe script, added to a copy of the page, waits for the load event and writes into
``document.title`` how many images finished loading with a non-zero natural size.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

pytestmark = pytest.mark.browser

#: Executables tried in order; ROBOCTL_CHROMIUM overrides.
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
#: Seconds Chromium may take to start, load and dump (it needs ~1 s; CI machines are slow).
CHROMIUM_TIMEOUT_S = 120

PROBE = """<script>
window.addEventListener("load", () => {
  const images = Array.from(document.images);
  const loaded = images.filter((i) => i.complete && i.naturalWidth > 0).length;
  document.title = "probe: " + loaded + "/" + images.length + " images loaded";
});
</script>"""
PROBE_RESULT = re.compile(r"<title>probe: (\d+)/(\d+) images loaded</title>")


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


def images_loaded(page: Path, tmp_path: Path) -> tuple[int, int]:
    """(loaded, total) images of ``page`` as headless Chromium sees them."""
    html = page.read_text(encoding="utf-8")
    # The report's policy forbids scripts; allow inline ones for the probe only. Its image
    # policy (data: only) stays, so an image from anywhere else would still fail to load.
    policy = "default-src 'none';"
    assert policy in html, "the report lost its Content-Security-Policy"
    html = html.replace(policy, policy + " script-src 'unsafe-inline';", 1)
    assert "</body>" in html
    probed = tmp_path / "probed.html"
    probed.write_text(html.replace("</body>", PROBE + "</body>", 1), encoding="utf-8")
    command = [
        chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
        "--no-first-run", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}", "--dump-dom",
        probed.as_uri(),
    ]  # fmt: skip
    result = subprocess.run(
        command, capture_output=True, text=True, timeout=CHROMIUM_TIMEOUT_S, check=False
    )
    match = PROBE_RESULT.search(result.stdout)
    if match is None:
        pytest.fail(
            f"Chromium (exit {result.returncode}) did not report the probe; "
            f"stderr tail: {result.stderr[-500:]!r}"
        )
    return int(match.group(1)), int(match.group(2))


def test_report_renders_with_every_image_loaded(comparison_report, tmp_path):
    loaded, total = images_loaded(comparison_report.path, tmp_path)
    assert total == 5  # joint error, Cartesian error, path, torques, forces
    assert loaded == total


def test_probe_detects_a_broken_image(tmp_path):
    # The probe can fail: a corrupt data URI and an external image (blocked by the policy,
    # and unreachable offline) are both counted as not loaded.
    page = tmp_path / "broken.html"
    page.write_text(
        "<!DOCTYPE html><html><head>"
        '<meta http-equiv="Content-Security-Policy" content="default-src \'none\'; '
        'img-src data:"><title>t</title></head><body>'
        '<img src="data:image/png;base64,iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR4'
        '2mP8z8BQDwAEhQGAhKmMIQAAAABJRU5ErkJggg==">'
        '<img src="data:image/png;base64,bm90IGEgcG5n">'
        '<img src="https://example.invalid/plot.png">'
        "</body></html>",
        encoding="utf-8",
    )
    assert images_loaded(page, tmp_path) == (1, 3)
