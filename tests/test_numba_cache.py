"""The compiled kernels' disk cache is keyed on roboctl's source (roboctl._numba)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from roboctl import _numba


def test_the_cache_folder_is_one_per_source_version(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    folder = _numba._source_keyed_cache()
    assert folder is not None
    assert Path(folder).is_dir()
    assert Path(folder).parent == tmp_path / "roboctl" / "numba"
    assert _numba._source_keyed_cache() == folder  # same source, same folder


def test_a_users_numba_cache_dir_is_left_as_it_is(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert _numba._source_keyed_cache() is None
    assert not (tmp_path / "roboctl").exists()


def test_old_source_versions_are_pruned_but_recent_ones_kept(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    root = tmp_path / "roboctl" / "numba"
    now = os.path.getmtime(tmp_path)
    ages_s = {"new0": 600, "new1": 600, "new2": 600, "hour_old": 3600}
    ages_s |= {f"old{i}": 2 * 24 * 3600 + i for i in range(3)}
    for name, age in ages_s.items():
        (root / name).mkdir(parents=True)
        os.utime(root / name, (now - age, now - age))
    current = Path(_numba._source_keyed_cache() or "")
    # Kept: the current folder, the 3 newest others, and one beyond the count that a process
    # started with an hour ago (it may still be writing); removed: those idle for two days.
    assert {p.name for p in root.iterdir()} == {current.name, "new0", "new1", "new2", "hour_old"}


@pytest.mark.parametrize("size", [1, 7])
def test_a_kernel_compiles_and_runs(size: int) -> None:
    import numpy as np

    from tests._numba_kernel import total  # a kernel in a real file: Numba caches by file

    assert total(np.arange(size, dtype=float)) == float(size * (size - 1) // 2)
