"""Every bad input the hardening review found (its findings 6 and 7), as the command line
sees it: exit status 2, one line on stderr naming the offending value or file, no traceback,
and nothing run or written first.

Each case is refused before any work starts, so the table runs in seconds: a case that ran
its simulation first would show up as a slow test, and one that failed inside it as a
traceback here.
"""

from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from roboctl.cli import main

TINY_SWEEP = """
[scenario]
robot = "planar2"
duration = 0.5

[grid]
"controller.name" = ["pd_gravity"]
"""


def _file(tmp: Path, name: str, content: bytes = b"x") -> Path:
    path = tmp / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(content)
    return path


def _sweep(tmp: Path) -> str:
    return str(_file(tmp, "sweep.toml", TINY_SWEEP.encode()))


def _linked_out(tmp: Path, name: str) -> str:
    """An output folder holding a link ``name`` to a file the run must never overwrite."""
    target = _file(tmp, "precious.txt", b"keep me")
    out = tmp / "out"
    out.mkdir()
    (out / name).symlink_to(target)
    return str(out)


def _policy_folder(tmp: Path, text: str) -> str:
    """A folder whose policy.json holds ``text``."""
    _file(tmp / "policy", "policy.json", text.encode())
    return str(tmp / "policy")


def _planar2_policy(tmp: Path) -> str:
    """A planar2 policy folder as `roboctl train` writes it (random weights: never run)."""
    import numpy as np

    from roboctl.learning.algorithm import Algorithm
    from roboctl.learning.numpy_actor import NumpyActor
    from roboctl.learning.policy_file import PolicyDescription, save_policy
    from roboctl.learning.registration import ENVIRONMENTS
    from roboctl.models import load_robot

    rng = np.random.default_rng(0)
    # planar2's Track observation (12), one hidden layer of 8, two torques.
    actor = NumpyActor(
        [rng.normal(size=(8, 12)), rng.normal(size=(2, 8))],
        [np.zeros(8), np.zeros(2)],
        ["ReLU"],
        squash=True,
    )
    config = ENVIRONMENTS["roboctl/Track-v1"]
    description = PolicyDescription.of(
        actor, config, load_robot("planar2"), algorithm=Algorithm.SAC, env_id="roboctl/Track-v1"
    )
    folder = tmp / "planar2-policy"
    folder.mkdir()
    save_policy(folder, actor, description)
    return str(folder)


def _folder_holding_folder(tmp: Path, name: str) -> str:
    """An output folder where a folder sits in place of the file ``name``."""
    (tmp / "out" / name).mkdir(parents=True)
    return str(tmp / "out")


#: (id, argv from a scratch folder, what the one line must contain).
CASES: list[tuple[str, Callable[[Path], list[str]], str]] = [
    # Finding 6: sizes no machine can hold, refused with the size they would need.
    ("run-duration-1e9", lambda t: ["run", "--duration", "1e9"], "1,000,000,000,000 ticks"),
    ("rt-rate-1e9", lambda t: ["rt", "--rate", "1e9", "--duration", "1"], "ticks needs"),
    ("rt-duration-1e9", lambda t: ["rt", "--duration", "1e9"], "ticks needs"),
    ("rt-duration-negative", lambda t: ["rt", "--duration", "-5"], "got -5.0"),
    # Outputs that have nowhere to go, refused before the run.
    ("run-out-is-a-file", lambda t: ["run", "--out", str(_file(t, "f"))], "is a file"),
    ("run-out-below-a-file", lambda t: ["run", "--out", str(_file(t, "f") / "x")], "is a file"),
    ("run-log-missing-folder", lambda t: ["run", "--log", str(t / "no" / "r.npz")], "no' does not"),
    (
        "sweep-out-is-a-file",
        lambda t: ["sweep", _sweep(t), "--out", str(_file(t, "f"))],
        "is a file",
    ),
    (
        "sweep-out-below-a-file",
        lambda t: ["sweep", _sweep(t), "--out", str(_file(t, "f") / "x")],
        "is a file, so no folder can be made below it",
    ),
    (
        "sweep-results-is-a-folder",
        lambda t: ["sweep", _sweep(t), "--out", _folder_holding_folder(t, "results.jsonl")],
        "results.jsonl is a folder",
    ),
    # Files that are not what they claim to be.
    ("scenario-not-utf8", lambda t: ["run", str(_file(t, "s.toml", b"\xff\xfe"))], "not UTF-8"),
    ("scenario-is-a-folder", lambda t: ["run", str(t)], "is a folder"),
    ("robot-is-a-folder", lambda t: ["run", "--robot", str(t)], "is a folder"),
    (
        "policy-missing",
        lambda t: ["run", "--controller", "policy", "--policy", str(t / "nope")],
        "nope",
    ),
    (
        "policy-json-without-config",
        lambda t: ["run", "--controller", "policy", "--policy", _policy_folder(t, "{}")],
        "policy.json is not a policy description: it has no 'config'",
    ),
    (
        "policy-json-not-json",
        lambda t: ["run", "--controller", "policy", "--policy", _policy_folder(t, "{oops")],
        "policy.json is not a policy description: not JSON",
    ),
    (
        "policy-of-another-robot",
        lambda t: ["run", "--controller", "policy", "--policy", _planar2_policy(t)],
        "was trained for planar2 (2 joints, obs 12) but the run's robot is panda",
    ),
    # Settings that name the wrong thing.
    ("set-below-a-value", lambda t: ["run", "--set", "plant.mass_scale.x=1"], "is a value"),
    (
        "set-below-a-gain",
        lambda t: ["run", "--set", "controller.gains.kp.x=1"],
        "gains are named one level down",
    ),
    ("set-robot-below", lambda t: ["run", "--set", "robot.x=1"], "'x'"),
    (
        "kp-two-entries-on-seven-joints",
        lambda t: ["run", "--set", "controller.gains.kp=[1.0, 2.0]"],
        "'kp': has 2 entries",
    ),
    # Finding 7: links in an output folder are never followed.
    (
        "run-out-holds-a-link",
        lambda t: ["run", "--out", _linked_out(t, "metrics.json")],
        "metrics.json' is a symbolic link",
    ),
    (
        "sweep-results-is-a-link",
        lambda t: ["sweep", _sweep(t), "--out", _linked_out(t, "results.jsonl")],
        "results.jsonl' is a symbolic link",
    ),
]


@pytest.mark.parametrize(("argv", "message"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_naming_it(tmp_path, capsys, argv, message):
    args = argv(tmp_path)
    assert main(args) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("roboctl: error: ")
    assert "Traceback" not in captured.err
    assert message in lines[0]
    precious = tmp_path / "precious.txt"
    assert not precious.exists() or precious.read_bytes() == b"keep me"


def test_resume_without_the_sweep_definition_is_refused(tmp_path, capsys):
    # Results without sweep.json cannot be shown to belong to this sweep's base scenario.
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.jsonl").write_text(json.dumps({"run_id": "x"}) + "\n")
    assert main(["sweep", _sweep(tmp_path), "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "holds results but not sweep.json" in err
    assert (out / "results.jsonl").read_text() == json.dumps({"run_id": "x"}) + "\n"


def test_a_second_sweep_into_a_busy_folder_is_refused(tmp_path, capsys):
    # The lock a running sweep holds, taken here by this process (flock locks belong to an
    # open file, so the command's own open of the same file conflicts with it).
    out = tmp_path / "busy"
    out.mkdir()
    fd = os.open(out / ".sweep.lock", os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert main(["sweep", _sweep(tmp_path), "--out", str(out)]) == 2
    finally:
        os.close(fd)
    assert "another sweep is writing to" in capsys.readouterr().err
    assert not (out / "results.jsonl").exists()


def test_a_robot_server_on_a_network_address_is_one_line():
    # The simulated robot's link is for processes on one machine: 0.0.0.0 would expose it.
    done = subprocess.run(
        [sys.executable, "-m", "roboctl.runtime.robot_server", "--host", "0.0.0.0"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2
    assert len(lines) == 1
    assert "Traceback" not in done.stderr
    assert "loopback-only" in lines[0]
    assert "'0.0.0.0'" in lines[0]


def test_a_gain_that_pins_the_torque_at_its_limit_is_warned_about():
    # kp = 1e12 N·m/rad saturates every joint on every tick: the run completes (it is what was
    # asked, without the safety layer that would trip on it) but says so, in one line on
    # stderr (the installed command, so that the warning's format is the user's).
    roboctl = Path(sys.executable).with_name("roboctl")
    done = subprocess.run(
        [roboctl, "run", "--gain", "kp=1e12", "--no-safety", "--duration", "1", "--json"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["safety"]["torque_saturation_warning"]
    warnings = [line for line in done.stderr.splitlines() if "torque at its limit" in line]
    assert len(warnings) == 1
    assert warnings[0].startswith("roboctl: warning: pd_gravity: torque at its limit")
