"""Comparison report of closed-loop runs: logs, ``metrics.json``, PNG plots and one HTML page.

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

import numpy as np

from roboctl.errors import DimensionMismatch
from roboctl.experiments import plots
from roboctl.experiments.metrics import Metrics, ToolTracking, compute_metrics, tool_tracking
from roboctl.models.robot_model import RobotModel
from roboctl.runtime.run_log import RunLog

_LOGGER = logging.getLogger(__name__)

#: Label and unit of every :class:`Metrics` field, in table order.
METRIC_LABELS: dict[str, tuple[str, str]] = {
    "rms_joint_error_rad": ("RMS joint error", "rad"),
    "max_joint_error_rad": ("max joint error", "rad"),
    "itae_joint_error_rad_s2": ("ITAE joint error", "rad·s²"),
    "settling_time_s": ("settling time (2 %)", "s"),
    "overshoot_percent": ("overshoot", "%"),
    "rms_position_error_mm": ("RMS tool position error", "mm"),
    "max_position_error_mm": ("max tool position error", "mm"),
    "itae_position_error_mm_s2": ("ITAE tool position error", "mm·s²"),
    "rms_orientation_error_deg": ("RMS tool orientation error", "deg"),
    "max_orientation_error_deg": ("max tool orientation error", "deg"),
    "itae_orientation_error_deg_s2": ("ITAE tool orientation error", "deg·s²"),
    "rms_force_error_n": ("RMS normal-force error", "N"),
    "max_force_error_n": ("max normal-force error", "N"),
    "max_normal_force_n": ("max normal force", "N"),
    "rms_torque_nm": ("RMS torque", "N·m"),
    "max_abs_torque_nm": ("max |torque|", "N·m"),
    "max_torque_rate_nm_s": ("max torque rate", "N·m/s"),
    "rms_torque_rate_nm_s": ("RMS torque rate", "N·m/s"),
    "torque_variation_nm_s": ("chattering (torque variation)", "N·m/s"),
    "mechanical_energy_j": ("mechanical energy", "J"),
    "position_limit_ticks": ("ticks beyond position limits", "ticks"),
    "velocity_limit_ticks": ("ticks beyond velocity limits", "ticks"),
    "torque_limit_ticks": ("ticks beyond torque limits", "ticks"),
    "compute_time_p50_us": ("compute time p50", "µs"),
    "compute_time_p99_us": ("compute time p99", "µs"),
    "compute_time_max_us": ("compute time max", "µs"),
}
#: Runs are ranked (lowest first) by the first of these that every run has.
RANKING_METRICS = (
    "rms_position_error_mm",
    "rms_joint_error_rad",
    "rms_force_error_n",
    "rms_torque_nm",
)
#: Metrics where lower is not simply better (no "best" highlight).
_UNRANKED = frozenset({"max_normal_force_n"})
#: Run settings shown in the runs table, with their labels.
_SETTINGS = (
    ("controller_name", "controller"),
    ("controller", "class"),
    ("plant", "plant"),
    ("estimator", "estimator"),
    ("task", "task"),
    ("duration", "duration [s]"),
    ("control_period", "control period [s]"),
    ("realtime_factor", "real-time factor"),
)
#: Wrench magnitudes [N, N·m] below this count as "no contact force in this run".
_WRENCH_FLOOR = 1e-9


def write_report(
    out_dir: str | Path,
    runs: Mapping[str, RunLog],
    model: RobotModel,
    *,
    title: str,
    metrics: Mapping[str, Metrics] | None = None,
) -> Path:
    """Write a comparison report of ``runs`` into ``out_dir`` and return the HTML page's path.

    Written files: ``<run>.npz`` per run (:meth:`RunLog.save`; the name made file-safe),
    ``metrics.json`` (``{run: Metrics.to_dict()}``), the PNG plots — ``joint_error.png``
    (joint-space runs), ``cartesian_error.png`` and ``cartesian_path.png`` (task-space runs),
    ``torques.png``, ``forces.png`` (runs with a contact force) — and ``report.html``.

    Args:
        out_dir: Folder to write into (created if missing; files of the same names are
            replaced).
        runs: The runs by display name, all of the robot ``model`` describes.
        model: The robot model, for tool poses and joint limits.
        title: Heading of the report.
        metrics: Precomputed metrics by run name (e.g. with a force target); by default
            :func:`compute_metrics` ``(log, model)`` for each run.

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
        metrics = {name: compute_metrics(log, model) for name, log in runs.items()}
    elif set(metrics) != set(runs):
        raise ValueError(
            f"metrics must name exactly the runs {sorted(runs)}, got {sorted(metrics)}"
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name, log in runs.items():
        log.save(out / f"{stems[name]}.npz")
    (out / "metrics.json").write_text(
        json.dumps({name: metrics[name].to_dict() for name in runs}, indent=2, allow_nan=False)
    )
    figures = _write_plots(out, runs, model)
    page = _render_html(title, model, runs, metrics, figures)
    path = out / "report.html"
    path.write_text(page, encoding="utf-8")
    _LOGGER.info("wrote report of %d runs to %s", len(runs), path)
    return path


def ranking(metrics: Mapping[str, Metrics]) -> tuple[str, list[str]]:
    """The metric runs are ranked by (see ``RANKING_METRICS``) and the run names, best first.

    Runs with equal values keep their given order.
    """
    values = {name: m.to_dict() for name, m in metrics.items()}
    key = next(k for k in RANKING_METRICS if all(k in v for v in values.values()))
    return key, sorted(values, key=lambda name: values[name][key])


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
                "Tool position error [mm] (full 3-D; for contact runs the metrics may count "
                "only the part along the surface) and orientation error [deg] of the task runs.",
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
        figures.append((path, "True contact force on the tool, world axes [N]."))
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
tbody tr:hover { background: #fafbfc; }
td.best { background: #e6f4e9; color: #17612a; font-weight: 600; }
.unit { color: #7a8496; font-size: 12px; }
.rank { color: #7a8496; font-weight: 400; }
.swatch { display: inline-block; width: 10px; height: 10px; border-radius: 2px;
  margin-right: 6px; vertical-align: baseline; }
figure { margin: 0 0 28px; }
figure:last-child { margin-bottom: 0; }
img { display: block; width: 100%; height: auto; border: 1px solid #eef0f3; border-radius: 4px; }
figcaption { font-size: 13px; margin-top: 6px; }
.note { font-size: 13px; margin: 10px 0 0; }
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
) -> str:
    key, order = ranking(metrics)
    colors = {name: plots.color_of(i) for i, name in enumerate(runs)}
    esc = html.escape

    def run_header(name: str) -> str:
        swatch = f'<span class="swatch" style="background:{colors[name]}"></span>'
        rank = f'<span class="rank">#{order.index(name) + 1}</span>'
        return f'<th scope="col">{swatch}{esc(name)} {rank}</th>'

    header_cells = "".join(run_header(name) for name in order)
    metric_rows = []
    present = [
        f.name
        for f in fields(Metrics)
        if any(getattr(metrics[n], f.name) is not None for n in order)
    ]
    for field_name in present:
        label, unit = METRIC_LABELS[field_name]
        values = [getattr(metrics[name], field_name) for name in order]
        finite = [v for v in values if v is not None and math.isfinite(v)]
        best = min(finite) if finite and len(order) > 1 and field_name not in _UNRANKED else None
        cells = []
        for value in values:
            css = ' class="best"' if best is not None and value == best else ""
            cells.append(f"<td{css}>{_format(field_name, value)}</td>")
        metric_rows.append(
            f'<tr><th scope="row">{esc(label)} <span class="unit">[{esc(unit)}]</span></th>'
            f"{''.join(cells)}</tr>"
        )
    settings_rows = []
    for meta_key, label in _SETTINGS:
        if not any(meta_key in runs[name].metadata for name in order):
            continue
        row = "".join(
            f"<td>{esc(_format_setting(runs[name].metadata.get(meta_key)))}</td>" for name in order
        )
        settings_rows.append(f'<tr><th scope="row">{esc(label)}</th>{row}</tr>')
    steps_cells = "".join(f"<td>{runs[name].steps}</td>" for name in order)
    settings_rows.append(f'<tr><th scope="row">control ticks</th>{steps_cells}</tr>')
    key_label, key_unit = METRIC_LABELS[key]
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
 · ranked by {esc(key_label)} [{esc(key_unit)}], lowest first</p>
</header>
<section>
<h2>Metrics</h2>
<div class="table-wrap"><table>
<thead><tr><th scope="col">metric</th>{header_cells}</tr></thead>
<tbody>
{"".join(metric_rows)}
</tbody>
</table></div>
<p class="note">Columns are ordered by rank; the best value of each row is highlighted. All
errors are on the true state. “—”: not applicable to that run.</p>
</section>
<section>
<h2>Runs</h2>
<div class="table-wrap"><table>
<thead><tr><th scope="col">setting</th>{header_cells}</tr></thead>
<tbody>
{"".join(settings_rows)}
</tbody>
</table></div>
</section>
<section>
<h2>Plots</h2>
{figure_blocks}
</section>
<footer>Written by roboctl. Files alongside: {files} and one .npz log per run.</footer>
</main>
</body>
</html>
"""


def _format(field_name: str, value: float | None) -> str:
    if value is None:
        return "—"
    if math.isinf(value):
        return "not settled" if field_name == "settling_time_s" else "∞"
    if field_name.endswith("_ticks"):
        return str(int(value))
    return f"{value:.4g}"


def _format_setting(value: object) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _base64(path: Path) -> str:
    return base64.b64encode(path.read_bytes()).decode("ascii")
