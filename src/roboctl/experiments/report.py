"""Comparison report of closed-loop runs: logs, ``metrics.json``, PNG plots and one HTML page.

Runs of different kinds — joint, free-space, contact (:func:`~roboctl.experiments.metrics.run_kind`)
— are never ranked against each other: each kind is ranked by its own metric
(:func:`~roboctl.experiments.metrics.ranking_metric`), and the table groups the columns by kind.

The HTML page is self-contained: the plots are embedded as base64 ``data:`` URIs, the
stylesheet is inline, and nothing loads from anywhere else (no scripts, fonts or CSS from the
network; a Content-Security-Policy forbids it), so the page opens offline and can be mailed
or archived as one file.
"""

from __future__ import annotations

import base64
import html
import json
import logging
import math
import re
from collections.abc import Mapping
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
) -> Path:
    """Write a comparison report of ``runs`` into ``out_dir`` and return the HTML page's path.

    Written files: ``<run>.npz`` per run (:meth:`RunLog.save`; the name made file-safe; only
    with ``save_logs``),
    ``metrics.json`` (``{run: Metrics.to_dict()}``), the PNG plots — ``joint_error.png``
    (joint-space runs), ``cartesian_error.png`` and ``cartesian_path.png`` (task-space runs),
    ``torques.png``, ``forces.png`` (runs with a contact force) — and ``report.html``, which
    ranks each kind of run by its own metric and warns of every run whose p99 compute time
    exceeds its control period.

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

    Raises:
        ValueError: If there are no runs, two names map to the same file name, or
            ``metrics`` does not name exactly the runs.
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
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if save_logs:
        for name, log in runs.items():
            log.save(out / f"{stems[name]}.npz")
    (out / "metrics.json").write_text(
        json.dumps({name: metrics[name].to_dict() for name in runs}, indent=2, allow_nan=False)
    )
    figures = _write_plots(out, runs, model)
    page = _render_html(title, model, runs, metrics, figures, save_logs)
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


def _file_stems(runs: Mapping[str, RunLog]) -> dict[str, str]:
    stems: dict[str, str] = {}
    for name in runs:
        stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "run"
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
                "Tool position error [mm] (full 3-D; for contact runs the metrics count only "
                "the part in the surface plane) and orientation error [deg] of the task runs.",
            )
        )
        path = plots.plot_cartesian_paths(task_runs, out / "cartesian_path.png", colors=task_colors)
        figures.append((path, "Tool path in the world frame [m]; dashed: the reference."))
    path = plots.plot_torques(
        runs, out / "torques.png", colors=list(colors.values()), torque_max=model.limits.torque_max
    )
    figures.append((path, "Applied joint torques [N·m]; dotted: the torque limits."))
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
                "True contact force on the tool, world axes [N]; dashed: the force the task "
                "reference asked for.",
            )
        )
    return figures


_STYLESHEET = """
:root { color-scheme: light; }
* { box-sizing: border-box; }
body { margin: 0; background: #f5f6f8; color: #1d2433;
  font: 14px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial,
  sans-serif; }
main { max-width: 1100px; margin: 0 auto; padding: 32px 24px 48px; }
h1 { font-size: 24px; margin: 0 0 4px; }
h2 { font-size: 16px; margin: 0 0 12px; }
.sub, figcaption, .note { color: #5b6577; }
.sub { margin: 0; }
section { background: #fff; border: 1px solid #e2e5ea; border-radius: 8px;
  padding: 20px 24px; margin-top: 24px; }
.table-wrap { overflow-x: auto; }
table { border-collapse: collapse; width: 100%; font-variant-numeric: tabular-nums; }
th, td { padding: 6px 10px; border-bottom: 1px solid #eef0f3; text-align: right;
  white-space: nowrap; }
th:first-child, td:first-child { text-align: left; }
thead th { background: #f0f2f5; font-weight: 600; }
thead th[scope="colgroup"] { text-align: center; border-left: 2px solid #fff; }
tbody tr:hover { background: #fafbfc; }
td.best { background: #e6f4e9; color: #17612a; font-weight: 600; }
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
footer { color: #7a8496; font-size: 12px; margin-top: 24px; }
"""
# Nothing but inline styles and data: images may load; the page cannot reach the network.
_CSP = "default-src 'none'; img-src data:; style-src 'unsafe-inline'"


def _render_html(
    title: str,
    model: RobotModel,
    runs: Mapping[str, RunLog],
    metrics: Mapping[str, Metrics],
    figures: list[tuple[Path, str]],
    save_logs: bool = True,
) -> str:
    ranked = rankings(runs, metrics)
    logs_note = " and one .npz log per run" if save_logs else " (the run logs are kept elsewhere)"
    colors = {name: plots.color_of(i) for i, name in enumerate(runs)}
    esc = html.escape
    # Columns grouped by kind, best first within each; a rank is only ever within a kind.
    order = [name for r in ranked for name in r.order]
    rank_of = {name: i + 1 for r in ranked for i, name in enumerate(r.order)}
    groups = [list(r.order) for r in ranked]

    def run_header(name: str) -> str:
        swatch = f'<span class="swatch" style="background:{colors[name]}"></span>'
        rank = f'<span class="rank">#{rank_of[name]}</span>'
        return f'<th scope="col">{swatch}{esc(ranked_name(name, metrics[name]))} {rank}</th>'

    kind_cells = "".join(
        f'<th scope="colgroup" colspan="{len(r.order)}">{esc(r.kind.value)}</th>' for r in ranked
    )
    header_rows = (
        f'<tr><th scope="col">kind</th>{kind_cells}</tr>'
        f'<tr><th scope="col">run</th>{"".join(run_header(name) for name in order)}</tr>'
    )
    metric_rows = []
    present = [
        f.name
        for f in fields(Metrics)
        if any(getattr(metrics[n], f.name) is not None for n in order)
    ]
    for field_name in present:
        best: set[str] = set()
        if field_name not in _UNRANKED:
            for group in groups:
                best |= _best_of(field_name, group, metrics)
        cells = []
        for name in order:
            css = ' class="best"' if name in best else ""
            cells.append(f"<td{css}>{_format(field_name, getattr(metrics[name], field_name))}</td>")
        metric_rows.append(
            f'<tr><th scope="row">{esc(METRIC_LABELS[field_name])}</th>{"".join(cells)}</tr>'
        )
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
            f"<li>{esc(ranked_name(name, metrics[name]))}: "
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
    runs_section = (
        f"""<section>
<h2>Runs</h2>
<div class="table-wrap"><table>
<thead>{header_rows}</thead>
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
        f'<figure><img src="data:image/png;base64,{_base64(path)}" '
        f'alt="{esc(caption)}"><figcaption>{esc(caption)}</figcaption></figure>'
        for path, caption in figures
    )
    files = ", ".join(
        esc(name) for name in ("report.html", "metrics.json", *(p.name for p, _ in figures))
    )
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{_CSP}">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{esc(title)}</title>
<style>{_STYLESHEET}</style>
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
<div class="table-wrap"><table>
<thead>{header_rows}</thead>
<tbody>
{"".join(metric_rows)}
</tbody>
</table></div>
<p class="note">Columns are grouped by kind and ordered by rank; the best value of each row
within a kind is highlighted. All errors are on the true state. “—”: not applicable to that
run.</p>
</section>
{runs_section}<section>
<h2>Plots</h2>
{figure_blocks}
</section>
<footer>Written by roboctl. Files alongside: {files}{logs_note}.</footer>
</main>
</body>
</html>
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
    return f"{value:.4g}"


def _format_setting(value: object) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _base64(path: Path) -> str:
    return base64.b64encode(path.read_bytes()).decode("ascii")
