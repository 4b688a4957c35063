"""Start-up benchmark: how long the command line takes to answer, as whole processes.

Run: python benchmarks/bench_startup.py [--repeats N]

Each command is started ``--repeats`` times (interleaved, so a burst of load on this shared
machine hits every command alike) with the ``roboctl`` next to ``sys.executable``, and its
wall time from spawn to exit is recorded: median and p99 per command. ``python -c pass`` is
timed the same way, so the interpreter's own start-up (the floor) is visible. Targets
(issue 16): ``roboctl --help`` ≤ 0.3 s, ``roboctl robots`` ≤ 0.4 s (medians).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROBOCTL = str(Path(sys.executable).with_name("roboctl"))
COMMANDS = {
    "python -c pass": [sys.executable, "-c", "pass"],
    "roboctl --help": [ROBOCTL, "--help"],
    "roboctl run --help": [ROBOCTL, "run", "--help"],
    "roboctl robots": [ROBOCTL, "robots"],
    "import roboctl": [sys.executable, "-c", "import roboctl"],
    "import roboctl.cli": [sys.executable, "-c", "import roboctl.cli"],
}
TARGETS_S = {"roboctl --help": 0.3, "roboctl robots": 0.4}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    samples: dict[str, list[float]] = {name: [] for name in COMMANDS}
    for _ in range(args.repeats):
        for name, command in COMMANDS.items():
            start = time.perf_counter()
            subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
            samples[name].append(time.perf_counter() - start)
    print(f"{'command':<22} {'median [s]':>11} {'p99 [s]':>9} {'target [s]':>11}")
    for name, times in samples.items():
        median, p99 = np.median(times), np.percentile(times, 99)
        target = TARGETS_S.get(name)
        mark = "" if target is None else f"{target:>11.2f} {'ok' if median <= target else 'MISS'}"
        print(f"{name:<22} {median:>11.3f} {p99:>9.3f} {mark}")


if __name__ == "__main__":
    main()
