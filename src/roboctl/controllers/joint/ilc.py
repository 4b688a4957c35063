"""A feedback law plus a learned feedforward torque table, indexed by control tick."""

from __future__ import annotations

import numpy as np

from roboctl._validation import ArrayLike
from roboctl.controllers.controller import Capability, Controller
from roboctl.errors import DimensionMismatch, NonFiniteValue
from roboctl.types import FloatArray, Reference, RobotState, TorqueCommand


class LearnedFeedforwardController:
    """``τ(t) = τ_fb(t) + u[k]``: any feedback law plus a feedforward torque table.

    The table is what iterative learning control learns trial after trial (see
    :class:`~roboctl.controllers.joint.ilc_update.IterativeLearningUpdate`); row ``k`` is
    added at tick ``k = round(t / control_period)``, with ``t`` the state's time since the
    start of the trial. Past the end of the table the last row is held — at the end of a
    trial the learned torque mostly balances a static model error (gravity, a payload), and
    dropping it would make the arm sag — and before the start the first row is used. With a
    table of zeros the wrapper is transparent: the feedback law's torques, bit for bit.

    Args:
        feedback: The feedback law; its ``reset`` is called by this one's, and its
            requirements are this controller's.
        feedforward: Torque table ``u`` [N·m], (N, n): one row per control tick, one column
            per joint of ``feedback``.
        control_period: Tick spacing of the table [s], the loop's control period.

    Raises:
        DimensionMismatch: If the table's rows do not have one entry per joint.
        NonFiniteValue: If the table has NaN or infinite entries.
        ValueError: If the table is not 2-D with at least one row, or ``control_period`` is
            not a positive number of seconds.
    """

    def __init__(self, feedback: Controller, feedforward: ArrayLike, control_period: float) -> None:
        if not (np.isfinite(control_period) and control_period > 0):
            raise ValueError(
                f"control_period must be a positive number of seconds, got {control_period}"
            )
        self.feedback = feedback
        self.control_period = float(control_period)
        self._rate = 1.0 / self.control_period
        self.set_feedforward(feedforward)

    def set_feedforward(self, feedforward: ArrayLike) -> None:
        """Replace the torque table (between trials: what the learning update produced).

        Raises:
            DimensionMismatch: If the table's rows do not have one entry per joint.
            NonFiniteValue: If the table has NaN or infinite entries.
            ValueError: If the table is not 2-D with at least one row.
        """
        dof = self.feedback.dof
        table = np.array(feedforward, dtype=float)
        if table.ndim != 2 or table.shape[0] < 1:
            raise ValueError(
                f"feedforward must be a table of shape (ticks, {dof}) with at least one row, "
                f"got shape {table.shape}"
            )
        if table.shape[1] != dof:
            raise DimensionMismatch("feedforward row", (dof,), table.shape[1:])
        if not np.isfinite(table).all():
            row = int(np.flatnonzero(~np.isfinite(table).all(axis=1))[0])
            raise NonFiniteValue(f"feedforward row {row}", table[row])
        table.flags.writeable = False
        self._table = table
        self._last = table.shape[0] - 1

    @property
    def requires(self) -> Capability:
        """What the feedback law requires (the table itself needs nothing)."""
        return self.feedback.requires

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.feedback.dof

    @property
    def feedforward(self) -> FloatArray:
        """The torque table [N·m], (N, n), read-only."""
        return self._table

    def reset(self, state: RobotState) -> None:
        """Reset the feedback law (which checks the state); the table is not memory."""
        self.feedback.reset(state)

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Feedback torque plus this tick's feedforward row [N·m]."""
        k = int(state.t * self._rate + 0.5)
        if k > self._last:
            k = self._last
        elif k < 0:
            k = 0
        return TorqueCommand(self.feedback.compute(state, ref).tau + self._table[k])
