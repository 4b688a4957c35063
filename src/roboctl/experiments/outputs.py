"""What a run writes besides its metrics: a video and its log in the formats of the field.

Everything here works from the finished run's log, after the run, never on its control loop.
``[output]`` in a scenario (:class:`~roboctl.experiments.scenario.OutputSettings`) says what;
``roboctl run --out DIR`` says where.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

from roboctl.experiments.scenario import OutputSettings, Scenario
from roboctl.models.robot_model import RobotModel
from roboctl.plants.contact import ContactSurface
from roboctl.runtime.run_log import RunLog


class RunOutputs(NamedTuple):
    """The files one run's outputs went to.

    Attributes:
        video: The MP4, or ``None`` without a video.
        logs: Log format name → the file or folder written.
    """

    video: Path | None
    logs: dict[str, Path]


def write_outputs(
    out_dir: str | Path,
    name: str,
    log: RunLog,
    scenario: Scenario,
    *,
    model: RobotModel,
    environment: Sequence[ContactSurface] = (),
    video_path: str | Path | None = None,
) -> RunOutputs:
    """Write the video and the log formats ``scenario.output`` asks for.

    Args:
        out_dir: The run's folder (``roboctl run --out``).
        name: The run's name (file names are made from it).
        log: The finished run.
        scenario: The scenario it ran (its ``[output]`` section and its robot).
        model: The controller's model of the robot (the link frames the logs carry).
        environment: The contact surfaces of the run, drawn in the video.
        video_path: Where the video goes (default: ``<out_dir>/<name>.mp4``).
    """
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    stem = file_stem(name)
    output: OutputSettings = scenario.output
    video = None
    if output.video:
        from roboctl.rendering import render_video

        video = render_video(
            log,
            scenario.robot.description(),
            Path(video_path) if video_path is not None else folder / f"{stem}.mp4",
            fps=output.fps,
            width=output.width,
            height=output.height,
            environment=environment,
        )
    logs: dict[str, Path] = {}
    if output.formats:
        from roboctl.logs import default_path, export_log, parse_format

        for text in output.formats:
            fmt = parse_format(text)
            target = default_path(folder / f"{stem}.npz", fmt)
            logs[fmt.value] = export_log(log, target, fmt, model=model)
    return RunOutputs(video, logs)


def file_stem(name: str) -> str:
    """A file-safe form of a run name."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "run"
