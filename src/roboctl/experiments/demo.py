"""``roboctl demo``: every registered law that fits the default Panda scenario, compared."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

from roboctl.experiments.advise import applicable_setups
from roboctl.experiments.compare import Comparison, compare
from roboctl.experiments.metrics import Metrics, summarize
from roboctl.experiments.outputs import file_stem
from roboctl.experiments.progress import Progress, SilentProgress, within
from roboctl.experiments.registry import CONTROLLERS
from roboctl.experiments.scenario import Scenario
from roboctl.runtime.run_log import RunLog

#: The demo's joint-space motion: the default quintic on the realistic plant with noisy
#: 20-bit encoders and a Kalman velocity filter, and an unknown 1 kg payload at the tool.
JOINT_SETUP = {
    "duration": 4.0,
    "plant.payload_kg": 1.0,
    "sensors.encoder_counts": 2**20,
    "estimator.velocity": "kalman",
}
#: Free-space tool motion (a 5 cm circle) and the press task on a 5e4 N/m table.
LINE_SETUP = {"duration": 4.0, "reference.task": "circle"}
PRESS_SETUP = {"duration": 5.0, "reference.task": "press", "sensors.ft_noise_n": 0.2}
#: Laws that cannot press on a surface (they hold a pose without a force target) are left out
#: of the press comparison; the rest of the task-space laws run both tasks.
FREE_SPACE_ONLY = ("osc",)


class DemoResult(NamedTuple):
    """The demo's three comparisons and where the reports were written.

    Attributes:
        comparisons: ``joint``, ``free space`` and ``contact`` comparisons.
        report: Path of the combined ``report.html`` (every run).
        group_reports: Per comparison, its own ``report.html``, ranked by its metric.
    """

    comparisons: Mapping[str, Comparison]
    report: Path
    group_reports: Mapping[str, Path]


#: The demo's videos: frame size [pixels] and rate [Hz], small enough that rendering the
#: eighteen runs takes seconds, large enough to watch the arm.
DEMO_VIDEO_SIZE = (480, 360)
DEMO_VIDEO_FPS = 20.0


def run_demo(
    out_dir: str | Path = "roboctl-demo",
    *,
    progress: Progress | None = None,
    video: bool = True,
) -> DemoResult:
    """Compare every registered law on the default Panda setups and write the reports: one
    per comparison (with the run logs and, with ``video``, each run's video beside its
    plots) and a combined page that links them.

    ``progress`` (by default silent) gets one batch: a step per run (``"joint: running
    pid"``) and one per report written.
    """
    joint_laws = [name for name, entry in CONTROLLERS.items() if not entry.task_space]
    joint_laws = [name for name in joint_laws if not CONTROLLERS[name].needs_artifact]
    task_laws = [name for name, entry in CONTROLLERS.items() if entry.task_space]
    press_laws = [name for name in task_laws if name not in FREE_SPACE_ONLY]
    base = Scenario()
    free = base.with_overrides(LINE_SETUP)
    # Laws that regulate a contact force (they need the table's normal and a force target)
    # sit the free-space task out; the rest of the task-space laws run both tasks.
    free_laws = [name for name, _ in applicable_setups(free)[0] if name in task_laws]
    groups = {
        "joint": (base.with_overrides(JOINT_SETUP), joint_laws),
        "free space": (free, free_laws),
        "contact": (base.with_overrides(PRESS_SETUP), press_laws),
    }
    progress = progress or SilentProgress()
    reports = len(groups) + 1
    progress.start(sum(len(laws) for _, laws in groups.values()) + reports, "demo")
    try:
        return _compare_and_report(Path(out_dir), base, groups, progress, video)
    finally:
        progress.done()


def _compare_and_report(
    out_dir: Path,
    base: Scenario,
    groups: Mapping[str, tuple[Scenario, list[str]]],
    progress: Progress,
    video: bool,
) -> DemoResult:
    from roboctl.experiments.report import write_report

    comparisons = {
        group: compare(scenario, laws, progress=within(progress, group))
        for group, (scenario, laws) in groups.items()
    }
    model = base.robot.description().build_model()
    runs: dict[str, RunLog] = {}
    metrics: dict[str, Metrics] = {}
    videos: dict[str, Path] = {}
    group_reports = {}
    for group, comparison in comparisons.items():
        group_runs = {entry.label: entry.log for entry in comparison.ranking}
        group_metrics = {name: summarize(log, model) for name, log in group_runs.items()}
        # One report per comparison, ranked by what matters there (joint error, tool error,
        # force error), with the logs; the combined page ranks each kind apart and links
        # the logs already written rather than writing them again.
        folder = out_dir / group.replace(" ", "_")
        group_videos = _videos(folder, groups[group][0], comparison) if video else {}
        progress.step(f"writing the {group} report")
        group_reports[group] = write_report(
            folder,
            group_runs,
            model,
            title=f"roboctl demo, {group}: every law that fits, on the Panda",
            metrics=group_metrics,
            videos=group_videos,
        )
        for name, log in group_runs.items():
            runs[f"{name} ({group})"] = log
            metrics[f"{name} ({group})"] = group_metrics[name]
            if name in group_videos:
                videos[f"{name} ({group})"] = group_videos[name]
    progress.step("writing the combined report")
    report = write_report(
        out_dir,
        runs,
        model,
        title="roboctl demo: every law on the Panda",
        metrics=metrics,
        save_logs=False,
        videos=videos,
    )
    return DemoResult(comparisons, report, group_reports)


def _videos(folder: Path, scenario: Scenario, comparison: Comparison) -> dict[str, Path]:
    """Each run's video in ``folder``, by run label (rendered from the logs, after the runs)."""
    from roboctl.experiments.compare import variant
    from roboctl.experiments.setup import build_setup
    from roboctl.rendering import render_video, setup_environment

    if not comparison.ranking:
        return {}
    # Every law of a comparison runs the same robot and task: one setup gives the surfaces.
    setup = build_setup(variant(scenario, comparison.ranking[0].controller))
    description = scenario.robot.description()
    environment = setup_environment(setup)
    return {
        entry.label: render_video(
            entry.log,
            description,
            folder / "videos" / f"{file_stem(entry.label)}.mp4",
            fps=DEMO_VIDEO_FPS,
            width=DEMO_VIDEO_SIZE[0],
            height=DEMO_VIDEO_SIZE[1],
            environment=environment,
        )
        for entry in comparison.ranking
    }
