"""RobotModel: what a controller believes about the robot, on Pinocchio."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from roboctl._validation import ArrayLike, as_vector, broadcast_vector
from roboctl.errors import DimensionMismatch, UnknownName
from roboctl.models.friction import JointFriction
from roboctl.models.limits import JointLimits
from roboctl.types import FloatArray

if TYPE_CHECKING:  # the controllers package imports this module: no import at run time
    from roboctl.controllers.task_space.task_axes import TaskAxes

_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_LOCAL = pin.ReferenceFrame.LOCAL


class Payload(NamedTuple):
    """A rigid load fixed to a frame of the robot (usually the tool).

    Attributes:
        mass: Mass [kg].
        com: Centre of mass [m] in the frame it is attached to.
        inertia: Rotational inertia about the centre of mass [kg·m²], frame axes, (3, 3);
            ``None`` for a point mass.
    """

    mass: float
    com: FloatArray | Sequence[float] = (0.0, 0.0, 0.0)
    inertia: FloatArray | None = None


class OperationalSpaceTerms(NamedTuple):
    """Khatib's operational-space dynamics ``Λ ẍ + μ + p = F`` of one frame.

    The task coordinates are the selected rows (``k`` of them: 6 for the full task, 3 for
    position only, see :class:`~roboctl.controllers.task_space.task_axes.TaskAxes`) of the
    frame's 6-D velocity, world-aligned, linear part first.

    Attributes:
        Lambda: Task-space inertia ``Λ = (J M⁻¹ Jᵀ)⁻¹`` [kg, kg·m, kg·m²], (k, k), damped near
            singularities.
        mu: Coriolis and centrifugal task force ``μ = J̄ᵀ C q̇ − Λ J̇ q̇`` [N, N·m], (k,).
        p: Gravity task force ``p = J̄ᵀ g`` [N, N·m], (k,).
        J: The selected rows of the world-aligned frame Jacobian, (k, n).
        J_bar: Dynamically consistent generalised inverse ``J̄ = M⁻¹ Jᵀ Λ``, (n, k).
        damping: Damping ``λ²`` used in the inverse; 0 away from singularities.
    """

    Lambda: FloatArray
    mu: FloatArray
    p: FloatArray
    J: FloatArray
    J_bar: FloatArray
    damping: float


class RobotModel:
    """A rigid-body model of a serial arm: the dynamics a controller believes in.

    Wraps a Pinocchio model and owns one Pinocchio ``Data`` workspace. Methods that compute a
    single term (``gravity``, ``inverse_dynamics``, ...) run one Pinocchio algorithm; where a
    controller needs several terms at one state, :meth:`at` computes them together, once.
    All joint-space arrays are ordered as the model's joints; positions in [rad], velocities in
    [rad/s], torques in [N·m].

    Args:
        model: The Pinocchio model (fixed base, revolute joints, nq == nv).
        name: Robot name.
        limits: Joint limits; taken from the Pinocchio model when omitted.
        friction: Friction law the controller may compensate; ``None`` for none.
        tool_frame: Name of the default task frame.
        home: A comfortable configuration [rad]; the midpoint of the limits when omitted.
        source: Where the parameters come from.
        continuous: Per joint, whether it is continuous (an unbounded revolute joint whose
            angle is not wrapped: ``q`` and ``q + 2π`` are different states of the cables, the
            same pose); all ``False`` when omitted.
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        name: str,
        limits: JointLimits | None = None,
        friction: JointFriction | None = None,
        tool_frame: str = "tool",
        home: ArrayLike | None = None,
        source: str = "",
        continuous: Sequence[bool] | None = None,
    ) -> None:
        if model.nq != model.nv:
            raise ValueError(
                f"robot {name!r} has nq={model.nq} != nv={model.nv}; roboctl models fixed-base "
                "arms with one-degree-of-freedom joints (load files with RobotDescription, "
                "which turns continuous joints into unbounded revolute ones)"
            )
        self._model = model
        self._data = model.createData()
        self._data_owner: object = None
        self.name = name
        self.dof: int = model.nv
        self.limits = limits if limits is not None else _limits_from_pinocchio(model)
        if self.limits.dof != self.dof:
            raise DimensionMismatch("limits", (self.dof,), (self.limits.dof,))
        if friction is not None and friction.dof != self.dof:
            raise DimensionMismatch("friction", (self.dof,), (friction.dof,))
        self.friction = friction
        self.source = source
        self._frame_ids = {f.name: i for i, f in enumerate(model.frames)}
        self.tool_frame = tool_frame
        self._tool_id = self.frame_id(tool_frame)
        if home is None:
            lo, hi = self.limits.position_min, self.limits.position_max
            bounded = np.isfinite(lo) & np.isfinite(hi)
            home = np.zeros(self.dof)
            home[bounded] = 0.5 * (lo[bounded] + hi[bounded])
        self.home = as_vector("home", home, self.dof)
        flags = (False,) * self.dof if continuous is None else tuple(map(bool, continuous))
        if len(flags) != self.dof:
            raise DimensionMismatch("continuous", (self.dof,), (len(flags),))
        self.continuous: tuple[bool, ...] = flags

    # ----------------------------------------------------------------- identity and frames

    @property
    def pinocchio_model(self) -> pin.Model:
        """The underlying Pinocchio model (treat as read-only)."""
        return self._model

    @property
    def armature(self) -> FloatArray:
        """Reflected rotor inertia per joint [kg·m²], included in M and in inverse dynamics."""
        return np.array(self._model.armature, dtype=float)

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Names of every frame of the model."""
        return tuple(self._frame_ids)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the joints, base to tip."""
        return tuple(self._model.names[1:])

    def frame_id(self, frame: str) -> int:
        """Index of the frame called ``frame``; raises UnknownName listing the frames."""
        try:
            return self._frame_ids[frame]
        except KeyError:
            raise UnknownName("frame", frame, self._frame_ids) from None

    def _frame(self, frame: str | None) -> int:
        return self._tool_id if frame is None else self.frame_id(frame)

    def check_q(self, q: ArrayLike) -> FloatArray:
        """``q`` as a float vector of the robot's length, or DimensionMismatch.

        Model queries check shapes only (NaN in gives NaN out); finiteness is enforced where
        it matters, at the plant's torque input, so the hot path pays for one check, not four.
        """
        return as_vector("q", q, self.dof, finite=False)

    def check_v(self, v: ArrayLike, name: str = "v") -> FloatArray:
        """``v`` (or another joint-space vector called ``name``) as a float vector of the
        robot's length, or DimensionMismatch."""
        return as_vector(name, v, self.dof, finite=False)

    # ---------------------------------------------------------------- single terms (hot path)

    def gravity(self, q: ArrayLike) -> FloatArray:
        """Generalised gravity ``g(q)`` [N·m]."""
        q = self.check_q(q)
        return np.array(pin.computeGeneralizedGravity(self._model, self._claim(), q))

    def mass_matrix(self, q: ArrayLike) -> FloatArray:
        """Joint-space inertia ``M(q)`` [kg·m²], armature included, symmetric."""
        q = self.check_q(q)
        return _symmetric(pin.crba(self._model, self._claim(), q))

    def nonlinear_effects(self, q: ArrayLike, v: ArrayLike) -> FloatArray:
        """``h(q, v) = C(q, v) v + g(q)`` [N·m]."""
        q, v = self.check_q(q), self.check_v(v)
        return np.array(pin.nonLinearEffects(self._model, self._claim(), q, v))

    def coriolis_matrix(self, q: ArrayLike, v: ArrayLike) -> FloatArray:
        """Christoffel-consistent ``C(q, v)`` [kg·m²/s]: ``Ṁ − 2C`` is skew-symmetric."""
        q, v = self.check_q(q), self.check_v(v)
        return np.array(pin.computeCoriolisMatrix(self._model, self._claim(), q, v))

    def inverse_dynamics(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> FloatArray:
        """Joint torques ``τ = M a + C v + g`` [N·m] by recursive Newton–Euler (friction not
        included; add ``friction.torque(v)`` for the motor torque)."""
        q, v, a = self.check_q(q), self.check_v(v), self.check_v(a, "a")
        return np.array(pin.rnea(self._model, self._claim(), q, v, a))

    def rnea(self, q: FloatArray, v: FloatArray, a: FloatArray) -> FloatArray:
        """Joint torques ``τ = M a + C v + g`` [N·m] from ``q`` [rad], ``v`` [rad/s] and
        ``a`` [rad/s²]: :meth:`inverse_dynamics` without the argument checks, for a law's hot
        path. The caller guarantees float vectors of the robot's length (a law checks its
        state at ``reset``, and the engine checks every layer's joints before the first
        tick)."""
        return np.array(pin.rnea(self._model, self._claim(), q, v, a))

    def forward_dynamics(self, q: ArrayLike, v: ArrayLike, tau: ArrayLike) -> FloatArray:
        """Joint accelerations ``a = M⁻¹ (τ − h)`` [rad/s²] by the articulated-body algorithm."""
        q, v, tau = self.check_q(q), self.check_v(v), self.check_v(tau, "tau")
        return np.array(pin.aba(self._model, self._claim(), q, v, tau))

    def frame_pose(self, q: ArrayLike, frame: str | None = None) -> pin.SE3:
        """Pose of ``frame`` (default: the tool) in the world frame."""
        q = self.check_q(q)
        data = self._claim()
        fid = self._frame(frame)
        pin.framesForwardKinematics(self._model, data, q)
        return pin.SE3(data.oMf[fid])

    def frame_jacobian_world(self, q: ArrayLike, frame: str | None = None) -> FloatArray:
        """Jacobian (6, n) of ``frame``'s velocity, world-aligned axes at the frame origin,
        linear part first: ``[ṗ_world; ω_world] = J q̇``."""
        q = self.check_q(q)
        fid = self._frame(frame)
        return np.array(
            pin.computeFrameJacobian(self._model, self._claim(), q, fid, _WORLD_ALIGNED)
        )

    def frame_jacobian_local(self, q: ArrayLike, frame: str | None = None) -> FloatArray:
        """Jacobian (6, n) of ``frame``'s velocity expressed in the frame itself."""
        q = self.check_q(q)
        fid = self._frame(frame)
        return np.array(pin.computeFrameJacobian(self._model, self._claim(), q, fid, _LOCAL))

    def at(self, q: ArrayLike, v: ArrayLike | None = None) -> DynamicsTerms:
        """Every dynamics term at ``(q, v)``, computed together and cached (see DynamicsTerms)."""
        q = self.check_q(q)
        v = np.zeros(self.dof) if v is None else self.check_v(v)
        return DynamicsTerms(self, q, v)

    def deferred_at(self, q: FloatArray, v: FloatArray) -> DynamicsTerms:
        """:meth:`at` for a law's hot path at ``q`` [rad], ``v`` [rad/s]: the same terms, but
        nothing is computed until one is first read (a law handing the terms to callees that
        may need none pays nothing), and no argument checks (the caller guarantees float
        vectors of the robot's length)."""
        return DeferredDynamicsTerms(self, q, v)

    # ------------------------------------------------------------------ identification terms

    def torque_regressor(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> FloatArray:
        """Joint-torque regressor ``Y`` (n, 10 n): ``τ = Y π + armature ⊙ a``.

        ``π`` is :meth:`dynamic_parameters`. The armature is kept out of ``Y`` so that ``π`` is
        exactly 10 inertial parameters per body.
        """
        q, v, a = self.check_q(q), self.check_v(v), self.check_v(a, "a")
        return np.array(pin.computeJointTorqueRegressor(self._model, self._claim(), q, v, a))

    def dynamic_parameters(self) -> FloatArray:
        """Inertial parameters ``π`` (10 per body): for each body, in its joint frame,
        ``[m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` [kg, kg·m, kg·m²], the inertia
        taken about the joint-frame origin."""
        return np.concatenate(
            [self._model.inertias[j].toDynamicParameters() for j in range(1, self._model.njoints)]
        )

    # ------------------------------------------------------------------------ perturbation

    def perturbed(
        self,
        *,
        mass_scale: ArrayLike = 1.0,
        inertia_scale: ArrayLike = 1.0,
        payload: Payload | None = None,
        payload_frame: str | None = None,
        drop_friction: bool = False,
        name: str | None = None,
    ) -> RobotModel:
        """A copy with model error; the original is untouched.

        Args:
            mass_scale: Factor on each body's mass (scalar or one per body); the centre of mass
                stays where it is.
            inertia_scale: Factor on each body's rotational inertia about its centre of mass.
            payload: A load rigidly attached to ``payload_frame`` (default: the tool).
            payload_frame: Frame the payload's CoM and inertia are expressed in.
            drop_friction: Forget the friction law.
            name: Name of the copy (default: ``<name>-perturbed``).
        """
        model = self._model.copy()
        masses = broadcast_vector("mass_scale", mass_scale, self.dof)
        inertias = broadcast_vector("inertia_scale", inertia_scale, self.dof)
        if (masses <= 0).any() or (inertias <= 0).any():
            raise ValueError("mass_scale and inertia_scale must be positive")
        for j in range(1, model.njoints):
            body = model.inertias[j]
            model.inertias[j] = pin.Inertia(
                body.mass * masses[j - 1], body.lever, body.inertia * inertias[j - 1]
            )
        if payload is not None:
            frame = model.frames[self._frame(payload_frame)]
            inertia = np.zeros((3, 3)) if payload.inertia is None else payload.inertia
            if not payload.mass > 0:
                raise ValueError(f"payload mass must be positive [kg], got {payload.mass}")
            load = pin.Inertia(
                float(payload.mass), as_vector("payload.com", payload.com, 3), np.asarray(inertia)
            )
            joint = frame.parentJoint
            model.inertias[joint] = model.inertias[joint] + frame.placement.act(load)
        return RobotModel(
            model,
            name=name or f"{self.name}-perturbed",
            limits=self.limits,
            friction=None if drop_friction else self.friction,
            tool_frame=self.tool_frame,
            home=self.home,
            source=self.source,
            continuous=self.continuous,
        )

    # ---------------------------------------------------------------------------- internals

    def _claim(self, owner: object = None) -> pin.Data:
        """Hand out the shared workspace; a DynamicsTerms that owned it must recompute."""
        self._data_owner = owner
        return self._data

    def __repr__(self) -> str:
        return f"RobotModel({self.name!r}, dof={self.dof}, tool_frame={self.tool_frame!r})"


class DynamicsTerms:
    """The dynamics of one :class:`RobotModel` at one state ``(q, v)``.

    Construction runs Pinocchio's ``computeAllTerms`` once (mass matrix, nonlinear effects,
    joint Jacobians, kinematics); every other term is computed on first access and cached. The
    model's workspace is shared, so if the model was used for another state in between, the
    kinematics are recomputed before a lazy term is evaluated: results never go stale.

    Attributes:
        q: Joint positions [rad].
        v: Joint velocities [rad/s].
        M: Joint-space inertia [kg·m²], armature included.
        h: Nonlinear effects ``C v + g`` [N·m].
    """

    def __init__(self, robot: RobotModel, q: FloatArray, v: FloatArray) -> None:
        self._robot = robot
        self._model = robot._model
        self.q = q
        self.v = v
        data = self._compute()
        self.M = _symmetric(data.M)
        self.h: FloatArray = np.array(data.nle)
        self._g: FloatArray | None = None
        self._C: FloatArray | None = None
        self._M_inv: FloatArray | None = None
        self._poses: dict[int, pin.SE3] = {}
        self._jacobians: dict[int, FloatArray] = {}
        self._bias: dict[int, FloatArray] = {}
        self._osc: dict[tuple[int, float, float, int], OperationalSpaceTerms] = {}

    def _compute(self) -> pin.Data:
        data = self._robot._claim(self)
        pin.computeAllTerms(self._model, data, self.q, self.v)
        pin.updateFramePlacements(self._model, data)
        return data

    def _data(self) -> pin.Data:
        if self._robot._data_owner is not self:
            return self._compute()
        return self._robot._data

    @property
    def g(self) -> FloatArray:
        """Generalised gravity [N·m]."""
        if self._g is None:
            self._g = np.array(pin.computeGeneralizedGravity(self._model, self._data(), self.q))
        return self._g

    @property
    def C(self) -> FloatArray:
        """Christoffel-consistent Coriolis matrix [kg·m²/s]; ``C v = h − g``."""
        if self._C is None:
            self._C = np.array(pin.computeCoriolisMatrix(self._model, self._data(), self.q, self.v))
        return self._C

    @property
    def M_inv(self) -> FloatArray:
        """Inverse mass matrix [1/(kg·m²)], by Pinocchio's O(n²) ``computeMinverse``."""
        if self._M_inv is None:
            self._M_inv = _symmetric(pin.computeMinverse(self._model, self._data(), self.q))
        return self._M_inv

    def solve_mass(self, rhs: FloatArray) -> FloatArray:
        """``M⁻¹ rhs`` (rhs of shape (n,) or (n, k))."""
        result: FloatArray = self.M_inv @ rhs
        return result

    def frame_pose(self, frame: str | None = None) -> pin.SE3:
        """Pose of ``frame`` (default: the tool) in the world frame."""
        fid = self._robot._frame(frame)
        if fid not in self._poses:
            self._poses[fid] = pin.SE3(self._data().oMf[fid])
        return self._poses[fid]

    def frame_jacobian_world(self, frame: str | None = None) -> FloatArray:
        """World-aligned frame Jacobian (6, n), linear part first."""
        fid = self._robot._frame(frame)
        if fid not in self._jacobians:
            J = pin.getFrameJacobian(self._model, self._data(), fid, _WORLD_ALIGNED)
            self._jacobians[fid] = np.array(J)
        return self._jacobians[fid]

    def frame_bias_acceleration_world(self, frame: str | None = None) -> FloatArray:
        """``J̇ q̇`` (6,) for the world-aligned Jacobian: the frame's classical acceleration
        [m/s², rad/s²] when ``q̈ = 0``, linear part first."""
        fid = self._robot._frame(frame)
        if fid not in self._bias:
            data = self._data()
            pin.forwardKinematics(self._model, data, self.q, self.v, np.zeros(self._robot.dof))
            acc = pin.getFrameClassicalAcceleration(self._model, data, fid, _WORLD_ALIGNED)
            self._bias[fid] = np.array(acc.vector)
        return self._bias[fid]

    def operational_space(
        self,
        frame: str | None = None,
        *,
        singular_threshold: float = 1e-2,
        max_damping: float = 1e-2,
        axes: TaskAxes | None = None,
    ) -> OperationalSpaceTerms:
        """Operational-space terms of ``frame`` (default: the tool) for the task coordinates
        ``axes`` selects (default: all six).

        ``Λ⁻¹ = J_s M⁻¹ J_sᵀ``, with ``J_s`` the selected rows of the world-aligned Jacobian,
        is inverted exactly while its smallest eigenvalue stays above ``singular_threshold``;
        below it, Chiaverini's variable damping (:func:`damped_inverse`) grows smoothly, so
        ``Λ`` stays bounded at a singularity. A position-only task (``TaskAxes.POSITION``) has
        a regular 3×3 ``Λ⁻¹`` on arms with fewer than six joints, whose 6×6 one is singular.

        Args:
            frame: Task frame name.
            singular_threshold: Eigenvalue of ``Λ⁻¹`` [1/kg] below which damping starts.
            max_damping: Damping ``λ²`` [1/kg²] reached at an exact singularity.
            axes: The task coordinates; ``None`` (default) is the full 6-D task.
        """
        fid = self._robot._frame(frame)
        count = 6 if axes is None else axes.count
        key = (fid, singular_threshold, max_damping, count)
        if key not in self._osc:
            J = self.frame_jacobian_world(frame)
            bias = self.frame_bias_acceleration_world(frame)
            if axes is not None and count < 6:  # the selected rows: views of the cached arrays
                J, bias = J[axes.rows], bias[axes.rows]
            Minv_JT = self.solve_mass(J.T)
            inv, eigvecs, damping = damped_inverse(J @ Minv_JT, singular_threshold, max_damping)
            Lambda = (eigvecs * inv) @ eigvecs.T
            J_bar = Minv_JT @ Lambda
            coriolis = self.h - self.g
            mu = J_bar.T @ coriolis - Lambda @ bias
            p = J_bar.T @ self.g
            self._osc[key] = OperationalSpaceTerms(Lambda, mu, p, J, J_bar, damping)
        return self._osc[key]


class DeferredDynamicsTerms(DynamicsTerms):
    """A :class:`DynamicsTerms` that runs Pinocchio only when a term is first read
    (:meth:`RobotModel.deferred_at`); ``M`` [kg·m²] and ``h`` [N·m] too are computed on first
    access, at ``q`` [rad] and ``v`` [rad/s]."""

    def __init__(self, robot: RobotModel, q: FloatArray, v: FloatArray) -> None:
        self._robot = robot
        self._model = robot._model
        self.q = q
        self.v = v
        self._g = None
        self._C = None
        self._M_inv = None
        self._poses = {}
        self._jacobians = {}
        self._bias = {}
        self._osc = {}

    def __getattr__(self, name: str) -> FloatArray:
        # Called only for attributes not set yet: M and h, filled from one computeAllTerms.
        if name == "M":
            self.M = _symmetric(self._data().M)
            return self.M
        if name == "h":
            self.h = np.array(self._data().nle)
            return self.h
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


def damped_inverse(
    Lambda_inv: FloatArray, singular_threshold: float, max_damping: float
) -> tuple[FloatArray, FloatArray, float]:
    """The inverse of ``Λ⁻¹ = J M⁻¹ Jᵀ`` in its eigenbasis, with Chiaverini's variable damping.

    With ``σ`` the smallest eigenvalue of ``Λ⁻¹`` (floored at 0), the damping is
    ``λ² = max_damping (1 − (σ/singular_threshold)²)`` below the threshold and 0 above it, so it
    grows smoothly from 0 to ``max_damping`` as the frame approaches a singularity, and each
    eigenvalue ``s`` is inverted as ``s / (s² + λ²)`` (exactly ``1/s`` when undamped): the
    inverse stays bounded by ``1 / (2λ)`` at a singularity. The one place this formula lives;
    every law that inverts ``Λ⁻¹`` uses it.

    Args:
        Lambda_inv: Symmetric positive semi-definite (m, m) matrix [1/kg, ...].
        singular_threshold: Eigenvalue [1/kg] below which damping starts, positive.
        max_damping: Damping ``λ²`` [1/kg²] reached at an exact singularity.

    Returns:
        ``(inverse, vectors, damping)``: the damped inverse eigenvalues (m,), the orthonormal
        eigenvectors as columns (m, m), and ``λ²`` (0 away from singularities); the damped
        inverse is ``vectors @ diag(inverse) @ vectors.T``.
    """
    eigenvalues, vectors = np.linalg.eigh(Lambda_inv)
    smallest = max(float(eigenvalues[0]), 0.0)
    if smallest >= singular_threshold:
        return 1.0 / eigenvalues, vectors, 0.0
    damping = max_damping * (1.0 - (smallest / singular_threshold) ** 2)
    inverse: FloatArray = eigenvalues / (eigenvalues**2 + damping)
    return inverse, vectors, damping


def _symmetric(upper: FloatArray) -> FloatArray:
    """A symmetric copy of a matrix whose upper triangle only is valid (Pinocchio's CRBA and
    ``computeMinverse`` fill just that)."""
    n = upper.shape[0]
    lower = _LOWER_INDICES.get(n)
    if lower is None:
        lower = _LOWER_INDICES[n] = np.tril_indices(n, -1)
    result = np.array(upper)
    result[lower] = result.T[lower]  # fancy indexing: several times faster than np.triu
    return result


_LOWER_INDICES: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def parsed_position_limits(model: pin.Model) -> tuple[FloatArray, FloatArray]:
    """The file's joint position limits [rad or m], ``∓inf`` where it sets none.

    Parsers report "no limit" as ±max float or as an empty range: ``lower = upper = 0`` is
    also how CAD exporters leave a ``<limit>`` they did not fill in, and a joint that cannot
    move at all would be a fixed joint. The model and the MuJoCo plant read limits this one
    way, so the two never disagree on which joints are limited.
    """
    lo = np.asarray(model.lowerPositionLimit, dtype=float)
    hi = np.asarray(model.upperPositionLimit, dtype=float)
    unlimited = ~(lo < hi) | (np.abs(lo) > 1e10) | (np.abs(hi) > 1e10)
    return np.where(unlimited, -np.inf, lo), np.where(unlimited, np.inf, hi)


def _limits_from_pinocchio(model: pin.Model) -> JointLimits:
    n = model.nv
    inf = np.full(n, np.inf)

    def positive_or_inf(values: FloatArray) -> FloatArray:
        # Parsers write "none" as 0 or as the largest float; both mean unlimited.
        values = np.asarray(values, dtype=float)
        return np.where((values > 0) & (values < 1e10), values, np.inf)

    lo, hi = parsed_position_limits(model)
    return JointLimits(
        position_min=lo,
        position_max=hi,
        velocity_max=positive_or_inf(model.velocityLimit),
        torque_max=positive_or_inf(model.effortLimit),
        acceleration_max=inf,
        jerk_max=inf,
        torque_rate_max=inf,
    )
