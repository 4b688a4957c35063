"""Robot-file benchmark: loading third-party robots, inspecting one, and the law tick cost on a
7-DOF arm with continuous joints next to the Panda's.

Run: python benchmarks/bench_robot_files.py [--repeats N] [--json]

(a) Loading: for each robot of the test corpus (``tests/models/test_robot_corpus.py``: UR5,
    Panda with its gripper locked, Kinova with continuous joints, SO-100 hobby arm, Gymnasium
    pusher MJCF), the wall time of description → model + plant
    (``RobotDescription.from_file`` + ``build_model`` + ``MujocoPlant``), ``--repeats`` times:
    median and p99 [ms]. Then ``roboctl robots --inspect`` on the UR5 in a subprocess (the
    ``roboctl`` next to ``sys.executable``), 5 times: median and p99 wall time [ms],
    interpreter start and imports included.

(b) Law tick cost: computed torque and OSC ``compute`` at a fixed state and reference
    (``_timing.per_call_us``: median and p99 [µs] of 20 000 calls), on the Panda URDF of the
    corpus (fingers locked) and on the same file with joints 1, 3, 5 and 7 declared
    continuous (as on a Kinova Gen3), so only the joint kind differs; the ratio continuous /
    revolute (target ≤ 1.10) is taken within each of ``--repeats`` interleaved rounds, then its
    median. The built-in Panda (its MJCF, Gaz et al.'s parameters) is timed alongside.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from _timing import per_call_us

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "models"))

from test_robot_corpus import CORPUS

from roboctl.experiments.registry import build_controller
from roboctl.experiments.scenario import (
    JointTrajectoryKind,
    TaskKind,
)
from roboctl.experiments.setup import joint_trajectory, task_trajectory
from roboctl.models.builtin import load_robot
from roboctl.models.description import RobotDescription
from roboctl.plants.mujoco_plant import MujocoPlant
from roboctl.types import RobotState


def load_ms(name: str) -> float:
    path, locked, home, _ = CORPUS[name]
    start = time.perf_counter()
    description = RobotDescription.from_file(path, locked_joints=locked, home=home)
    description.build_model()
    MujocoPlant(description)
    return 1e3 * (time.perf_counter() - start)


def inspect_ms() -> float:
    roboctl = Path(sys.executable).with_name("roboctl")
    start = time.perf_counter()
    subprocess.run(
        [str(roboctl), "robots", "--inspect", str(CORPUS["ur5"][0]), "--json"],
        check=True,
        capture_output=True,
    )
    return 1e3 * (time.perf_counter() - start)


def continuous_panda(folder: Path) -> Path:
    """The corpus Panda URDF with joints 1, 3, 5, 7 continuous (a copy in ``folder``)."""
    path = CORPUS["panda_with_gripper"][0]
    text = path.read_text()
    for joint in (1, 3, 5, 7):
        marker = f'<joint name="panda_joint{joint}" type="revolute">'
        assert marker in text, marker
        text = text.replace(marker, f'<joint name="panda_joint{joint}" type="continuous">')
    copy = folder / "panda_continuous.urdf"
    copy.write_text(text)
    return copy


def tick_costs(path: Path | None) -> dict[str, tuple[float, float]]:
    """Per-call cost of each law on the Panda URDF at ``path`` (the built-in Panda: None)."""
    _, locked, home, _ = CORPUS["panda_with_gripper"]
    if path is None:
        model = load_robot("panda")
    else:
        model = RobotDescription.from_file(path, locked_joints=locked, home=home).build_model()
    joint = joint_trajectory(JointTrajectoryKind.QUINTIC, model, 2.0).sample(0.25)
    task = task_trajectory(TaskKind.LINE, model, 2.0)[0].sample(0.25)
    state = RobotState(t=0.25, q=joint.q.copy(), v=joint.v.copy())
    costs = {}
    for law, reference in (("computed_torque", joint), ("osc", task)):
        controller = build_controller(law, model).controller
        controller.reset(state)
        costs[law] = per_call_us(lambda c=controller, r=reference: c.compute(state, r))
    return costs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    loads = {name: [load_ms(name) for _ in range(args.repeats)] for name in CORPUS}
    inspects = [inspect_ms() for _ in range(5)]
    with tempfile.TemporaryDirectory() as folder:
        continuous = continuous_panda(Path(folder))
        revolute = CORPUS["panda_with_gripper"][0]
        rounds = [
            (tick_costs(revolute), tick_costs(continuous), tick_costs(None))
            for _ in range(args.repeats)
        ]
    results: dict[str, Any] = {
        "load_ms": {
            name: {"median": float(np.median(t)), "p99": float(np.percentile(t, 99))}
            for name, t in loads.items()
        },
        "inspect_ms": {
            "median": float(np.median(inspects)),
            "p99": float(np.percentile(inspects, 99)),
        },
    }
    for law in ("computed_torque", "osc"):
        ratios = [c[law][0] / r[law][0] for r, c, _ in rounds]
        results[f"{law}_tick_us"] = {
            "revolute_p50": float(np.median([r[law][0] for r, _, _ in rounds])),
            "revolute_p99": float(np.median([r[law][1] for r, _, _ in rounds])),
            "continuous_p50": float(np.median([c[law][0] for _, c, _ in rounds])),
            "continuous_p99": float(np.median([c[law][1] for _, c, _ in rounds])),
            "builtin_panda_p50": float(np.median([b[law][0] for _, _, b in rounds])),
            "builtin_panda_p99": float(np.median([b[law][1] for _, _, b in rounds])),
            "ratio_p50": float(np.median(ratios)),
        }
    if args.json:
        print(json.dumps(results))
        return
    for name, stats in results["load_ms"].items():
        print(f"load {name:20s} median {stats['median']:7.1f} ms   p99 {stats['p99']:7.1f} ms")
    stats = results["inspect_ms"]
    print(
        f"robots --inspect (ur5)    median {stats['median']:7.0f} ms   p99 {stats['p99']:7.0f} ms"
    )
    for law in ("computed_torque", "osc"):
        s = results[f"{law}_tick_us"]
        print(
            f"{law:16s} tick: revolute p50 {s['revolute_p50']:.1f} / p99 "
            f"{s['revolute_p99']:.1f} µs, continuous p50 {s['continuous_p50']:.1f} / p99 "
            f"{s['continuous_p99']:.1f} µs, ratio {s['ratio_p50']:.3f}; built-in panda p50 "
            f"{s['builtin_panda_p50']:.1f} / p99 {s['builtin_panda_p99']:.1f} µs"
        )


if __name__ == "__main__":
    main()
