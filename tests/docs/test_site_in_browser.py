"""The built documentation site, opened page by page in headless Chromium.

Starting from ``index.html`` the test follows every internal link, and on every page it
reaches it checks, as the browser saw it: every image loaded (``naturalWidth > 0``), no request
failed (a missing stylesheet, script or figure), nothing was fetched from the network (the site
must work offline), no script raised, and every internal link points to a page that exists and,
for ``page.html#anchor``, to an anchor on it. Every page of the site must be reachable.

The site is ``$ROBOCTL_DOCS_SITE`` when that is set (``.ci/run`` builds it once), else it is
built here with ``mkdocs build --strict``. It is served by a static file server on the
loopback interface (as any static host would serve it), and Chromium is driven over the
DevTools protocol on a pipe (``--remote-debugging-pipe``). A missing Chromium is a failure,
never a skip.
"""

from __future__ import annotations

import json
import os
import select
import shutil
import subprocess
import sys
import threading
import time
from functools import partial
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urldefrag, urlparse

import pytest

from .helpers import ROOT

pytestmark = pytest.mark.docs

#: Seconds to wait for one page's load event; a local static page loads in milliseconds.
PAGE_TIMEOUT = 30.0
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
PAGE_REPORT = """(() => ({
  brokenImages: [...document.images]
    .filter(i => !i.complete || i.naturalWidth === 0).map(i => i.currentSrc || i.src),
  images: document.images.length,
  links: [...document.querySelectorAll('a[href]')].map(a => a.href),
  ids: [...document.querySelectorAll('[id]')].map(e => e.id),
}))()"""


def chromium() -> str:
    """Path of the Chromium binary; fails the test (with the remedy) when there is none."""
    for name in (os.environ.get("ROBOCTL_CHROMIUM"), "chromium", "chromium-browser"):
        if name and (path := shutil.which(name)):
            return path
    pytest.fail(
        "Chromium is not installed, so the built site cannot be checked: install it "
        "(apt-get install -y chromium) or set ROBOCTL_CHROMIUM to a Chromium binary"
    )


class DevTools:
    """A headless Chromium driven over the DevTools protocol on a pipe."""

    def __init__(self, executable: str, profile: Path) -> None:
        commands_read, self._commands = os.pipe()
        self._replies, replies_write = os.pipe()
        # Chromium reads commands on fd 3 and writes replies on fd 4.
        self.process = subprocess.Popen(
            [
                "bash",
                "-c",
                f'exec "$0" "$@" 3<&{commands_read} 4>&{replies_write}',
                executable,
                *FLAGS,
                f"--user-data-dir={profile}",
                "--remote-debugging-pipe",
                "about:blank",
            ],
            pass_fds=(commands_read, replies_write),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        os.close(commands_read)
        os.close(replies_write)
        self._buffer = b""
        self._next_id = 0
        self.events: list[dict[str, Any]] = []

    def close(self) -> None:
        os.close(self._commands)
        os.close(self._replies)
        self.process.terminate()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()

    def _message(self, deadline: float) -> dict[str, Any]:
        while b"\0" not in self._buffer:
            remaining = deadline - time.monotonic()
            ready, _, _ = select.select([self._replies], [], [], max(remaining, 0.0))
            if not ready:
                raise TimeoutError("Chromium did not answer in time")
            chunk = os.read(self._replies, 1 << 16)
            if not chunk:
                raise ConnectionError("Chromium closed the DevTools pipe")
            self._buffer += chunk
        raw, self._buffer = self._buffer.split(b"\0", 1)
        message: dict[str, Any] = json.loads(raw)
        return message

    def call(self, method: str, params: dict[str, Any] | None = None, session: str = "") -> Any:
        self._next_id += 1
        request: dict[str, Any] = {"id": self._next_id, "method": method, "params": params or {}}
        if session:
            request["sessionId"] = session
        os.write(self._commands, json.dumps(request).encode() + b"\0")
        deadline = time.monotonic() + PAGE_TIMEOUT
        while True:
            message = self._message(deadline)
            if message.get("id") != self._next_id:
                self.events.append(message)
            elif "error" in message:
                raise RuntimeError(f"{method}: {message['error']}")
            else:
                return message["result"]

    def wait_for(self, method: str) -> None:
        deadline = time.monotonic() + PAGE_TIMEOUT
        while not any(event.get("method") == method for event in self.events):
            self.events.append(self._message(deadline))


class PageVisit:
    """What the browser saw on one page."""

    def __init__(self, url: str, report: dict[str, Any], events: list[dict[str, Any]]) -> None:
        self.url = url
        self.report = report
        requests = {
            e["params"]["requestId"]: e["params"]["request"]["url"]
            for e in events
            if e.get("method") == "Network.requestWillBeSent"
        }
        self.requested = list(requests.values())
        self.failed = [
            f"{requests.get(e['params']['requestId'], '?')} ({e['params'].get('errorText')})"
            for e in events
            if e.get("method") == "Network.loadingFailed"
        ]
        self.failed += [
            f"{e['params']['response']['url']} (HTTP {e['params']['response']['status']})"
            for e in events
            if e.get("method") == "Network.responseReceived"
            and e["params"]["response"].get("status", 200) >= 400
        ]
        self.exceptions = [
            e["params"]["exceptionDetails"].get("text", "")
            + str(e["params"]["exceptionDetails"].get("exception", {}).get("description", ""))
            for e in events
            if e.get("method") == "Runtime.exceptionThrown"
        ]


def visit(browser: DevTools, session: str, url: str) -> PageVisit:
    browser.events.clear()
    browser.call("Page.navigate", {"url": url}, session)
    browser.wait_for("Page.loadEventFired")
    result = browser.call(
        "Runtime.evaluate", {"expression": PAGE_REPORT, "returnByValue": True}, session
    )
    return PageVisit(url, result["result"]["value"], list(browser.events))


def ids_of(seen: PageVisit) -> set[str]:
    return set(seen.report["ids"])


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    given = os.environ.get("ROBOCTL_DOCS_SITE")
    if given:
        path = Path(given).resolve()
        assert (path / "index.html").is_file(), f"ROBOCTL_DOCS_SITE={given} holds no built site"
        return path
    path = tmp_path_factory.mktemp("site")
    build = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert build.returncode == 0, f"mkdocs build --strict failed:\n{build.stderr[-4000:]}"
    return path


class QuietHandler(SimpleHTTPRequestHandler):
    """Serves the site's files without logging every request to stderr."""

    def log_message(self, format: str, *args: Any) -> None:
        del format, args


@pytest.fixture
def served(site):
    server = ThreadingHTTPServer(("127.0.0.1", 0), partial(QuietHandler, directory=str(site)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()
        thread.join()


def test_every_page_loads_every_image_and_every_link_resolves(site, served, tmp_path):
    root = served

    def file_of(url: str) -> Path:
        return site / unquote(urlparse(url).path).lstrip("/")

    def url_of(page: Path) -> str:
        return root + page.relative_to(site).as_posix()

    browser = DevTools(chromium(), tmp_path / "profile")
    try:
        target = browser.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = browser.call("Target.attachToTarget", {"targetId": target, "flatten": True})[
            "sessionId"
        ]
        for domain in ("Page", "Network", "Runtime"):
            browser.call(f"{domain}.enable", session=session)

        visits: dict[Path, PageVisit] = {}
        queue = [site / "index.html"]
        while queue:
            page = queue.pop()
            if page in visits:
                continue
            visits[page] = visit(browser, session, url_of(page))
            for link in visits[page].report["links"]:
                url, _ = urldefrag(link)
                if url.startswith(root) and url.endswith(".html"):
                    queue.append(file_of(url))
    finally:
        browser.close()

    problems = []
    figures = 0
    for page, seen in visits.items():
        name = page.relative_to(site)
        figures += seen.report["images"]
        problems += [f"{name}: image not loaded: {src}" for src in seen.report["brokenImages"]]
        problems += [f"{name}: request failed: {failure}" for failure in seen.failed]
        problems += [f"{name}: script error: {text}" for text in seen.exceptions]
        problems += [
            f"{name}: fetched from the network: {url}"
            for url in seen.requested
            if urlparse(url).scheme in ("http", "https") and not url.startswith(root)
        ]
        for link in seen.report["links"]:
            url, anchor = urldefrag(link)
            if not url.startswith(root):
                continue  # external links are not followed: the site builds offline
            target = file_of(url)
            if not target.exists():
                problems.append(f"{name}: broken link to {target.relative_to(site)}")
            elif anchor and target in visits and unquote(anchor) not in ids_of(visits[target]):
                problems.append(f"{name}: link to a missing anchor {target.name}#{anchor}")
    pages = {p for p in site.rglob("*.html") if p.name != "404.html"}
    unreachable = sorted(str(p.relative_to(site)) for p in pages - set(visits))
    problems += [f"page not reachable from the index: {p}" for p in unreachable]
    assert not problems, f"{len(problems)} problems in the built site:\n" + "\n".join(problems)
    # One generated figure per law page at least: an empty site would pass everything above.
    law_pages = list((site / "laws").glob("*.html"))
    assert law_pages, "the site has no law pages"
    assert figures >= len(law_pages), f"only {figures} images on {len(visits)} pages"
