"""Compiled kernels for the per-tick hot paths.

Fixed-size linear algebra on a manipulator (7-vectors, 6×7 Jacobians, 7×7 inertias) costs
more in NumPy's per-call overhead (about 0.5 µs a call) than in arithmetic, and a task-space
law makes tens of such calls a tick. One compiled kernel per law does the same arithmetic in
one call. Numba compiles a kernel on its first call and caches the machine code on disk, so
later processes load it in milliseconds.

The cache is keyed on roboctl's source: Numba's own cache notices a change to a kernel's own
file but not to a kernel it calls from another file (the friction term inside the PD laws),
and would run the stale machine code. Here every version of the source gets its own cache
folder under ``$XDG_CACHE_HOME/roboctl/numba`` (the newest few are kept); ``NUMBA_CACHE_DIR``,
when set, is used as it is.

Import this module only from modules that are themselves loaded on first use (the laws, the
plants): importing Numba takes a few tenths of a second, which the command line's start-up
does not pay.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar, cast

import numba
from numba.core import config as numba_config

_Function = TypeVar("_Function", bound=Callable[..., object])

#: Source versions whose compiled kernels stay on disk (older ones are removed) ...
_CACHES_KEPT = 4
#: ... once no process has started with them for this long [s].
_IDLE_BEFORE_REMOVAL_S = 24 * 3600.0


def _source_keyed_cache() -> str | None:
    """The cache folder of this version of roboctl's source, created; None to leave Numba's
    default (``NUMBA_CACHE_DIR`` set, or no writable cache folder)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    package = Path(__file__).resolve().parent
    digest = hashlib.blake2b(digest_size=8)
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(path.read_bytes())
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "roboctl" / "numba"
    folder = root / digest.hexdigest()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder)  # the newest in use: kept by the pruning below
        older = sorted(
            (p for p in root.iterdir() if p.is_dir() and p != folder),
            key=lambda p: p.stat().st_mtime,
            reverse=True,
        )
        for stale in older[_CACHES_KEPT - 1 :]:
            # Never one a running process may still be writing to (stamped at its start).
            if time.time() - stale.stat().st_mtime > _IDLE_BEFORE_REMOVAL_S:
                shutil.rmtree(stale, ignore_errors=True)
    except OSError:
        return None
    return str(folder)


_CACHE_DIR = _source_keyed_cache()


def kernel(function: _Function) -> _Function:
    """``function`` compiled in nopython mode: no Python objects, the GIL released while it
    runs, IEEE arithmetic in the written order (no ``fastmath``: the compiled laws must equal
    their NumPy references to 1e-12), division by zero giving inf/NaN as in NumPy, and the
    machine code cached on disk (in the source-keyed folder)."""
    compile_with_cache = numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")
    if _CACHE_DIR is None:
        return cast(_Function, compile_with_cache(function))
    # Numba picks a kernel's cache folder when it is decorated: point it at ours for that
    # moment only, so other Numba code in the process keeps its own setting.
    previous = numba_config.CACHE_DIR  # type: ignore[attr-defined]  # set at import
    numba_config.CACHE_DIR = _CACHE_DIR  # type: ignore[attr-defined]
    try:
        return cast(_Function, compile_with_cache(function))
    finally:
        numba_config.CACHE_DIR = previous  # type: ignore[attr-defined]
