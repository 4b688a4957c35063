"""Output folders checked before any work, and files in them never written through a link.

Every command that writes into a folder (``run``/``compare``/``advise``/``demo --out``,
``sweep --out``) takes it through :func:`prepare_output_folder` before it builds anything, so a
folder that cannot take the outputs is one line at once, not a traceback after the run.

A link already in the folder (``metrics.json -> ~/.bashrc``) is refused rather than followed:
writing through it would overwrite its target. Files the sweep keeps (its results, manifest
and summary) are opened with ``O_NOFOLLOW`` or replaced atomically, so a link placed while a
sweep runs is replaced, never written through.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from roboctl.errors import RoboctlError


class OutputFolderError(RoboctlError, ValueError):
    """An output folder or file that cannot be used (the message says why and what to do)."""


def prepare_output_folder(path: str | Path, *, option: str = "--out") -> Path:
    """``path`` as a folder that exists, can be written and holds no links; created if missing.

    Args:
        path: The folder.
        option: How the user named it (for the message), e.g. ``--out``.

    Raises:
        OutputFolderError: For a file in the way, a parent that is a file, a folder that
            cannot be created or written, or a symbolic link inside it.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise OutputFolderError(
            f"{option} {str(path)!r} is a file; give a folder (created if missing)"
        )
    for parent in folder.parents:
        if parent.exists() and not parent.is_dir():
            raise OutputFolderError(
                f"{option} {str(path)!r}: {str(parent)!r} is a file, so no folder can be made "
                "below it; give another folder"
            )
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputFolderError(
            f"{option} {str(path)!r} cannot be created ({e.strerror}); choose a folder you can "
            "write"
        ) from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputFolderError(
            f"{option} {str(path)!r} is not writable; choose a folder you can write"
        )
    refuse_links(folder, option=option)
    return folder


def refuse_links(folder: Path, *, option: str = "--out") -> None:
    """OutputFolderError if anything in ``folder`` (one level, where outputs go) is a link."""
    for entry in sorted(folder.iterdir()):
        if entry.is_symlink():
            raise OutputFolderError(
                f"{option}: {str(entry)!r} is a symbolic link; roboctl never writes through "
                "one (it would overwrite the link's target): remove it or choose another folder"
            )


def open_for_append(path: Path) -> int:
    """A file descriptor appending to ``path`` (created 0644 if missing), never through a
    link.

    Raises:
        OutputFolderError: If ``path`` is a link, a folder or cannot be opened for writing.
    """
    flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
    try:
        return os.open(path, flags, 0o644)
    except OSError as e:
        raise OutputFolderError(_why_not(path, e)) from None


def replace_file(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically: a fresh file beside it (created exclusively)
    renamed over it, so a crash leaves the old file or the new one, and a link at ``path``
    is replaced, never followed.

    Raises:
        OutputFolderError: If ``path`` is a folder or its folder cannot be written.
    """
    if path.is_dir() and not path.is_symlink():
        raise OutputFolderError(f"{str(path)!r} is a folder; remove it so the file can be written")
    try:
        fd, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    except OSError as e:
        raise OutputFolderError(_why_not(path, e)) from None
    try:
        with os.fdopen(fd, "wb") as file:
            file.write(data)
            file.flush()
            os.fsync(file.fileno())
        os.chmod(temporary, 0o644)  # mkstemp makes it 0600; outputs are meant to be read
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def _why_not(path: Path, error: OSError) -> str:
    if path.is_symlink():
        return (
            f"{str(path)!r} is a symbolic link; roboctl never writes through one: remove it or "
            "choose another folder"
        )
    if path.is_dir():
        return f"{str(path)!r} is a folder; remove it so the file can be written"
    return f"cannot write {str(path)!r} ({error.strerror}); choose a folder you can write"
