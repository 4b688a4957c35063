"""PNG plots of closed-loop runs, several runs overlaid for comparison (matplotlib, Agg).

Every function draws one figure on matplotlib's Agg canvas (no pyplot, no display, no global
backend switch), writes it as a PNG and returns the path. Runs keep their colour across
figures: the i-th run of the mapping gets the i-th colour of the palette. Every axis label
carries its unit.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from roboctl.experiments.metrics import ToolTracking
from roboctl.runtime.run_log import RunLog
from roboctl.types import FloatArray

#: Colour of the i-th run: matplotlib's tab10 (colour-blind friendlier than the default), then
#: the light tones of tab20, so that up to twenty runs are told apart.
PALETTE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
    "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
    "#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5",
    "#c49c94", "#f7b6d2", "#c7c7c7", "#dbdb8d", "#9edae5",
)  # fmt: skip
#: Width of every figure [in].
FIGURE_WIDTH_IN = 9.0
#: Headroom around the data of a torque panel, as a fraction of its range.
DATA_MARGIN = 0.08
#: Resolution of the written PNGs [dots per inch].
DPI = 110

#: Matplotlib settings every report figure is drawn with. Typed loosely: matplotlib types
#: rc keys as a Literal that only newer releases export.
PLOT_STYLE: dict[Any, Any] = {
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "legend.fontsize": 8,
    "legend.frameon": False,
    "lines.linewidth": 1.2,
}


def color_of(index: int) -> str:
    """The colour of the ``index``-th run (the palette repeats after twenty runs)."""
    return PALETTE[index % len(PALETTE)]


def plot_joint_errors(runs: Mapping[str, RunLog], path: Path, *, colors: Sequence[str]) -> Path:
    """Joint tracking error ``q_ref − q`` [mrad] against time, one panel per joint.

    Args:
        runs: The runs, all of one robot.
        path: PNG to write.
        colors: One colour per run, in order.
    """
    figure = _per_joint(
        runs, colors, lambda log: log.joint_error * 1e3, "q_ref − q [mrad]", "Joint tracking error"
    )
    return save_figure(figure, path)


def plot_torques(
    runs: Mapping[str, RunLog],
    path: Path,
    *,
    colors: Sequence[str],
    torque_max: FloatArray | None = None,
) -> Path:
    """Applied joint torques [N·m] against time, one panel per joint (:func:`torque_figure`).

    Args:
        runs: The runs, all of one robot.
        path: PNG to write.
        colors: One colour per run, in order.
        torque_max: Torque limits [N·m] (see :func:`torque_figure`).
    """
    return save_figure(torque_figure(runs, colors=colors, torque_max=torque_max), path)


def torque_figure(
    runs: Mapping[str, RunLog],
    *,
    colors: Sequence[str],
    torque_max: FloatArray | None = None,
) -> Figure:
    """Applied joint torques [N·m], each panel scaled to its data; a finite limit
    ``±torque_max`` [N·m] is drawn dotted where it lies within the data's range and otherwise
    named in the panel's corner ("limit ±87 N·m, off scale")."""
    figure = _per_joint(
        runs, colors, lambda log: log.tau_applied, "τ applied [N·m]", "Joint torques"
    )
    dof = next(iter(runs.values())).q.shape[1]
    for joint, ax in enumerate(figure.axes[:dof]):
        values = np.concatenate([log.tau_applied[:, joint] for log in runs.values()])
        values = values[np.isfinite(values)]
        low, high = (float(values.min()), float(values.max())) if values.size else (0.0, 0.0)
        pad = DATA_MARGIN * (high - low) or max(abs(high), 1.0) * DATA_MARGIN
        low, high = low - pad, high + pad
        ax.set_ylim(low, high)
        if torque_max is None or not math.isfinite(torque_max[joint]):
            continue
        limit = float(torque_max[joint])
        shown = [sign * limit for sign in (-1.0, 1.0) if low <= sign * limit <= high]
        for value in shown:
            ax.axhline(value, color="0.3", linestyle=":", linewidth=1.0)
        if len(shown) < 2:
            ax.text(
                0.99, 0.95, f"limit ±{limit:.4g} N·m" + ("" if shown else ", off scale"),
                transform=ax.transAxes, ha="right", va="top", fontsize=7, color="0.3",
                bbox={"facecolor": "white", "alpha": 0.85, "edgecolor": "none", "pad": 1.0},
            )  # fmt: skip
    return figure


def plot_cartesian_errors(
    runs: Mapping[str, tuple[RunLog, ToolTracking]], path: Path, *, colors: Sequence[str]
) -> Path:
    """Tool position and orientation error against time (:func:`cartesian_error_figure`).

    Args:
        runs: Each task-space run with its tool tracking.
        path: PNG to write.
        colors: One colour per run, in order.
    """
    return save_figure(cartesian_error_figure(runs, colors=colors), path)


def tool_position_error_mm(log: RunLog, tracking: ToolTracking) -> FloatArray:
    """The tool position error the metrics measure, per tick [mm]: ``‖p_ref − p‖``, and at
    ticks with a contact normal ``n`` only its part across the normal, in the surface plane,
    ``‖e − (e·n) n‖`` (the normal direction is force-controlled), as
    ``rms_tool_position_error_mm`` counts it."""
    error = tracking.position_error_m
    normal = np.where(np.isfinite(log.task_normal), log.task_normal, 0.0)
    across = error - np.einsum("ij,ij->i", error, normal)[:, None] * normal
    result: FloatArray = np.linalg.norm(across, axis=1) * 1e3
    return result


def cartesian_error_figure(
    runs: Mapping[str, tuple[RunLog, ToolTracking]], *, colors: Sequence[str]
) -> Figure:
    """Tool position error [mm] as the metrics count it (:func:`tool_position_error_mm`: in
    the surface plane while a contact normal is set) and orientation error [deg]."""
    contact = any(np.isfinite(log.task_normal).any() for log, _ in runs.values())
    with mpl.rc_context(PLOT_STYLE):
        figure = Figure(figsize=(FIGURE_WIDTH_IN, 5.0), layout="constrained")
        position_axes, angle_axes = figure.subplots(2, 1, sharex=True)
        for (name, (log, tracking)), color in zip(runs.items(), colors, strict=True):
            position_axes.plot(
                log.t, tool_position_error_mm(log, tracking), color=color, label=name
            )
            angle_axes.plot(log.t, np.degrees(tracking.orientation_error_rad), color=color)
        if contact:
            position_axes.set_ylabel("‖p_ref − p‖ along the surface [mm]")
            position_axes.set_title(
                "Tool position error (world); in contact, only its part along the surface"
            )
        else:
            position_axes.set_ylabel("‖p_ref − p‖ [mm]")
            position_axes.set_title("Tool position error (world)")
        angle_axes.set_ylabel("angle of R_ref Rᵀ [deg]")
        angle_axes.set_title("Tool orientation error")
        angle_axes.set_xlabel("time [s]")
        _legend(figure, list(runs))
        return figure


def plot_forces(runs: Mapping[str, RunLog], path: Path, *, colors: Sequence[str]) -> Path:
    """Normal and tangential contact force against time (:func:`force_figure`).

    Args:
        runs: The runs, each with a finite tool wrench.
        path: PNG to write.
        colors: One colour per run, in order.
    """
    return save_figure(force_figure(runs, colors=colors), path)


class ForceSeries(NamedTuple):
    """A run's contact force split along its contact normal, per tick [N].

    Attributes:
        normal_n: ``f·n``, the true tool force along the log's contact normal ``n``; NaN at
            ticks without a normal.
        target_n: ``task_wrench_ref[:3]·n``, the normal force the task reference asked for
            (what ``rms_force_error_n`` compares with); NaN without a target.
        tangential_n: ``‖f − (f·n) n‖``, the force along the surface (friction, drag); the
            whole ``‖f‖`` at ticks without a normal.
    """

    normal_n: FloatArray
    target_n: FloatArray
    tangential_n: FloatArray


def force_series(log: RunLog) -> ForceSeries:
    """The force on the tool along and across the log's contact normal, and the target."""
    force = log.wrench[:, :3]
    normal = log.task_normal
    along = np.einsum("ij,ij->i", force, normal)  # NaN where there is no normal
    target = np.einsum("ij,ij->i", log.task_wrench_ref[:, :3], normal)
    known = np.where(np.isfinite(normal), normal, 0.0)
    tangential = np.linalg.norm(force - np.nan_to_num(along)[:, None] * known, axis=1)
    return ForceSeries(along, target, tangential)


def force_figure(runs: Mapping[str, RunLog], *, colors: Sequence[str]) -> Figure:
    """Top: the normal force ``f·n`` [N] of each run, its target dashed in the same colour
    (``task_wrench_ref`` along the normal, where the reference set one). Bottom: the force
    along the surface [N]. See :class:`ForceSeries`."""
    with mpl.rc_context(PLOT_STYLE):
        figure = Figure(figsize=(FIGURE_WIDTH_IN, 5.0), layout="constrained")
        normal_axes, tangential_axes = figure.subplots(2, 1, sharex=True)
        for (name, log), color in zip(runs.items(), colors, strict=True):
            series = force_series(log)
            normal_axes.plot(log.t, series.normal_n, color=color, label=name)
            if np.isfinite(series.target_n).any():  # NaN ticks (free space) leave gaps
                normal_axes.plot(
                    log.t, series.target_n, color=color, linestyle="--", linewidth=1.6,
                    label="_target",
                )  # fmt: skip
            tangential_axes.plot(log.t, series.tangential_n, color=color)
        normal_axes.set_ylabel("f·n [N]")
        normal_axes.set_title("Normal contact force on the tool; dashed: its target")
        tangential_axes.set_ylabel("‖f − (f·n) n‖ [N]")
        tangential_axes.set_title("Force along the surface (all of ‖f‖ where no normal is set)")
        tangential_axes.set_xlabel("time [s]")
        _legend(figure, list(runs))
        return figure


def plot_cartesian_paths(
    runs: Mapping[str, tuple[RunLog, ToolTracking]], path: Path, *, colors: Sequence[str]
) -> Path:
    """Tool path in the world x–y and x–z planes [m]: reference dashed, actual solid, a dot
    at the start.

    Args:
        runs: Each task-space run with its tool tracking.
        path: PNG to write.
        colors: One colour per run, in order.
    """
    with mpl.rc_context(PLOT_STYLE):
        figure = Figure(figsize=(9.0, 4.6), layout="constrained")
        top, side = figure.subplots(1, 2)
        for (name, (log, tracking)), color in zip(runs.items(), colors, strict=True):
            actual, reference = tracking.position_m, log.task_position_ref
            for ax, j in ((top, 1), (side, 2)):
                ax.plot(reference[:, 0], reference[:, j], color=color, linestyle="--", alpha=0.7)
                ax.plot(actual[:, 0], actual[:, j], color=color, label=name if j == 1 else None)
                ax.plot(actual[0, 0], actual[0, j], "o", color=color, markersize=4)
        for ax, plane, vertical in ((top, "x–y (top view)", "y"), (side, "x–z (side view)", "z")):
            ax.set_xlabel("x [m] (world)")
            ax.set_ylabel(f"{vertical} [m] (world)")
            ax.set_title(f"Tool path, {plane}; dashed: reference")
            ax.set_aspect("equal", adjustable="datalim")
        _legend(figure, list(runs))
        return save_figure(figure, path, tight=True)


def _per_joint(
    runs: Mapping[str, RunLog],
    colors: Sequence[str],
    series: Callable[[RunLog], FloatArray],
    ylabel: str,
    title: str,
) -> Figure:
    dof = next(iter(runs.values())).q.shape[1]
    columns = 1 if dof == 1 else 2
    rows = math.ceil(dof / columns)
    with mpl.rc_context(PLOT_STYLE):
        figure = Figure(figsize=(FIGURE_WIDTH_IN, 1.7 * rows + 0.9), layout="constrained")
        grid = np.atleast_1d(figure.subplots(rows, columns, sharex=True, squeeze=False)).ravel()
        axes: list[Axes] = list(grid)
        for (name, log), color in zip(runs.items(), colors, strict=True):
            values = series(log)
            for joint in range(dof):
                label = name if joint == 0 else None
                axes[joint].plot(log.t, values[:, joint], color=color, label=label)
        for joint in range(dof):
            ax = axes[joint]
            ax.set_title(f"joint {joint + 1}", loc="left")
            ax.set_ylabel(ylabel)
        for ax in axes[dof:]:
            ax.set_visible(False)
        for ax in axes[max(dof - columns, 0) : dof]:
            ax.set_xlabel("time [s]")
            ax.xaxis.set_tick_params(labelbottom=True)
        figure.suptitle(title, fontsize=10)
        _legend(figure, list(runs))
        return figure


def _legend(figure: Figure, names: Sequence[str]) -> None:
    """One legend block below the axes, as many columns as fit the figure's width, so that no
    entry runs past its edge (constrained layout makes room for the rows)."""
    font_pt = float(mpl.rcParams["legend.fontsize"])
    # A first guess: the line handle and spacing (~4.5 em) plus ~0.55 em per character.
    entry_pt = font_pt * (4.5 + 0.55 * max(len(name) for name in names))
    columns = max(1, min(len(names), int(FIGURE_WIDTH_IN * 72.0 * 0.95 // entry_pt)))
    FigureCanvasAgg(figure)  # a renderer to measure the legend with
    while True:
        legend = figure.legend(loc="outside lower center", ncols=columns)
        # The legend's size depends on its texts only, not on the layout: measure it now.
        if columns == 1 or legend.get_window_extent().width <= 0.98 * figure.bbox.width:
            return
        legend.remove()
        columns -= 1


def save_figure(figure: Figure, path: Path, *, tight: bool = False) -> Path:
    """Draw ``figure`` on the Agg canvas into the PNG ``path`` (no pyplot); returns ``path``."""
    FigureCanvasAgg(figure)  # attaches the Agg canvas: no pyplot, no global backend
    # A tight box keeps labels that equal-aspect axes push outward inside the image; it costs a
    # second draw, so only figures with such axes ask for it.
    extra: dict[str, Any] = {"bbox_inches": "tight", "pad_inches": 0.1} if tight else {}
    figure.savefig(path, format="png", dpi=DPI, **extra)
    return path
