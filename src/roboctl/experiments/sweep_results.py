"""The append-only results file of a sweep: one JSON line per finished run, durable at once.

Each record is written with a single ``write`` of the whole line, then flushed and
``fsync``-ed, so a run that finished is on disk before the next one is reported. A process
killed mid-write (``kill -9``, power loss) can leave at most one torn final line; reading the
file back drops it (that run is simply redone) and truncates the file to its last complete
line, so later appends start on a clean line. Damage anywhere else is an error, not guessed
around.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from types import TracebackType
from typing import BinaryIO

from roboctl.experiments.output_folder import open_for_append
from roboctl.experiments.scenario import ScenarioError
from roboctl.experiments.sweep_record import RunRecord

_log = logging.getLogger(__name__)


class SweepResultsFile:
    """A JSONL file of :class:`RunRecord` lines that only grows.

    Use as a context manager (or call :meth:`close`) so the file handle is released.

    Args:
        path: The ``.jsonl`` file; its folder must exist.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file: BinaryIO | None = None

    def recover(self) -> dict[str, RunRecord]:
        """The finished runs by id, after repairing a torn final line (see the module doc).

        A run id that appears twice (two sweeps wrote the same folder) keeps its first record.

        Raises:
            ScenarioError: If a line other than the last is not a run record.
        """
        if not self.path.exists():
            return {}
        data = self.path.read_bytes()
        lines = data.split(b"\n")
        tail = lines.pop()  # bytes after the last newline: empty unless the write was torn
        records: dict[str, RunRecord] = {}
        kept = 0  # bytes of the file known good
        for number, line in enumerate(lines, start=1):
            try:
                record = RunRecord.from_json(line)
            except ValueError as e:
                if number == len(lines) and not tail:
                    # A torn last line whose newline made it (delayed allocation fills the
                    # lost bytes with NULs on some file systems): drop it, redo that run.
                    _log.warning("%s:%d: dropping an unreadable last line", self.path, number)
                    break
                raise ScenarioError(
                    [
                        f"{self.path}:{number}: not a run record ({e}); the results file is "
                        "damaged before its last line: remove that line and resume"
                    ]
                ) from e
            kept += len(line) + 1
            if record.run_id in records:
                _log.warning("%s:%d: run %s recorded twice", self.path, number, record.run_id)
                continue
            records[record.run_id] = record
        if tail:
            try:
                record = RunRecord.from_json(tail)
            except ValueError:
                _log.warning("%s: dropping a torn last line (that run is redone)", self.path)
            else:
                records.setdefault(record.run_id, record)
                kept += len(tail)
        if kept != len(data) or tail:
            flags = os.O_RDWR | getattr(os, "O_NOFOLLOW", 0)
            with os.fdopen(os.open(self.path, flags), "r+b") as file:
                file.truncate(kept)
                if kept and tail and kept == len(data):
                    file.seek(kept)
                    file.write(b"\n")  # the complete last record only lacked its newline
                file.flush()
                os.fsync(file.fileno())
        return records

    def append(self, record: RunRecord) -> None:
        """Write one record as one line and force it to disk before returning."""
        if self._file is None:
            created = not self.path.exists()
            self._file = os.fdopen(open_for_append(self.path), "ab")
            if created:
                _fsync_directory(self.path.parent)  # so the new file's name survives a crash
        self._file.write(record.to_json().encode() + b"\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        """Release the file handle (appending again reopens it)."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> SweepResultsFile:
        """The file itself."""
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        """Close the file."""
        self.close()


def _fsync_directory(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory handles (Windows)
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
