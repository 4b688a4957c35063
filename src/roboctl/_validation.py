"""Argument checks shared by every boundary that takes arrays from users."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from roboctl.errors import DimensionMismatch, NonFiniteValue
from roboctl.types import FloatArray, RobotState

ArrayLike = FloatArray | Sequence[float] | float


def as_vector(name: str, value: ArrayLike, n: int, *, finite: bool = True) -> FloatArray:
    """Return ``value`` as a float vector of length ``n``, or raise a one-line error.

    Args:
        name: Argument name used in the error message.
        value: Anything NumPy can turn into a 1-D float array.
        n: Required length.
        finite: Also reject NaN and infinities.

    Raises:
        DimensionMismatch: If the shape is not ``(n,)``.
        NonFiniteValue: If ``finite`` and an entry is NaN or infinite.
    """
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (n,):
        array = value  # the hot path: already a float vector of the right length
    else:
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as e:
            raise DimensionMismatch(name, (n,), ()) from e
        if array.shape != (n,):
            raise DimensionMismatch(name, (n,), array.shape)
    # The sum is NaN or inf whenever an entry is, and is cheaper than isfinite().all(); the
    # exact check runs only then, so huge-but-finite entries still pass. Summed as Python
    # floats: on a joint vector that is 0.6 µs against NumPy's 2.6 µs for `array.sum()`.
    if finite and not math.isfinite(sum(array.tolist())) and not np.isfinite(array).all():
        raise NonFiniteValue(name, array)
    return array


def broadcast_vector(name: str, value: ArrayLike, n: int) -> FloatArray:
    """Like :func:`as_vector`, but a scalar is repeated for every joint."""
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        array = np.full(n, float(array))
    return as_vector(name, array, n)


def check_state(law: str, state: RobotState, dof: int) -> None:
    """DimensionMismatch naming ``law`` unless ``state.q`` and ``state.v`` have ``dof``
    entries: the check every control law runs in ``reset`` (NaN is left to the plant's
    torque check, as in :meth:`~roboctl.models.robot_model.RobotModel.check_q`)."""
    as_vector(f"{law} state.q", state.q, dof, finite=False)
    as_vector(f"{law} state.v", state.v, dof, finite=False)


def positive_period(control_period: float) -> float:
    """``control_period`` [s] as a float, or ValueError unless it is a finite positive number
    of seconds: the check of every component run at a fixed period."""
    try:
        period = float(control_period)
    except (TypeError, ValueError):
        period = math.nan
    if not (math.isfinite(period) and period > 0):
        raise ValueError(
            f"control_period must be a positive number of seconds, got {control_period!r}; "
            "pass the period the component is run at, e.g. 1e-3 for 1 kHz"
        )
    return period
