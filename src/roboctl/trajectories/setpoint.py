"""A constant joint setpoint."""

from __future__ import annotations

import numpy as np

from roboctl._validation import ArrayLike, as_vector
from roboctl.capability import Capability
from roboctl.types import JointReference


class Setpoint:
    """Hold joint positions ``q`` [rad] at rest, forever (a regulation task)."""

    #: What the trajectory gives a controller: a joint reference every tick.
    provides: Capability = Capability.JOINT_REFERENCE

    def __init__(self, q: ArrayLike) -> None:
        q_array = np.asarray(q, dtype=float)
        self.q = as_vector("q", q_array, q_array.size)
        self._zeros = np.zeros(self.q.size)

    @property
    def dof(self) -> int:
        """Number of joints."""
        return int(self.q.size)

    @property
    def duration(self) -> float:
        """0: the reference never changes."""
        return 0.0

    def sample(self, t: float) -> JointReference:
        """The setpoint, at rest."""
        return JointReference(t=t, q=self.q, v=self._zeros, a=self._zeros)
