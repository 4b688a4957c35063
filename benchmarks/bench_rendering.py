"""Rendering benchmark: the cost of one 640x480 frame, and of a whole 5 s run's video.

Run: python benchmarks/bench_rendering.py [--json] [--repeats N]

Rendering happens after a run, from its log; none of it is on the control loop's path.

(a) Per-frame cost: the panda's default 5 s run, every frame at 30 fps rendered to an array
    (pose, scene update, overlays, draw, read back), each call timed: median and p99.
(b) Video: ``render_video`` of the same run, 5 s at 30 fps (150 frames), 640x480, H.264
    through imageio-ffmpeg, scene building and context creation included: the median wall
    time of ``--repeats`` runs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from roboctl.experiments.scenario import Scenario, run_scenario
from roboctl.rendering import OffscreenRenderer, RenderScene, render_video, select_gl_backend
from roboctl.rendering.scene import frame_times, sample_frames


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--repeats", type=int, default=3, help="video renders to time")
    args = parser.parse_args()

    scenario = Scenario().with_overrides({"duration": 5.0})
    log = run_scenario(scenario).log
    description = scenario.robot.description()
    backend, _ = select_gl_backend()

    scene = RenderScene(description, log)
    frames = sample_frames(log, frame_times(log, 30.0))
    costs = []
    with OffscreenRenderer(scene, 640, 480) as renderer:
        renderer.render(frames[0])  # warm-up: first draw uploads the model's textures
        for frame in frames:
            start = time.perf_counter_ns()
            renderer.render(frame)
            costs.append((time.perf_counter_ns() - start) * 1e-6)
    per_frame = np.array(costs)

    walls = []
    with tempfile.TemporaryDirectory() as folder:
        for i in range(args.repeats):
            began = time.perf_counter()
            render_video(
                log, description, Path(folder) / f"run{i}.mp4", fps=30, width=640, height=480
            )
            walls.append(time.perf_counter() - began)
    results = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
        "gl_backend": backend,
        "frames": len(frames),
        "frame_ms_p50": float(np.median(per_frame)),
        "frame_ms_p99": float(np.percentile(per_frame, 99)),
        "video_5s_30fps_640x480_s_median": float(np.median(walls)),
        "video_repeats": args.repeats,
    }
    if args.json:
        print(json.dumps(results, indent=2))
        return
    print(f"OpenGL backend: {backend}; {results['machine']}")
    print(
        f"(a) one 640x480 frame: median {results['frame_ms_p50']:.1f} ms, "
        f"p99 {results['frame_ms_p99']:.1f} ms ({len(frames)} frames)"
    )
    print(
        f"(b) video of a 5 s run at 30 fps, 640x480: median "
        f"{results['video_5s_30fps_640x480_s_median']:.2f} s of {args.repeats}"
    )


if __name__ == "__main__":
    main()
