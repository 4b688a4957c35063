"""Comparison report of closed-loop runs: logs, ``metrics.json``, PNG plots and one HTML page.

Runs of different kinds — joint, free-space, contact (:func:`~roboctl.experiments.metrics.run_kind`)
— are never ranked against each other: each kind is ranked by its own metric
(:func:`~roboctl.experiments.metrics.ranking_metric`) and has its own metrics table, so no
table puts a joint run beside a task run or a contact run beside a free-space one.

The HTML page is self-contained but for the run videos: the plots are embedded as base64
``data:`` URIs, the stylesheet is inline, and nothing loads from the network (a
Content-Security-Policy forbids it). Videos, when given, are copied into ``videos/`` beside
the page and played from there (``media-src 'self'``); with several, one inline script (allowed
by its hash only) drives every ``<video>`` from one play/pause button and one seek bar.
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
import logging
import math
import re
import shutil
from collections.abc import Callable, Mapping
from dataclasses import fields
from pathlib import Path
from typing import NamedTuple

import numpy as np

from roboctl.errors import DimensionMismatch
from roboctl.experiments import plots
from roboctl.experiments.metrics import (
    METRIC_LABELS,
    Metrics,
    RunKind,
    ToolTracking,
    ranked_name,
    ranking_metric,
    run_kind,
    summarize,
    tool_tracking,
)
from roboctl.experiments.outputs import file_stem
from roboctl.models.robot_model import RobotModel
from roboctl.runtime.run_log import RunLog

_LOGGER = logging.getLogger(__name__)

#: Metrics where lower is not simply better (no "best" highlight): settings, targets, flags.
_UNRANKED = frozenset(
    {
        "max_normal_force_n",
        "target_force_n",
        "control_period_us",
        "compute_exceeds_period",
        "duration_s",
        "steps",
        "realtime_factor",
        "learning_trials",
    }
)
#: Run settings shown in the runs table, with their labels (the rest are metrics).
_SETTINGS = (
    ("controller_name", "controller"),
    ("controller", "class"),
    ("plant", "plant"),
    ("estimator", "estimator"),
    ("task", "task"),
)
#: Heading of each kind's ranking.
_KIND_TITLES = {
    RunKind.JOINT: "Joint-space runs",
    RunKind.FREE_SPACE: "Free-space task runs",
    RunKind.CONTACT: "Contact task runs",
}
#: Wrench magnitudes [N, N·m] below this count as "no contact force in this run".
_WRENCH_FLOOR = 1e-9
#: Folder beside the page that holds the run videos.
VIDEO_FOLDER = "videos"
#: Row labels the report words more precisely than the metric's short label.
_ROW_LABELS = {
    "settling_time_s": "settling time after the reference stops (±2 % of the step) [s]",
}
#: How the settling time is measured, said under every table that shows one.
SETTLING_NOTE = (
    "Settling time: from the tick the joint reference stops moving until every moving joint "
    "stays within ±2 % of its step (the move from the first position to the final reference). "
    "“0 (in band on arrival)”: the arm was already inside that band when the reference came "
    "to rest — it tracked the move that closely; “not settled”: still outside at the end of "
    "the run; “—”: not a step-like joint run (a task-space run, or a reference that never "
    "holds still for the last 10 % of the run)."
)


class Ranking(NamedTuple):
    """The runs of one kind, best first.

    Attributes:
        kind: What the runs tracked.
        metric: The :class:`Metrics` field they are ranked by (lowest first).
        order: Run names, best first; runs without a finite value of ``metric`` come last.
    """

    kind: RunKind
    metric: str
    order: tuple[str, ...]


def write_report(
    out_dir: str | Path,
    runs: Mapping[str, RunLog],
    model: RobotModel,
    *,
    title: str,
    metrics: Mapping[str, Metrics] | None = None,
    save_logs: bool = True,
    videos: Mapping[str, Path] | None = None,
) -> Path:
    """Write a comparison report of ``runs`` into ``out_dir`` and return the HTML page's path.

    Written files: ``<run>.npz`` per run (:meth:`RunLog.save`; the name made file-safe; only
    with ``save_logs``),
    ``metrics.json`` (``{run: Metrics.to_dict()}``), the PNG plots — ``joint_error.png``
    (joint-space runs), ``cartesian_error.png`` and ``cartesian_path.png`` (task-space runs),
    ``torques.png``, ``forces.png`` (runs with a contact force) — ``videos/<run>.mp4`` per
    run given in ``videos``, and ``report.html``, which ranks each kind of run by its own
    metric, warns of every run whose p99 compute time exceeds its control period (above the
    page and as a row of its table), and embeds the videos beside the plots (several in a
    grid played in step by one control).

    Args:
        out_dir: Folder to write into (created if missing; files of the same names are
            replaced).
        runs: The runs by display name, all of the robot ``model`` describes.
        model: The robot model, for tool poses and joint limits.
        title: Heading of the report.
        metrics: Precomputed metrics by run name; by default :func:`summarize`
            ``(log, model)`` for each run.
        save_logs: Save each run's log beside the page; False when the logs are already
            written elsewhere (a combined page over reports that hold them).
        videos: A rendered video (MP4) per run name, for some or all of the runs; each is
            copied into ``out_dir/videos/`` (left as it is if already there).

    Raises:
        ValueError: If there are no runs, two names map to the same file name, ``metrics``
            does not name exactly the runs, or ``videos`` names another run or a missing
            file.
        DimensionMismatch: If a run has another number of joints than the model.
    """
    if not runs:
        raise ValueError("write_report needs at least one run; pass {name: RunLog}")
    for name, log in runs.items():
        if log.q.shape[1] != model.dof:
            raise DimensionMismatch(f"run {name!r} q", (log.steps, model.dof), log.q.shape)
    stems = _file_stems(runs)
    if metrics is None:
        metrics = {name: summarize(log, model) for name, log in runs.items()}
    elif set(metrics) != set(runs):
        raise ValueError(
            f"metrics must name exactly the runs {sorted(runs)}, got {sorted(metrics)}"
        )
    videos = _check_videos(videos or {}, runs)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    embedded = _copy_videos(out, videos, stems)
    if save_logs:
        for name, log in runs.items():
            log.save(out / f"{stems[name]}.npz")
    (out / "metrics.json").write_text(
        json.dumps({name: metrics[name].to_dict() for name in runs}, indent=2, allow_nan=False)
    )
    figures = _write_plots(out, runs, model)
    page = _render_html(title, model, runs, metrics, figures, save_logs, embedded)
    path = out / "report.html"
    path.write_text(page, encoding="utf-8")
    _LOGGER.info("wrote report of %d runs to %s", len(runs), path)
    return path


def rankings(runs: Mapping[str, RunLog], metrics: Mapping[str, Metrics]) -> tuple[Ranking, ...]:
    """One :class:`Ranking` per kind of run present (joint, free space, contact, in that
    order), each by its kind's :func:`ranking_metric`; runs with equal values keep their given
    order.

    Raises:
        ValueError: If ``metrics`` does not name exactly the runs.
    """
    if set(metrics) != set(runs):
        raise ValueError(
            f"metrics must name exactly the runs {sorted(runs)}, got {sorted(metrics)}"
        )
    kinds = {name: run_kind(log) for name, log in runs.items()}
    result = []
    for kind in RunKind:
        names = [name for name in runs if kinds[name] is kind]
        if not names:
            continue
        metric = ranking_metric(kind)

        def score(name: str, metric: str = metric) -> tuple[bool, float]:
            value = getattr(metrics[name], metric)
            missing = value is None or not math.isfinite(value)
            return missing, 0.0 if missing else float(value)

        result.append(Ranking(kind, metric, tuple(sorted(names, key=score))))
    return tuple(result)


def compute_time_warnings(metrics: Mapping[str, Metrics]) -> list[str]:
    """One line per run whose p99 compute time exceeds its control period, e.g. ``"ilc:
    p99 compute 1520 µs exceeds the control period 1000 µs"``."""
    return [
        f"{name}: p99 compute {m.compute_time_us_p99:.4g} µs exceeds the control period "
        f"{m.control_period_us:.4g} µs"
        for name, m in metrics.items()
        if m.compute_exceeds_period and m.control_period_us is not None
    ]


def _check_videos(videos: Mapping[str, Path], runs: Mapping[str, RunLog]) -> dict[str, Path]:
    unknown = sorted(set(videos) - set(runs))
    if unknown:
        raise ValueError(
            f"videos name runs that are not in the report: {unknown}; "
            f"key each video by one of the run names {sorted(runs)}"
        )
    checked = {name: Path(path) for name, path in videos.items()}
    for name, path in checked.items():
        if not path.is_file():
            raise ValueError(
                f"video of run {name!r} not found at {path}; render it first or leave it out"
            )
    return checked


def _copy_videos(out: Path, videos: Mapping[str, Path], stems: Mapping[str, str]) -> dict[str, str]:
    """Copy each video into ``out/videos``; return each run's page-relative video path."""
    if not videos:
        return {}
    folder = out / VIDEO_FOLDER
    folder.mkdir(exist_ok=True)
    relative = {}
    for name, source in videos.items():
        target = folder / f"{stems[name]}{source.suffix.lower() or '.mp4'}"
        if not (target.exists() and target.samefile(source)):
            shutil.copyfile(source, target)
        relative[name] = f"{VIDEO_FOLDER}/{target.name}"
    return relative


def _file_stems(runs: Mapping[str, RunLog]) -> dict[str, str]:
    stems: dict[str, str] = {}
    for name in runs:
        stem = file_stem(name)
        clash = [other for other, s in stems.items() if s == stem]
        if clash:
            raise ValueError(
                f"runs {clash[0]!r} and {name!r} would both be saved as {stem}.npz; "
                "rename one of them"
            )
        stems[name] = stem
    return stems


def _write_plots(
    out: Path, runs: Mapping[str, RunLog], model: RobotModel
) -> list[tuple[Path, str]]:
    """Write the applicable plots; return (path, caption) pairs in page order."""
    colors = {name: plots.color_of(i) for i, name in enumerate(runs)}
    figures: list[tuple[Path, str]] = []
    joint_runs = {name: log for name, log in runs.items() if not log.has_task}
    if joint_runs:
        path = plots.plot_joint_errors(
            joint_runs, out / "joint_error.png", colors=[colors[n] for n in joint_runs]
        )
        figures.append((path, "Joint tracking error q_ref − q of the joint-space runs [mrad]."))
    task_runs: dict[str, tuple[RunLog, ToolTracking]] = {
        name: (log, tool_tracking(log, model)) for name, log in runs.items() if log.has_task
    }
    if task_runs:
        task_colors = [colors[n] for n in task_runs]
        path = plots.plot_cartesian_errors(
            task_runs, out / "cartesian_error.png", colors=task_colors
        )
        figures.append(
            (
                path,
                "Tool position error [mm] as the metrics count it — while a contact normal is "
                "set, only its part along the surface (the normal direction is "
                "force-controlled) — and orientation error [deg] of the task runs.",
            )
        )
        path = plots.plot_cartesian_paths(task_runs, out / "cartesian_path.png", colors=task_colors)
        figures.append((path, "Tool path in the world frame [m]; dashed: the reference."))
    path = plots.plot_torques(
        runs, out / "torques.png", colors=list(colors.values()), torque_max=model.limits.torque_max
    )
    figures.append(
        (
            path,
            "Applied joint torques [N·m], each panel scaled to the data; dotted: the torque "
            "limits where they fall within it (otherwise named in the panel's corner).",
        )
    )
    contact_runs = {
        name: log
        for name, log in runs.items()
        if np.isfinite(log.wrench).all() and np.abs(log.wrench).max() > _WRENCH_FLOOR
    }
    if contact_runs:
        path = plots.plot_forces(
            contact_runs, out / "forces.png", colors=[colors[n] for n in contact_runs]
        )
        figures.append(
            (
                path,
                "True contact force on the tool along the contact normal [N]; dashed: the "
                "normal force the task reference asked for (the target the force error is "
                "measured against). Below: the force along the surface [N].",
            )
        )
    return figures


#: The report pages' stylesheet (inline: a page is one self-contained file).
STYLESHEET = """
:root { color-scheme: light; }
* { box-sizing: border-box; }
body { margin: 0; background: #f5f6f8; color: #1d2433;
  font: 14px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial,
  sans-serif; }
main { max-width: 1400px; margin: 0 auto; padding: 32px 24px 48px; }
h1 { font-size: 24px; margin: 0 0 4px; }
h2 { font-size: 16px; margin: 0 0 12px; }
.sub, figcaption, .note { color: #5b6577; }
.sub { margin: 0; }
section { background: #fff; border: 1px solid #e2e5ea; border-radius: 8px;
  padding: 20px 24px; margin-top: 24px; }
.table-wrap { overflow-x: auto; }
table { border-collapse: collapse; width: 100%; font-size: 12px;
  font-variant-numeric: tabular-nums; }
th, td { padding: 4px 6px; border-bottom: 1px solid #eef0f3; text-align: right;
  overflow-wrap: anywhere; vertical-align: top; }
th:first-child, td:first-child { text-align: left; }
th[scope="row"] { font-weight: 500; min-width: 10em; }
thead th { background: #f0f2f5; font-weight: 600; vertical-align: bottom; }
.unit { display: block; color: #7a8496; font-weight: 400; font-size: 11px; }
tbody tr:hover { background: #fafbfc; }
td.best { background: #e6f4e9; color: #17612a; font-weight: 600; }
tr.warning-row th, tr.warning-row td { background: #fff4e5; color: #7a4b00; }
tr.warning-row td.over { font-weight: 600; }
.rank { color: #7a8496; font-weight: 400; }
.swatch { display: inline-block; width: 10px; height: 10px; border-radius: 2px;
  margin-right: 6px; vertical-align: baseline; }
figure { margin: 0 0 28px; }
figure:last-child { margin-bottom: 0; }
img { display: block; width: 100%; height: auto; border: 1px solid #eef0f3; border-radius: 4px; }
figcaption { font-size: 13px; margin-top: 6px; }
.note { font-size: 13px; margin: 10px 0 0; }
.warning { background: #fff4e5; border: 1px solid #f0c36d; color: #7a4b00;
  border-radius: 6px; padding: 8px 12px; margin: 8px 0 0; }
h3 { font-size: 14px; margin: 16px 0 6px; }
h3:first-of-type { margin-top: 0; }
ol { margin: 0; padding-left: 24px; }
.video-grid { display: grid; gap: 16px;
  grid-template-columns: repeat(auto-fill, minmax(min(320px, 100%), 1fr)); }
.video-grid figure { margin: 0; }
video { display: block; width: 100%; height: auto; background: #000; border-radius: 4px; }
.sync { display: flex; align-items: center; gap: 12px; margin: 0 0 14px; }
.sync input { flex: 1; }
.sync button { font: inherit; padding: 4px 14px; }
footer { color: #7a8496; font-size: 12px; margin-top: 24px; }
@media (max-width: 700px) {
  main { padding: 16px 8px 32px; }
  section { padding: 12px; }
  th, td { padding: 3px 4px; }
}
"""
# Nothing but inline styles and data: images may load; the page cannot reach the network.
#: What a report page may load: nothing but its own inline style and embedded images.
CONTENT_SECURITY_POLICY = "default-src 'none'; img-src data:; style-src 'unsafe-inline'"
#: One play/pause button and one seek bar drive every video: the longest sets the time scale,
#: and a shorter one holds its last frame once the time passes its end.
_SYNC_SCRIPT = """
(() => {
  const videos = Array.from(document.querySelectorAll("video[data-sync]"));
  const play = document.getElementById("sync-play");
  const seek = document.getElementById("sync-seek");
  const clock = document.getElementById("sync-time");
  if (!videos.length || !play || !seek || !clock) return;
  const longest = () => Math.max(0, ...videos.map((v) => v.duration || 0));
  const now = () => Math.max(0, ...videos.map((v) => v.currentTime || 0));
  const show = () => {
    const end = longest();
    clock.textContent = now().toFixed(2) + " / " + end.toFixed(2) + " s";
    if (end > 0) seek.value = String(Math.round(1000 * now() / end));
  };
  const setAll = (t) => videos.forEach((v) => { v.currentTime = Math.min(t, v.duration || 0); });
  let playing = false;
  const pauseAll = () => { playing = false; videos.forEach((v) => v.pause()); };
  play.addEventListener("click", () => {
    if (playing) { pauseAll(); }
    else {
      if (videos.every((v) => v.ended)) setAll(0);
      playing = true;
      videos.forEach((v) => { if (!v.ended) v.play(); });
    }
    play.textContent = playing ? "Pause all" : "Play all";
  });
  seek.addEventListener("input", () => {
    setAll(Number(seek.value) / 1000 * longest());
    show();
  });
  videos.forEach((v) => {
    v.addEventListener("timeupdate", show);
    v.addEventListener("loadedmetadata", show);
    v.addEventListener("ended", () => {
      if (videos.every((w) => w.ended)) { pauseAll(); play.textContent = "Play all"; }
    });
  });
  show();
})();
"""


def _render_html(
    title: str,
    model: RobotModel,
    runs: Mapping[str, RunLog],
    metrics: Mapping[str, Metrics],
    figures: list[tuple[Path, str]],
    save_logs: bool = True,
    videos: Mapping[str, str] | None = None,
) -> str:
    videos = videos or {}
    ranked = rankings(runs, metrics)
    logs_note = " and one .npz log per run" if save_logs else " (the run logs are kept elsewhere)"
    colors = {name: plots.color_of(i) for i, name in enumerate(runs)}
    esc = html.escape
    # Columns grouped by kind, best first within each; a rank is only ever within a kind.
    order = [name for r in ranked for name in r.order]
    rank_of = {name: i + 1 for r in ranked for i, name in enumerate(r.order)}

    def swatch(name: str) -> str:
        return f'<span class="swatch" style="background:{colors[name]}"></span>'

    def run_header(name: str, ranked_header: bool = True) -> str:
        rank = f' <span class="rank">#{rank_of[name]}</span>' if ranked_header else ""
        shown = _breakable(_shown_name(name, metrics[name]))
        return f'<th scope="col">{swatch(name)}{shown}{rank}</th>'

    metric_tables = "\n".join(_metrics_table(r, runs, metrics, run_header) for r in ranked)
    settings_rows = []
    for meta_key, label in _SETTINGS:
        if not any(meta_key in runs[name].metadata for name in order):
            continue
        row = "".join(
            f"<td>{esc(_format_setting(runs[name].metadata.get(meta_key)))}</td>" for name in order
        )
        settings_rows.append(f'<tr><th scope="row">{esc(label)}</th>{row}</tr>')
    ranking_blocks = "\n".join(
        f"<h3>{esc(_KIND_TITLES[r.kind])}, by {esc(METRIC_LABELS[r.metric])}, lowest first</h3>"
        "<ol>"
        + "".join(
            f"<li>{esc(_shown_name(name, metrics[name]))}: "
            f"{_format(r.metric, getattr(metrics[name], r.metric))}</li>"
            for name in r.order
        )
        + "</ol>"
        for r in ranked
    )
    warnings = "\n".join(
        f'<p class="warning">⚠ {esc(line)}: it could not keep this rate in real time on this '
        "machine.</p>"
        for line in compute_time_warnings(metrics)
    )
    learning_note = (
        '<p class="note">“(trial N)”: an iterative-learning run, the N-th repetition of the '
        "same motion; it learned from the repetitions before it.</p>\n"
        if any(m.learning_trials is not None for m in metrics.values())
        else ""
    )
    settling_note = (
        f'<p class="note">{esc(SETTLING_NOTE)}</p>\n'
        if any(m.settling_time_s is not None for m in metrics.values())
        else ""
    )
    kind_cells = "".join(
        f'<th scope="colgroup" colspan="{len(r.order)}">{esc(r.kind.value)}</th>' for r in ranked
    )
    runs_section = (
        f"""<section>
<h2>Runs</h2>
<div class="table-wrap"><table>
<thead><tr><th scope="col">kind</th>{kind_cells}</tr>
<tr><th scope="col">run</th>{"".join(run_header(name, False) for name in order)}</tr></thead>
<tbody>
{"".join(settings_rows)}
</tbody>
</table></div>
</section>
"""
        if settings_rows
        else ""
    )
    plural = "s" if len(runs) != 1 else ""
    figure_blocks = "\n".join(
        f'<figure><img src="data:image/png;base64,{embedded_png(path)}" '
        f'alt="{esc(caption)}"><figcaption>{esc(caption)}</figcaption></figure>'
        for path, caption in figures
    )
    video_section = _video_section([n for n in order if n in videos], videos, metrics, swatch)
    policy = CONTENT_SECURITY_POLICY
    script = ""
    if videos:
        policy += "; media-src 'self'"
        if len(videos) > 1:
            digest = base64.b64encode(hashlib.sha256(_SYNC_SCRIPT.encode()).digest()).decode()
            policy += f"; script-src 'sha256-{digest}'"
            script = f"<script>{_SYNC_SCRIPT}</script>\n"
    files = ", ".join(
        esc(name)
        for name in (
            "report.html",
            "metrics.json",
            *(p.name for p, _ in figures),
            *(videos[n] for n in order if n in videos),
        )
    )
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{policy}">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{esc(title)}</title>
<style>{STYLESHEET}</style>
</head>
<body>
<main>
<header>
<h1>{esc(title)}</h1>
<p class="sub">{esc(model.name)} · {model.dof} joints · {len(runs)} run{plural}
 · each kind of run ranked by its own metric, never against another kind</p>
{warnings}
</header>
<section>
<h2>Ranking</h2>
{ranking_blocks}
{learning_note}</section>
<section>
<h2>Metrics</h2>
{metric_tables}
<p class="note">One table per kind of run, columns ordered by rank; the best value of each row
is highlighted. All errors are on the true state. “—”: not applicable to that run.</p>
{settling_note}</section>
{runs_section}{video_section}<section>
<h2>Plots</h2>
{figure_blocks}
</section>
<footer>Written by roboctl. Files alongside: {files}{logs_note}.</footer>
</main>
{script}</body>
</html>
"""


def _metrics_table(
    ranking: Ranking,
    runs: Mapping[str, RunLog],
    metrics: Mapping[str, Metrics],
    run_header: Callable[[str], str],
) -> str:
    """The metrics table of one kind of run: its runs only, best first."""
    names = list(ranking.order)
    present = [
        f.name
        for f in fields(Metrics)
        if any(getattr(metrics[n], f.name) is not None for n in names)
    ]
    rows = [_compute_warning_row(names, metrics)]
    for field_name in present:
        best = set() if field_name in _UNRANKED else _best_of(field_name, names, metrics)
        cells = ""
        for name in names:
            css = ' class="best"' if name in best else ""
            cells += f"<td{css}>{_format(field_name, getattr(metrics[name], field_name))}</td>"
        rows.append(f'<tr><th scope="row">{_row_label(field_name)}</th>{cells}</tr>')
    return f"""<h3>{html.escape(_KIND_TITLES[ranking.kind])}</h3>
<div class="table-wrap"><table>
<thead><tr><th scope="col">metric</th>{"".join(run_header(name) for name in names)}</tr></thead>
<tbody>
{"".join(rows)}
</tbody>
</table></div>"""


def _compute_warning_row(names: list[str], metrics: Mapping[str, Metrics]) -> str:
    """A highlighted first row when some run's p99 compute time exceeds its control period;
    empty when none does."""
    if not any(metrics[name].compute_exceeds_period for name in names):
        return ""
    cells = []
    for name in names:
        m = metrics[name]
        if m.compute_exceeds_period and m.control_period_us is not None:
            cells.append(
                f'<td class="over">⚠ {m.compute_time_us_p99:.4g} µs &gt; '
                f"{m.control_period_us:.4g} µs</td>"
            )
        else:
            cells.append("<td>within</td>" if m.control_period_us is not None else "<td>—</td>")
    label = '⚠ p99 compute time over the control period<span class="unit">[µs]</span>'
    return f'<tr class="warning-row"><th scope="row">{label}</th>{"".join(cells)}</tr>'


def _shown_name(name: str, metrics: Metrics) -> str:
    """:func:`ranked_name`, unless the name already says its trial (``"ilc (trial 5) (joint)"``
    from a comparison's labels): a trial is disclosed once."""
    if metrics.learning_trials is not None and f"(trial {metrics.learning_trials})" in name:
        return name
    return ranked_name(name, metrics)


def _breakable(name: str) -> str:
    """``name`` escaped, with a line-break opportunity after each ``_``, so that a narrow
    column wraps ``computed_torque`` as ``computed_ / torque`` rather than mid-word."""
    return "_<wbr>".join(html.escape(part) for part in name.split("_"))


def _row_label(field_name: str) -> str:
    """A metric's row label, its unit on a line of its own so that the column stays narrow."""
    label = _ROW_LABELS.get(field_name, METRIC_LABELS[field_name])
    match = re.fullmatch(r"(.*?)\s*(\[[^\]]*\])", label)
    if match is None:
        return html.escape(label)
    name, unit = match.groups()
    return f'{html.escape(name)}<span class="unit">{html.escape(unit)}</span>'


def _video_section(
    names: list[str],
    videos: Mapping[str, str],
    metrics: Mapping[str, Metrics],
    swatch: Callable[[str], str],
) -> str:
    if not names:
        return ""
    esc = html.escape
    sync = len(names) > 1
    blocks = "\n".join(
        f'<figure><video src="{esc(videos[name])}" controls muted playsinline preload="auto"'
        f"{' data-sync' if sync else ''}></video>"
        f"<figcaption>{swatch(name)}{esc(_shown_name(name, metrics[name]))} · "
        f"{metrics[name].duration_s:.4g} s</figcaption></figure>"
        for name in names
    )
    controls = (
        '<div class="sync"><button type="button" id="sync-play">Play all</button>'
        '<input type="range" id="sync-seek" min="0" max="1000" value="0" '
        'aria-label="time in every video"><span id="sync-time">0.00 s</span></div>\n'
        if sync
        else ""
    )
    note = (
        "The videos play in step: one button and one seek bar drive them all; a shorter run "
        "holds its last frame."
        if sync
        else "Rendered from the logged states after the run."
    )
    return f"""<section>
<h2>Video{"s" if sync else ""}</h2>
{controls}<div class="video-grid">
{blocks}
</div>
<p class="note">{note}</p>
</section>
"""


def _best_of(field_name: str, names: list[str], metrics: Mapping[str, Metrics]) -> set[str]:
    """The runs of one kind with the lowest finite value of ``field_name``; none when there is
    nothing to tell apart (a single run, or every run of the kind equal)."""
    values = {name: getattr(metrics[name], field_name) for name in names}
    finite = {n: v for n, v in values.items() if v is not None and math.isfinite(v)}
    if len(names) < 2 or (len(finite) == len(names) and len(set(finite.values())) < 2):
        return set()
    lowest = min(finite.values(), default=None)
    return {n for n, v in finite.items() if v == lowest}


def _format(field_name: str, value: float | None) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if math.isinf(value):
        return "not settled" if field_name == "settling_time_s" else "∞"
    if field_name == "settling_time_s" and value == 0.0:
        return "0 (in band on arrival)"  # see SETTLING_NOTE: not a missing value
    return f"{value:.4g}"


def _format_setting(value: object) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def embedded_png(path: Path) -> str:
    """The PNG at ``path`` as base64 text, for a ``data:`` image the page carries itself."""
    return base64.b64encode(path.read_bytes()).decode("ascii")
