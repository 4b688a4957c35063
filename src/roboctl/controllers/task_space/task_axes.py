"""TaskAxes: which coordinates of the 6-D tool task a task-space law controls."""

from __future__ import annotations

import enum

import numpy as np

from roboctl.types import FloatArray

#: A full 6-D task: the rows of the spatial Jacobian and of every task vector (linear first).
_FULL_ROWS = slice(0, 6)
#: The linear rows only: the tool's position and linear velocity, world axes.
_POSITION_ROWS = slice(0, 3)


class TaskAxes(enum.Enum):
    """The task coordinates a task-space law controls, as rows of the 6-D tool task.

    Every task vector of roboctl (pose error, twist, acceleration, wrench) and the world-aligned
    frame Jacobian put the linear coordinates first, so a selection is a leading block of rows:
    ``J_s = J[axes.rows]``. A law given ``POSITION`` forms ``Λ = (J_s M⁻¹ J_sᵀ)⁻¹`` and its
    null-space projector from ``J_s`` and leaves the orientation free (it neither commands nor
    resists a rotation): what an arm with fewer than six joints needs, whose 6-D ``J M⁻¹ Jᵀ`` is
    singular everywhere, and what any arm may ask for when only the tool point matters. The
    values are the strings a scenario file uses (``controller.task_axes = "position"``).
    """

    FULL = "full"
    """Position and orientation (6 coordinates: linear, then rotational)."""
    POSITION = "position"
    """The tool point's position only (3 coordinates, world axes); the orientation is free."""

    @property
    def rows(self) -> slice:
        """The selected rows of the 6-D task, ``slice(0, 6)`` or ``slice(0, 3)`` (slicing an
        array with it is a view, no copy)."""
        return _FULL_ROWS if self is TaskAxes.FULL else _POSITION_ROWS

    @property
    def count(self) -> int:
        """Number of task coordinates: 6 or 3."""
        return 6 if self is TaskAxes.FULL else 3

    @property
    def has_orientation(self) -> bool:
        """Whether the rotational coordinates are among the selected ones."""
        return self is TaskAxes.FULL


def default_task_axes(dof: int) -> TaskAxes:
    """``POSITION`` for arms with fewer than six joints (their 6-D task is singular), ``FULL``
    otherwise."""
    return TaskAxes.POSITION if dof < 6 else TaskAxes.FULL


def check_task_axes(axes: object) -> TaskAxes:
    """``axes`` if it is a TaskAxes member, else a one-line TypeError naming the choices."""
    if not isinstance(axes, TaskAxes):
        raise TypeError(
            f"axes must be a TaskAxes member, got {axes!r}; choose one of "
            f"{', '.join(f'TaskAxes.{m.name}' for m in TaskAxes)} (scenario files: "
            f"{', '.join(repr(m.value) for m in TaskAxes)})"
        )
    return axes


def task_block(matrix: FloatArray, axes: TaskAxes) -> FloatArray:
    """The selected diagonal block ``matrix[rows, rows]`` of a (6, 6) task matrix, in the
    matrix's units (a stiffness [N/m, N·m/rad], an inertia [kg, kg·m²], …), as a contiguous
    copy; the matrix itself for ``FULL``."""
    if axes is TaskAxes.FULL:
        return matrix
    rows = axes.rows
    block: FloatArray = np.ascontiguousarray(matrix[rows, rows])
    return block
