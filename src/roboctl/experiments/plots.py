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
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from roboctl.experiments.metrics import ToolTracking
from roboctl.runtime.run_log import RunLog
from roboctl.types import FloatArray

#: Colour of the i-th run (matplotlib's tab10, colour-blind friendlier than the default).
PALETTE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
    "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
)  # fmt: skip
#: Resolution of the written PNGs [dots per inch].
DPI = 110

# Typed loosely: matplotlib types rc keys as a Literal that only newer releases export.
_STYLE: dict[Any, Any] = {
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
    """The colour of the ``index``-th run (the palette repeats after ten runs)."""
    return PALETTE[index % len(PALETTE)]


def plot_joint_errors(runs: Mapping[str, RunLog], path: Path, *, colors: Sequence[str]) -> Path:
    """Joint tracking error ``q_ref − q`` [mrad] against time, one panel per joint.

    Args:
        runs: The runs, all of one robot.
        path: PNG to write.
        colors: One colour per run, in order.
    """
    return _per_joint(
        runs,
        path,
        colors,
        lambda log: log.joint_error * 1e3,
        "q_ref − q [mrad]",
        "Joint tracking error",
    )


def plot_torques(
    runs: Mapping[str, RunLog],
    path: Path,
    *,
    colors: Sequence[str],
    torque_max: FloatArray | None = None,
) -> Path:
    """Applied joint torques [N·m] against time, one panel per joint.

    Args:
        runs: The runs, all of one robot.
        path: PNG to write.
        colors: One colour per run, in order.
        torque_max: Torque limits [N·m], drawn dotted at ``±torque_max`` where finite.
    """
    return _per_joint(
        runs,
        path,
        colors,
        lambda log: log.tau_applied,
        "τ applied [N·m]",
        "Joint torques",
        torque_max,
    )


def plot_cartesian_errors(
    runs: Mapping[str, tuple[RunLog, ToolTracking]], path: Path, *, colors: Sequence[str]
) -> Path:
    """Tool position error ‖p_ref − p‖ [mm] and orientation error [deg] against time.

    Args:
        runs: Each task-space run with its tool tracking.
        path: PNG to write.
        colors: One colour per run, in order.
    """
    with mpl.rc_context(_STYLE):
        figure = Figure(figsize=(9.0, 5.0), layout="constrained")
        position_axes, angle_axes = figure.subplots(2, 1, sharex=True)
        for (name, (log, tracking)), color in zip(runs.items(), colors, strict=True):
            error_mm = np.linalg.norm(tracking.position_error_m, axis=1) * 1e3
            position_axes.plot(log.t, error_mm, color=color, label=name)
            angle_axes.plot(log.t, np.degrees(tracking.orientation_error_rad), color=color)
        position_axes.set_ylabel("‖p_ref − p‖ [mm]")
        position_axes.set_title("Tool position error (world)")
        angle_axes.set_ylabel("angle of R_ref Rᵀ [deg]")
        angle_axes.set_title("Tool orientation error")
        angle_axes.set_xlabel("time [s]")
        _legend(figure, len(runs))
        return _save(figure, path)


def plot_forces(runs: Mapping[str, RunLog], path: Path, *, colors: Sequence[str]) -> Path:
    """True tool force components [N], world axes, against time, one panel per axis; dashed,
    the force the task reference asked for (its ``task_wrench_ref``, where it set one).

    Args:
        runs: The runs, each with a finite tool wrench.
        path: PNG to write.
        colors: One colour per run, in order.
    """
    with mpl.rc_context(_STYLE):
        figure = Figure(figsize=(9.0, 6.0), layout="constrained")
        axes = figure.subplots(3, 1, sharex=True)
        for (name, log), color in zip(runs.items(), colors, strict=True):
            desired = np.isfinite(log.task_wrench_ref[:, :3]).any()
            for i, ax in enumerate(axes):
                ax.plot(log.t, log.wrench[:, i], color=color, label=name if i == 0 else None)
                if desired:  # NaN ticks (free space) leave gaps in the line
                    ax.plot(log.t, log.task_wrench_ref[:, i], color=color, linestyle="--")
        for ax, axis_name in zip(axes, "xyz", strict=True):
            ax.set_ylabel(f"f_{axis_name} [N]")
        axes[0].set_title("Contact force on the tool (world axes); dashed: desired")
        axes[-1].set_xlabel("time [s]")
        _legend(figure, len(runs))
        return _save(figure, path)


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
    with mpl.rc_context(_STYLE):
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
        _legend(figure, len(runs))
        return _save(figure, path, tight=True)


def _per_joint(
    runs: Mapping[str, RunLog],
    path: Path,
    colors: Sequence[str],
    series: Callable[[RunLog], FloatArray],
    ylabel: str,
    title: str,
    bound: FloatArray | None = None,
) -> Path:
    dof = next(iter(runs.values())).q.shape[1]
    columns = 1 if dof == 1 else 2
    rows = math.ceil(dof / columns)
    with mpl.rc_context(_STYLE):
        figure = Figure(figsize=(9.0, 1.7 * rows + 0.9), layout="constrained")
        grid = np.atleast_1d(figure.subplots(rows, columns, sharex=True, squeeze=False)).ravel()
        axes: list[Axes] = list(grid)
        for (name, log), color in zip(runs.items(), colors, strict=True):
            values = series(log)
            for joint in range(dof):
                label = name if joint == 0 else None
                axes[joint].plot(log.t, values[:, joint], color=color, label=label)
        for joint in range(dof):
            ax = axes[joint]
            if bound is not None and math.isfinite(bound[joint]):
                for sign in (-1.0, 1.0):
                    ax.axhline(sign * bound[joint], color="0.4", linestyle=":", linewidth=0.8)
            ax.set_title(f"joint {joint + 1}", loc="left")
            ax.set_ylabel(ylabel)
        for ax in axes[dof:]:
            ax.set_visible(False)
        for ax in axes[max(dof - columns, 0) : dof]:
            ax.set_xlabel("time [s]")
            ax.xaxis.set_tick_params(labelbottom=True)
        figure.suptitle(title, fontsize=10)
        _legend(figure, len(runs))
        return _save(figure, path)


def _legend(figure: Figure, runs: int) -> None:
    figure.legend(loc="outside lower center", ncols=min(runs, 5))


def _save(figure: Figure, path: Path, *, tight: bool = False) -> Path:
    FigureCanvasAgg(figure)  # attaches the Agg canvas: no pyplot, no global backend
    # A tight box keeps labels that equal-aspect axes push outward inside the image; it costs a
    # second draw, so only figures with such axes ask for it.
    extra: dict[str, Any] = {"bbox_inches": "tight", "pad_inches": 0.1} if tight else {}
    figure.savefig(path, format="png", dpi=DPI, **extra)
    return path
