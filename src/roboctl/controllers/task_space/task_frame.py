"""The per-tick Pinocchio terms the task-space laws share, on one law's own workspace.

A task-space tick on a 7-joint arm is dominated by fixed per-call costs (≈ 0.5 µs per NumPy
call, 0.4–2 µs per Pinocchio call or attribute read) rather than by arithmetic. So each law
makes only the Pinocchio calls it needs through :class:`TaskFrame` — one kinematics pass
(``computeJointJacobians``) or one dynamics pass (``computeAllTerms``: ``M``, ``h``, the
Jacobians and the ``q̈ = 0`` accelerations that give ``J̇ q̇``), the frame's placement, and
``J̇ q̇`` — reads ``M``, ``h`` and the joint Jacobians through views kept from construction
(Pinocchio refills the same memory each pass), and hands everything to its compiled kernel
(:mod:`roboctl.controllers.task_space._kernels`), which forms the frame Jacobian, ``Λ``
(Cholesky, damped near singularities as
:func:`~roboctl.models.robot_model.damped_inverse` damps it) and the torque.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from roboctl.controllers.task_space.task_axes import TaskAxes
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray

_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class TaskFrame:
    """One law's workspace for the task-space terms of one frame.

    Args:
        model: The robot model.
        axes: The task coordinates (:attr:`count` rows of the world-aligned frame Jacobian).
        frame: The task frame (default: the model's tool frame).
        singular_threshold: Eigenvalue of ``Λ⁻¹`` [1/kg] below which ``Λ`` is damped.
        max_damping: Damping ``λ²`` [1/kg²] reached at an exact singularity.
    """

    def __init__(
        self,
        model: RobotModel,
        axes: TaskAxes,
        *,
        frame: str | None = None,
        singular_threshold: float = 1e-2,
        max_damping: float = 1e-2,
    ) -> None:
        self.pinocchio_model = pm = model.pinocchio_model
        self.data = pm.createData()
        self.frame_id = model.frame_id(model.tool_frame if frame is None else frame)
        self.axes = axes
        #: Number of task rows (6 or 3), the kernels' ``k``.
        self.count = axes.count
        self.singular_threshold = singular_threshold
        self.max_damping = max_damping
        self._bind_views()
        parent = pm.frames[self.frame_id].parentJoint
        joints = [pm.joints[j] for j in pm.supports[parent] if j > 0]  # 0: the universe
        #: The velocity indices of the joints that move the frame (the Jacobian's non-zero
        #: columns), for :func:`~roboctl.controllers.task_space._kernels.frame_jacobian`.
        self.support = np.array(
            [c for joint in joints for c in range(joint.idx_v, joint.idx_v + joint.nv)],
            dtype=np.int64,
        )

    def _bind_views(self) -> None:
        # Live views of the workspace's M (upper triangle), C q̇ + g and joint Jacobians:
        # Pinocchio fills the same memory each pass, and reading an attribute again costs
        # 0.4 µs a tick.
        self._M_view: FloatArray = self.data.M
        self._h_view: FloatArray = self.data.nle
        self._J_view: FloatArray = self.data.J

    def __getstate__(self) -> dict[str, object]:
        # A copy (copy.deepcopy, pickle) would turn the views into arrays detached from the
        # copied workspace, silently stale from then on: rebind them to the copy instead.
        state = self.__dict__.copy()
        for name in ("_M_view", "_h_view", "_J_view"):
            del state[name]
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._bind_views()

    def kinematics_terms(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """One kinematics pass at ``q`` [rad] (``computeJointJacobians``) for the compiled
        laws: the frame pose (4×4 homogeneous [m], a fresh array: one binding call where
        ``rotation`` and ``translation`` are two) and the world-frame joint Jacobians
        ``data.J`` (6, n) (a view, valid until the next pass; see :meth:`dynamics_terms`).
        Call it after any other Pinocchio call of the tick on this workspace, which may use
        ``data.J`` as scratch."""
        model, data = self.pinocchio_model, self.data
        pin.computeJointJacobians(model, data, q)
        H: FloatArray = pin.updateFramePlacement(model, data, self.frame_id).homogeneous
        return H, self._J_view

    def dynamics_terms(
        self, q: FloatArray, v: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """One dynamics pass at ``(q, v)`` [rad, rad/s] (``computeAllTerms``) for the compiled
        laws: the frame pose (4×4 homogeneous [m], a fresh array), the world-frame joint
        Jacobians ``data.J`` (6, n) (the kernels turn them into the frame's with
        :attr:`support` and the pose, which saves a ``getFrameJacobian`` call), ``M``
        [kg·m²] (upper triangle valid) and ``h = C q̇ + g`` [N·m]: the last three are views
        into the workspace, valid until its next pass. :meth:`bias` then reads this
        pass too."""
        model, data = self.pinocchio_model, self.data
        pin.computeAllTerms(model, data, q, v)
        H: FloatArray = pin.updateFramePlacement(model, data, self.frame_id).homogeneous
        return H, self._J_view, self._M_view, self._h_view

    def bias(self) -> FloatArray:
        """``J̇ q̇`` (6,) [m/s², rad/s²], all rows, after a dynamics pass: the frame's classical
        acceleration at ``q̈ = 0``, which ``computeAllTerms`` leaves in its accelerations."""
        acceleration: FloatArray = pin.getFrameClassicalAcceleration(
            self.pinocchio_model, self.data, self.frame_id, _WORLD_ALIGNED
        ).vector
        return acceleration
