"""Sweeps that really run: kill -9 halfway and resume; the local pool and Ray agree.

Determinism is checked on :meth:`RunRecord.deterministic_metrics`: everything except the
wall-clock metrics (``compute_us_*``: controller compute time per tick measured with
``perf_counter``; ``realtime_factor``: simulated over wall time). Those depend on the machine's
load, not on the scenario, so no two runs of the same scenario share them. Every other metric
is a pure function of the scenario (the sensor noise is drawn from the scenario's seed), so it
must be bit-identical, across processes and across backends: the comparisons are exact.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import textwrap
import time
from collections import Counter
from pathlib import Path

import pytest

from roboctl.experiments.sweep import Sweep, load_sweep
from roboctl.experiments.sweep_backends import SweepBackend
from roboctl.experiments.sweep_record import RunRecord
from roboctl.experiments.sweep_runner import RESULTS_FILE, SweepResult, run_sweep

# 2 controllers x 2 mass scales x 2 payload draws x 2 seeds = 16 runs of planar2 on the
# exact rigid-body plant, 1 s each (about 40 ms in-process). Encoder noise makes the seed
# matter, so the replicates differ and "identical results" is not trivially true.
SWEEP = """\
seeds = 2

[scenario]
robot = "planar2"
duration = 1.0
plant = { kind = "rigid" }
sensors = { encoder_noise_rad = 1e-4 }

[grid]
"controller.name" = ["pd_gravity", "computed_torque"]
"plant.mass_scale" = [0.8, 1.2]

[random]
draws = 2
generator_seed = 3
"plant.payload_kg" = { uniform = [0, 2] }
"""
RUNS = 16

# The interrupted sweep runs in a child process with one worker, so results land one at a
# time and the parent can kill it between two of them.
CHILD = textwrap.dedent(
    """
    import sys
    from roboctl.experiments.sweep import load_sweep
    from roboctl.experiments.sweep_runner import run_sweep
    run_sweep(load_sweep(sys.argv[1]), workers=1, out_dir=sys.argv[2], progress=False)
    """
)
KILL_AFTER = 3  # results on disk before the kill


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("sweep") / "sweep.toml"
    path.write_text(SWEEP)
    return path


@pytest.fixture(scope="module")
def sweep(sweep_file: Path) -> Sweep:
    return load_sweep(sweep_file)


@pytest.fixture(scope="module")
def uninterrupted(sweep: Sweep, tmp_path_factory: pytest.TempPathFactory) -> SweepResult:
    """The reference: the whole sweep in one go on the local pool."""
    out = tmp_path_factory.mktemp("uninterrupted")
    return run_sweep(sweep, backend=SweepBackend.LOCAL, workers=2, out_dir=out, progress=False)


@pytest.fixture(scope="module")
def ray_session():
    """A real Ray head on loopback for this module (start-up takes seconds: started once)."""
    import ray

    ray.init(
        address="local",
        num_cpus=2,
        include_dashboard=False,
        object_store_memory=100 * 1024**2,
        log_to_driver=False,
    )
    yield ray
    ray.shutdown()


def group_alive(group: int) -> bool:
    try:
        os.killpg(group, 0)  # signal 0: only checks that some process of the group exists
    except ProcessLookupError:
        return False
    return True


def by_id(records: tuple[RunRecord, ...]) -> dict[str, dict[str, object]]:
    return {r.run_id: r.deterministic_metrics() for r in records}


def test_uninterrupted_sweep_records_every_run_once(sweep, uninterrupted):
    assert len(uninterrupted.records) == RUNS
    assert [r.run_id for r in uninterrupted.records] == [p.run_id for p in sweep.points]
    assert not any(r.failed for r in uninterrupted.records)
    lines = uninterrupted.results_path.read_text().splitlines()
    assert sorted(RunRecord.from_json(line).run_id for line in lines) == sorted(
        p.run_id for p in sweep.points
    )
    # The seed reaches the run: replicates of one grid point and draw differ.
    first, second = uninterrupted.records[0], uninterrupted.records[1]
    assert first.overrides["seed"] == 0
    assert second.overrides["seed"] == 1
    assert first.metrics["rms_joint_error_rad"] != second.metrics["rms_joint_error_rad"]
    assert uninterrupted.summary.runs == {"pd_gravity": 8, "computed_torque": 8}


def test_sweep_killed_with_sigkill_resumes_without_redoing_or_losing_runs(
    sweep, sweep_file, uninterrupted, tmp_path
):
    out = tmp_path / "out"
    results = out / RESULTS_FILE
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(sweep_file), str(out)],
        start_new_session=True,  # its own process group, so its pool can be cleaned up too
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and child.poll() is None:
            if results.exists() and results.read_bytes().count(b"\n") >= KILL_AFTER:
                break
            time.sleep(0.001)
        assert child.poll() is None, "the sweep ended before it could be killed"
        os.kill(child.pid, signal.SIGKILL)
        child.wait()
        # Its pool workers (same process group) notice and exit by themselves: none idles on.
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and group_alive(child.pid):
            time.sleep(0.05)
        assert not group_alive(child.pid), "pool workers outlived the killed sweep"
    finally:
        with contextlib.suppress(ProcessLookupError):  # the orphaned pool workers of that child
            os.killpg(child.pid, signal.SIGKILL)
    assert child.returncode == -signal.SIGKILL, "the sweep must be killed, not have finished"
    on_disk = results.read_bytes().count(b"\n")
    assert KILL_AFTER <= on_disk < RUNS, "killed halfway"
    # What a kill in the middle of a write leaves: a torn last line.
    with results.open("ab") as f:
        f.write(b'{"run_id":"' + sweep.points[-1].run_id.encode() + b'","overr')

    resumed = run_sweep(sweep, workers=2, out_dir=out, resume=True, progress=False)

    assert (resumed.reused, resumed.ran) == (on_disk, RUNS - on_disk)
    lines = results.read_text().splitlines()
    assert Counter(RunRecord.from_json(line).run_id for line in lines) == Counter(
        p.run_id for p in sweep.points
    ), "every run exactly once in the file"
    assert by_id(resumed.records) == by_id(uninterrupted.records)
    assert [r.run_id for r in resumed.records] == [p.run_id for p in sweep.points]


def test_local_and_ray_backends_give_identical_results(sweep, uninterrupted, ray_session, tmp_path):
    on_ray = run_sweep(sweep, backend=SweepBackend.RAY, workers=2, out_dir=tmp_path, progress=False)
    assert on_ray.ran == RUNS
    assert by_id(on_ray.records) == by_id(uninterrupted.records)
    assert ray_session.is_initialized(), "a session the caller started is left running"
