"""``M(q) a + C(q, q̇) w + g(q)`` and its regressor in two Pinocchio passes, by polarisation.

For the Christoffel-consistent ``C``, ``B(x, y) = C(q, x) y`` is a symmetric bilinear form
and ``B(x, x)`` the Coriolis/centrifugal torque of velocity ``x``. With ``x± = ½ (q̇ ± w)``,
``B(x₊, x₊) − B(x₋, x₋) = B(q̇, w) = C(q, q̇) w``. The recursive Newton–Euler pass gives
``RNEA(q, x, a) = M a + B(x, x) + g``, so

    M a + C(q, q̇) w + g = RNEA(q, x₊, a) − RNEA₀(q, x₋, 0)

with ``RNEA₀`` the same model without gravity; Pinocchio's torque regressor ``Y_p(q, x, a)``
(``Y_p π = RNEA(q, x, a)`` minus the armature term) splits the same way. Two passes instead
of the three of the textbook polarisation (two for the Coriolis difference, one for
``M a + g``), and no ``C`` matrix formed (``computeCoriolisMatrix`` alone costs more than an
RNEA). ``B(x₋, x₋)`` is even in ``x₋``, so its sign does not matter: callers pass whichever
of ``±½ (q̇ − w)`` they already have.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray


class PolarisedDynamics:
    """Two Pinocchio workspaces for :meth:`torque` and :meth:`regressor` (see the module).

    Args:
        model: The robot model (not modified: the gravity-free pass runs on a copy).
    """

    def __init__(self, model: RobotModel) -> None:
        self._model = model.pinocchio_model
        self._data = self._model.createData()
        self._free = self._model.copy()
        self._free.gravity = pin.Motion.Zero()
        self._free_data = self._free.createData()
        self._zeros = np.zeros(model.dof)

    def torque(
        self, q: FloatArray, half_sum: FloatArray, half_difference: FloatArray, a: FloatArray
    ) -> FloatArray:
        """``M(q) a + C(q, q̇) w + g(q)`` [N·m], armature included, from
        ``half_sum = ½ (q̇ + w)`` and ``half_difference = ±½ (q̇ − w)`` [rad/s]; a new array."""
        tau: FloatArray = pin.rnea(self._model, self._data, q, half_sum, a)
        tau -= pin.rnea(self._free, self._free_data, q, half_difference, self._zeros)
        return tau

    def regressor(
        self, q: FloatArray, half_sum: FloatArray, half_difference: FloatArray, a: FloatArray
    ) -> FloatArray:
        """The Slotine–Li regressor ``Y`` (n, 10 n): ``Y π = M(q) a + C(q, q̇) w + g(q)``
        without the armature term, arguments as :meth:`torque`; a new array."""
        regress = pin.computeJointTorqueRegressor
        # Each call returns a fresh array (Pinocchio copies out of Data), so in-place is safe.
        Y: FloatArray = regress(self._model, self._data, q, half_sum, a)
        Y -= regress(self._free, self._free_data, q, half_difference, self._zeros)
        return Y
