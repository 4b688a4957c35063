"""Log-format benchmark: writing a 5 s, 1 kHz Panda press run as MCAP, rosbag2 and CSV.

Run: python benchmarks/bench_log_formats.py [--repeats N] [--json]

The run is the press task (Cartesian impedance, F/T sensor) on the MuJoCo plant, 5000 ticks,
exported with the robot model, so the ROS exports carry all 12 topics (``/tf`` with every
link frame): 60 000 messages. Each export is timed whole (message building, CDR
serialisation, compression or SQLite, closing the file), once per repeat after one warm-up,
on a fresh path; the figures are the median and the 99th percentile over the repeats
(messages/s for MCAP and rosbag2, rows/s for CSV). None of it runs on the control loop's path:
exports are made from the saved log after the run.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from roboctl.experiments.scenario import Scenario, run_scenario
from roboctl.logs import LogFormat, MessagePlan, export_log
from roboctl.models.builtin import robot_description


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed exports per format")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = parser.parse_args()

    log = run_scenario(Scenario().with_overrides({"duration": 5.0, "reference.task": "press"})).log
    model = robot_description(log.metadata["robot"]).build_model()
    plan = MessagePlan(log, model)
    messages = sum(len(topic.ticks) for topic in plan.topics)

    results: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as folder:
        for fmt in LogFormat:
            count = log.steps if fmt is LogFormat.CSV else messages
            seconds = []
            for i in range(args.repeats + 1):
                path = Path(folder) / f"{fmt.value}-{i}"
                start = time.perf_counter()
                export_log(log, path, fmt, model=model)
                if i:  # the first export warms up (type store, generated serialisers)
                    seconds.append(time.perf_counter() - start)
            size = sum(p.stat().st_size for p in path.rglob("*")) if path.is_dir() else None
            size = size if size is not None else path.stat().st_size
            rates = count / np.array(seconds)
            results[fmt.value] = {
                "items": count,
                "seconds_median": float(np.median(seconds)),
                "rate_median": float(np.median(rates)),
                # The p99 of the rate is its slow tail: the 1st percentile of the rates.
                "rate_p99_slow": float(np.percentile(rates, 1)),
                "megabytes": size / 1e6,
            }

    if args.json:
        print(json.dumps({"machine": platform.processor() or platform.machine(), **results}))
        return
    print(
        f"{log.steps} ticks, {len(plan.topics)} topics, {messages} ROS messages; "
        f"{args.repeats} repeats"
    )
    for name, r in results.items():
        unit = "rows/s" if name == "csv" else "messages/s"
        print(
            f"{name:8s} median {r['rate_median']:10.0f} {unit}, p99 (slow) "
            f"{r['rate_p99_slow']:10.0f} {unit}; {r['seconds_median']:.3f} s per export, "
            f"{r['megabytes']:.1f} MB"
        )


if __name__ == "__main__":
    main()
