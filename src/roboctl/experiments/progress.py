"""Progress of long work (``demo``, ``compare``, ``advise``): what runs now, how many remain.

One small interface, :class:`Progress`: ``start(total, what)`` once, ``step(label)`` as each
item begins (the i-th call is item i of ``total``), ``done()`` at the end. The library only
calls it; the CLI picks the implementation with :func:`progress_for`: a rich status line on a
terminal, :class:`SilentProgress` when the output is piped or redirected, so a piped
``--json`` stays clean.
"""

from __future__ import annotations

from typing import Protocol, TextIO

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, TaskID, TextColumn, TimeElapsedColumn
from rich.progress import Progress as RichBar


class Progress(Protocol):
    """Receives the progress of a batch of items (runs of control laws, reports)."""

    def start(self, total: int, what: str) -> None:
        """A batch of ``total`` items begins; ``what`` names it (``"compare"``)."""

    def step(self, label: str) -> None:
        """The next item begins; ``label`` says what it is (``"running pid"``)."""

    def done(self) -> None:
        """The batch is finished (also after an error: it clears the display)."""


class SilentProgress:
    """Shows nothing: for piped output, tests and library use."""

    def start(self, total: int, what: str) -> None:
        """Ignore the batch."""

    def step(self, label: str) -> None:
        """Ignore the item."""

    def done(self) -> None:
        """Nothing to clear."""


class RichProgress:
    """A transient rich progress line: ``compare · running pid (3/7) ━━━━ 2/7 0:00:04``.

    Args:
        console: Where to draw (a terminal); the line disappears on :meth:`done`.
    """

    def __init__(self, console: Console) -> None:
        self._console = console
        self._bar: RichBar | None = None
        self._task = TaskID(0)
        self._total = 0
        self._index = 0
        self._what = ""

    def start(self, total: int, what: str) -> None:
        """Show a line for a batch of ``total`` items called ``what``."""
        self.done()
        self._total, self._index, self._what = total, 0, what
        self._bar = RichBar(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=self._console,
            transient=True,
        )
        self._task = self._bar.add_task(what, total=total)
        self._bar.start()

    def step(self, label: str) -> None:
        """Show ``label (i/total)``; the items before it count as complete."""
        if self._bar is None:
            return
        self._index += 1
        self._bar.update(
            self._task,
            completed=self._index - 1,
            description=f"{self._what} · {label} ({self._index}/{self._total})",
        )

    def done(self) -> None:
        """Complete and clear the line."""
        if self._bar is None:
            return
        self._bar.update(self._task, completed=self._total)
        self._bar.stop()
        self._bar = None


class _Within:
    """Items of a sub-batch reported as items of the enclosing batch (no start/done)."""

    def __init__(self, outer: Progress, prefix: str) -> None:
        self._outer = outer
        self._prefix = prefix

    def start(self, total: int, what: str) -> None:
        """The enclosing batch already counts these items."""

    def step(self, label: str) -> None:
        """Forward the item, prefixed with the sub-batch's name."""
        self._outer.step(f"{self._prefix}: {label}")

    def done(self) -> None:
        """The enclosing batch finishes on its own."""


def within(outer: Progress, prefix: str) -> Progress:
    """A :class:`Progress` for a sub-batch whose items ``outer`` already counts in its total:
    ``step`` is forwarded as ``"prefix: label"``, ``start`` and ``done`` are ignored."""
    return _Within(outer, prefix)


def progress_for(stream: TextIO) -> Progress:
    """:class:`RichProgress` drawing on ``stream`` if it is a terminal (``isatty()``), else
    :class:`SilentProgress` (piped or redirected output stays free of progress lines)."""
    if stream.isatty():
        return RichProgress(Console(file=stream))
    return SilentProgress()
