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

    def body_terms(
        self,
        q: FloatArray,
        half_sum: FloatArray,
        half_difference: FloatArray,
        a: FloatArray,
        joint: int,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """The two passes of :meth:`torque`, unsubtracted, with what one body's block of the
        regressor needs, arguments as :meth:`torque`: ``(τ₊, τ₋, B₊, B₋, J)`` with
        ``τ₊ − τ₋`` the torque of :meth:`torque`, ``B±`` the 6×10 regressor of the body of
        ``joint`` after each pass (its wrench, local frame, is ``B π_body``) and ``J`` the
        joint's 6×n Jacobian (local frame), so that ``Jᵀ (B₊ − B₋)`` is that body's 10
        columns of :meth:`regressor`; new arrays."""
        model, data, free, free_data = self._model, self._data, self._free, self._free_data
        tau: FloatArray = pin.rnea(model, data, q, half_sum, a)
        body: FloatArray = pin.jointBodyRegressor(model, data, joint)
        tau_free: FloatArray = pin.rnea(free, free_data, q, half_difference, self._zeros)
        body_free: FloatArray = pin.jointBodyRegressor(free, free_data, joint)
        # Last: the body regressors read the RNEA passes' velocities and accelerations in
        # Data, which the Jacobian's own kinematics pass may rewrite.
        J: FloatArray = pin.computeJointJacobian(model, data, q, joint)
        return tau, tau_free, body, body_free, J
