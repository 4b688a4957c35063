"""Joint-space control laws for N robots at once: one vectorised NumPy evaluation per tick.

Each law is its single-robot counterpart in ``roboctl.controllers.joint`` (same formula, same
order of operations, so the same torques to round-off) applied to every row of ``(N, n)``
arrays. The dynamics terms come from one of two sources, the user's choice:

- :class:`ModelDynamics`: Pinocchio, per world — the controller's *belief* (the nominal model
  for every world, or one perturbed model per world). Cost per world and tick on the Panda
  (medians, shared 2-core machine): ``g`` 4 µs, RNEA 4 µs (gravity and computed torque),
  ``M, C, g`` 45 µs (joint impedance PD+).
- :class:`SimulatorDynamics`: each world's own MuJoCo terms — the *truth*, perturbations
  included (a perfectly informed controller: an upper bound on what model knowledge buys).
  Cost per world and tick: one ``mj_forward`` through the world's MujocoPlant, 25 µs, per
  term set: one for ``g`` or ``M, h``, three for PD+ (``C q̇_d`` by polarisation, see
  :meth:`SimulatorDynamics.pd_plus`).

Both loop over worlds in Python around one C call each; the law arithmetic is one NumPy call
for all worlds.

:func:`batched_law` maps a single-robot law to its batched form where one exists whose rows
equal it bit for bit on :class:`ModelDynamics` of its own model — PD + gravity, computed
torque, sliding mode (:class:`BatchedSlidingMode`) and H∞ (:class:`BatchedHInfinity`, whose
state-space update stays one matrix–vector product per world: a stacked product would sum in
another order) — which is what lets a batched sweep give the process pool's records exactly.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, NamedTuple, Protocol, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

from roboctl.batch.plant import BatchedMujocoPlant
from roboctl.controllers.controller import Controller
from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.computed_torque import ComputedTorqueController
from roboctl.controllers.joint.hinf import HInfinityController
from roboctl.controllers.joint.joint_impedance import (
    JointImpedanceFeedforward,
    JointImpedanceGains,
    check_feedforward,
)
from roboctl.controllers.joint.pd_gravity import FrictionVelocity, PDGravityController
from roboctl.controllers.joint.sliding_mode import SlidingModeController, SwitchingFunction
from roboctl.errors import DimensionMismatch
from roboctl.models.friction import JointFriction
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray

if TYPE_CHECKING:
    from roboctl.learning.policy_interface import PolicyInterface


class BatchJointReference(NamedTuple):
    """Joint references of every world, one row each (or one ``(n,)`` row shared by every
    world: the laws broadcast it).

    Attributes:
        q: Positions [rad], (N, n) or (n,).
        v: Velocities [rad/s], (N, n) or (n,).
        a: Accelerations [rad/s²], (N, n) or (n,).
    """

    q: FloatArray
    v: FloatArray
    a: FloatArray


class BatchDynamics(Protocol):
    """Dynamics terms of N robots at N states (rows of ``(N, n)`` arrays)."""

    @property
    def num_worlds(self) -> int:
        """Number of worlds ``N``."""
        ...

    @property
    def dof(self) -> int:
        """Joints per world."""
        ...

    def gravity(self, q: FloatArray) -> FloatArray:
        """``g(q)`` [N·m], (N, n)."""
        ...

    def inverse_dynamics(self, q: FloatArray, v: FloatArray, a: FloatArray) -> FloatArray:
        """``M(q) a + C(q, v) v + g(q)`` [N·m], (N, n)."""
        ...

    def pd_plus(self, q: FloatArray, v: FloatArray, v_d: FloatArray, a_d: FloatArray) -> FloatArray:
        """``M(q) a_d + C(q, v) v_d + g(q)`` [N·m] (PD+ feedforward), (N, n)."""
        ...


class ModelDynamics:
    """Pinocchio terms per world: one shared model (nominal) or one model per world.

    Args:
        models: The controller's model for every world, or a sequence of ``N`` models (e.g.
            ``model.perturbed(...)`` per world).
        num_worlds: ``N`` when one model is given for all.
    """

    def __init__(
        self, models: RobotModel | Sequence[RobotModel], num_worlds: int | None = None
    ) -> None:
        if isinstance(models, RobotModel):
            if num_worlds is None or num_worlds < 1:
                raise ValueError(
                    f"num_worlds must be a positive count with one shared model, got {num_worlds}"
                )
            self.models: tuple[RobotModel, ...] = (models,) * num_worlds
        else:
            self.models = tuple(models)
            if not self.models or (num_worlds is not None and num_worlds != len(self.models)):
                raise ValueError(
                    f"give one model per world: got {len(self.models)} models for "
                    f"num_worlds={num_worlds}"
                )
        dofs = {m.dof for m in self.models}
        if len(dofs) != 1:
            raise ValueError(f"every world's model needs the same joints; got dofs {sorted(dofs)}")
        self._dof = dofs.pop()

    @property
    def num_worlds(self) -> int:
        """Number of worlds ``N``."""
        return len(self.models)

    @property
    def dof(self) -> int:
        """Joints per world."""
        return self._dof

    def gravity(self, q: FloatArray) -> FloatArray:
        """``g(q)`` [N·m], one Pinocchio gravity pass per world."""
        return np.array([m.gravity(qi) for m, qi in zip(self.models, q, strict=True)])

    def inverse_dynamics(self, q: FloatArray, v: FloatArray, a: FloatArray) -> FloatArray:
        """``M a + C v + g`` [N·m], one RNEA pass per world."""
        return np.array(
            [m.rnea(qi, vi, ai) for m, qi, vi, ai in zip(self.models, q, v, a, strict=True)]
        )

    def pd_plus(self, q: FloatArray, v: FloatArray, v_d: FloatArray, a_d: FloatArray) -> FloatArray:
        """``M a_d + C(q, v) v_d + g`` [N·m]: ``computeAllTerms`` and the Coriolis matrix per
        world."""
        out = np.empty_like(q)
        for i, m in enumerate(self.models):
            terms = m.at(q[i], v[i])
            out[i] = terms.M @ a_d[i]
            out[i] += terms.C @ v_d[i]
            out[i] += terms.g
        return out


class SimulatorDynamics:
    """Each world's own MuJoCo terms, perturbations included (see the module docstring).

    Args:
        plant: The batch whose worlds' terms are used.
    """

    def __init__(self, plant: BatchedMujocoPlant) -> None:
        self.plant = plant

    @property
    def num_worlds(self) -> int:
        """Number of worlds ``N``."""
        return self.plant.num_worlds

    @property
    def dof(self) -> int:
        """Joints per world."""
        return self.plant.dof

    def gravity(self, q: FloatArray) -> FloatArray:
        """``g(q)`` [N·m]: one ``mj_forward`` at rest per world."""
        return self.plant.gravity(q)

    def inverse_dynamics(self, q: FloatArray, v: FloatArray, a: FloatArray) -> FloatArray:
        """``M a + (C v + g)`` [N·m]: one ``mj_forward`` per world, then a batched product."""
        M, bias = self.plant.dynamics_terms(q, v)
        result: FloatArray = np.einsum("nij,nj->ni", M, a) + bias
        return result

    def pd_plus(self, q: FloatArray, v: FloatArray, v_d: FloatArray, a_d: FloatArray) -> FloatArray:
        """``M a_d + C(q, v) v_d + g`` [N·m], three ``mj_forward`` per world.

        MuJoCo gives only ``h(u) = C(q, u) u + g``. The Christoffel ``C`` (Pinocchio's, which
        the single-robot law uses) is ``C(q, u) w = Γ(u, w)`` with ``Γ`` symmetric bilinear, so
        ``C(q, v) v_d = (h(v + v_d) − h(v − v_d)) / 4`` exactly (gravity cancels).
        """
        M, h_plus = self.plant.dynamics_terms(q, v + v_d)  # M depends on q only
        _, h_minus = self.plant.dynamics_terms(q, v - v_d)
        result: FloatArray = (
            np.einsum("nij,nj->ni", M, a_d) + 0.25 * (h_plus - h_minus) + self.plant.gravity(q)
        )
        return result


def _stacked(name: str, values: Sequence[FloatArray], num_worlds: int, dof: int) -> FloatArray:
    """One gain row per world, (N, n); a single row broadcasts."""
    array: FloatArray = np.asarray(values, dtype=float)
    if array.shape == (1, dof):
        row: FloatArray = array[0]
        return row
    if array.shape != (num_worlds, dof):
        raise DimensionMismatch(name, (num_worlds, dof), array.shape)
    return array


_Gains = TypeVar("_Gains", PDGains, JointImpedanceGains)


def per_world_gains(gains: _Gains | Sequence[_Gains], kind: type[_Gains], dof: int) -> list[_Gains]:
    """One gain set for every world, or one per world, each for ``dof`` joints."""
    each = [gains] if isinstance(gains, kind) else list(cast(Sequence[_Gains], gains))
    return [g.for_dof(dof) for g in each]


def _pd_gains(
    gains: PDGains | Sequence[PDGains], dynamics: BatchDynamics
) -> tuple[FloatArray, FloatArray]:
    each = per_world_gains(gains, PDGains, dynamics.dof)
    n, N = dynamics.dof, dynamics.num_worlds
    return _stacked("kp", [g.kp for g in each], N, n), _stacked("kd", [g.kd for g in each], N, n)


def _check_friction(friction: JointFriction | None, dof: int, velocity: FrictionVelocity) -> None:
    if not isinstance(velocity, FrictionVelocity):
        raise TypeError(
            f"friction_velocity must be a FrictionVelocity member, got {velocity!r}; "
            f"choose one of {', '.join(m.name for m in FrictionVelocity)}"
        )
    if friction is not None and friction.dof != dof:
        raise DimensionMismatch("friction", (dof,), (friction.dof,))


class _BatchedPDLaw:
    """What PD + gravity and computed torque share: PD gains per world and an optional
    friction compensation, evaluated at the reference or the measured velocity."""

    def __init__(
        self,
        dynamics: BatchDynamics,
        gains: PDGains | Sequence[PDGains],
        *,
        friction: JointFriction | None = None,
        friction_velocity: FrictionVelocity = FrictionVelocity.REFERENCE,
    ) -> None:
        _check_friction(friction, dynamics.dof, friction_velocity)
        self.dynamics = dynamics
        self._kp, self._kd = _pd_gains(gains, dynamics)
        self.friction = friction
        self._friction_on_reference = friction_velocity is FrictionVelocity.REFERENCE

    def reset(self) -> None:
        """Nothing to clear: the law has no memory."""

    def _with_friction(self, tau: FloatArray, v: FloatArray, ref: BatchJointReference) -> None:
        """Add the friction compensation [N·m] to ``tau`` in place."""
        if self.friction is not None:
            tau += self.friction.torque(ref.v if self._friction_on_reference else v)


class BatchedPDGravity(_BatchedPDLaw):
    """:class:`~roboctl.controllers.joint.pd_gravity.PDGravityController` for N robots:
    ``τ = Kp (q_ref − q) + Kd (q̇_ref − q̇) + g(q) [+ τ_f]``, row by row.

    Args:
        dynamics: Where ``g`` comes from (:class:`ModelDynamics` or :class:`SimulatorDynamics`).
        gains: One gain set for all worlds, or one per world [N·m/rad, N·m·s/rad].
        friction: Friction law compensated in every world; ``None`` for none.
        friction_velocity: Which velocity the friction law is evaluated at.
    """

    def compute(self, q: FloatArray, v: FloatArray, ref: BatchJointReference) -> FloatArray:
        """Joint torques [N·m] of every world, (N, n)."""
        # The single law's order of sums (g first), so each row is its torque bit for bit.
        tau = self.dynamics.gravity(q)
        tau += self._kp * (ref.q - q)
        tau += self._kd * (ref.v - v)
        self._with_friction(tau, v, ref)
        return tau


class BatchedComputedTorque(_BatchedPDLaw):
    """:class:`~roboctl.controllers.joint.computed_torque.ComputedTorqueController` for N
    robots: ``τ = ID(q, q̇, q̈_ref + Kp e + Kd ė) [+ τ_f]``, row by row.

    Args:
        dynamics: Where the inverse dynamics come from.
        gains: Outer-loop gains [1/s², 1/s], one set for all worlds or one per world.
        friction: Friction law compensated in every world; ``None`` for none.
        friction_velocity: Which velocity the friction law is evaluated at.
    """

    def compute(self, q: FloatArray, v: FloatArray, ref: BatchJointReference) -> FloatArray:
        """Joint torques [N·m] of every world, (N, n)."""
        a = self._kp * (ref.q - q)
        a += self._kd * (ref.v - v)
        a += ref.a
        tau = self.dynamics.inverse_dynamics(q, v, a)
        self._with_friction(tau, v, ref)
        return tau


class BatchedJointImpedance:
    """:class:`~roboctl.controllers.joint.joint_impedance.JointImpedanceController` for N
    robots: ``τ = K (q_d − q) + D (q̇_d − q̇) + [M q̈_d + C q̇_d +] g``, row by row.

    Args:
        dynamics: Where ``M, C, g`` come from.
        gains: Stiffness [N·m/rad] and damping [N·m·s/rad], one set or one per world.
        feedforward: PD+ (default) or gravity only.
    """

    def __init__(
        self,
        dynamics: BatchDynamics,
        gains: JointImpedanceGains | Sequence[JointImpedanceGains],
        *,
        feedforward: JointImpedanceFeedforward = JointImpedanceFeedforward.PD_PLUS,
    ) -> None:
        check_feedforward(feedforward)
        self.dynamics = dynamics
        each = per_world_gains(gains, JointImpedanceGains, dynamics.dof)
        n, N = dynamics.dof, dynamics.num_worlds
        self._K = _stacked("stiffness", [g.stiffness for g in each], N, n)
        self._D = _stacked("damping", [g.damping for g in each], N, n)
        self._pd_plus = feedforward is JointImpedanceFeedforward.PD_PLUS

    def reset(self) -> None:
        """Nothing to clear: the law has no memory."""

    def compute(self, q: FloatArray, v: FloatArray, ref: BatchJointReference) -> FloatArray:
        """Joint torques [N·m] of every world, (N, n)."""
        tau = self._K * (ref.q - q)
        tau += self._D * (ref.v - v)
        if self._pd_plus:
            tau += self.dynamics.pd_plus(q, v, ref.v, ref.a)
        else:
            tau += self.dynamics.gravity(q)
        return tau


class BatchedSlidingMode:
    """:class:`~roboctl.controllers.joint.sliding_mode.SlidingModeController` for N robots:
    ``τ = ID(q, q̇, q̈_ref + λ ė) + K switch(s)``, ``s = ė + λ e``, row by row, with the
    single law's order of operations (each row is its torque bit for bit on
    :class:`ModelDynamics`).

    Args:
        dynamics: Where the inverse dynamics come from.
        controller: The single-robot law whose gains and switching function every world uses.
    """

    def __init__(self, dynamics: BatchDynamics, controller: SlidingModeController) -> None:
        if controller.dof != dynamics.dof:
            raise DimensionMismatch("controller", (dynamics.dof,), (controller.dof,))
        self.dynamics = dynamics
        gains = controller.gains
        self._lambda = gains.bandwidth
        self._K = gains.switching_gain
        self._inverse_layer = 1.0 / gains.boundary_layer
        self._saturate = controller.switching is SwitchingFunction.SATURATION

    def reset(self) -> None:
        """Nothing to clear: the law has no memory."""

    def compute(self, q: FloatArray, v: FloatArray, ref: BatchJointReference) -> FloatArray:
        """Joint torques [N·m] of every world, (N, n)."""
        de = ref.v - v
        lambda_de = self._lambda * de
        s = self._lambda * (ref.q - q)
        s += de
        lambda_de += ref.a
        tau = self.dynamics.inverse_dynamics(q, v, lambda_de)
        if self._saturate:
            s *= self._inverse_layer
            tau += self._K * np.minimum(np.maximum(s, -1.0), 1.0)
        else:
            tau += self._K * np.sign(s)
        return tau


class BatchedHInfinity:
    """:class:`~roboctl.controllers.joint.hinf.HInfinityController` for N robots:
    ``τ = ID(q, q̇, q̈_ref + u)`` with each world's own H∞ states.

    The state-space update ``[x⁺; u] = S [x; e; ė]`` is one matrix–vector product per world
    with the single law's matrix ``S`` (a stacked matrix–matrix product would sum in another
    order and differ by ulps); the rest is vectorised.

    Args:
        dynamics: Where the inverse dynamics come from.
        controller: The single-robot law whose discretised H∞ loop every world runs.
    """

    def __init__(self, dynamics: BatchDynamics, controller: HInfinityController) -> None:
        if controller.dof != dynamics.dof:
            raise DimensionMismatch("controller", (dynamics.dof,), (controller.dof,))
        self.dynamics = dynamics
        self._step: FloatArray = controller.step_matrix  # the law's own matrix, not a copy
        dof = dynamics.dof
        self._n_x = dof * controller.controller_order
        self._stacked = np.zeros((dynamics.num_worlds, self._n_x + 2 * dof))  # [x; e; ė]

    def reset(self) -> None:
        """Clear every world's H∞ states."""
        self._stacked[:] = 0.0

    def compute(self, q: FloatArray, v: FloatArray, ref: BatchJointReference) -> FloatArray:
        """Joint torques [N·m] of every world, (N, n); advances the H∞ states one period."""
        n_x, dof, stacked, step = self._n_x, self.dynamics.dof, self._stacked, self._step
        np.subtract(ref.q, q, out=stacked[:, n_x : n_x + dof])
        np.subtract(ref.v, v, out=stacked[:, n_x + dof :])
        u = np.empty_like(q)
        for i in range(stacked.shape[0]):
            result = step @ stacked[i]
            stacked[i, :n_x] = result[:n_x]
            u[i] = result[n_x:]
        return self.dynamics.inverse_dynamics(q, v, ref.a + u)


class BatchedLaw(Protocol):
    """A joint law for N robots: ``reset`` before a run, ``compute`` once per tick."""

    def reset(self) -> None:
        """Clear the law's memory (every world)."""
        ...

    def compute(self, q: FloatArray, v: FloatArray, ref: BatchJointReference) -> FloatArray:
        """Joint torques [N·m] of every world, (N, n)."""
        ...


def batched_law(controller: Controller, dynamics: BatchDynamics) -> BatchedLaw | None:
    """The batched form of a single-robot law whose rows equal it bit for bit on
    :class:`ModelDynamics` of its model (PD + gravity, computed torque, sliding mode, H∞);
    ``None`` for a law without one (the caller runs it robot by robot)."""
    if type(controller) is PDGravityController:
        return BatchedPDGravity(
            dynamics,
            controller.gains,
            friction=controller.friction,
            friction_velocity=controller.friction_velocity,
        )
    if type(controller) is ComputedTorqueController:
        return BatchedComputedTorque(
            dynamics,
            controller.gains,
            friction=controller.friction,
            friction_velocity=controller.friction_velocity,
        )
    if type(controller) is SlidingModeController:
        return BatchedSlidingMode(dynamics, controller)
    if type(controller) is HInfinityController:
        return BatchedHInfinity(dynamics, controller)
    return None


BatchActor = Callable[[NDArray[np.float32]], FloatArray]


class BatchObservation:
    """:meth:`PolicyInterface.observe` for N robots: the same blocks, scales and clipping,
    row by row, in one NumPy call (:meth:`PolicyInterface.observe_batch`).

    Args:
        interface: The environment's observation and action map.
    """

    def __init__(self, interface: PolicyInterface) -> None:
        self.interface = interface

    def __call__(
        self, q: FloatArray, v: FloatArray, ref: BatchJointReference
    ) -> NDArray[np.float32]:
        """The observations [-] of every world, (N, 6n) float32."""
        return self.interface.observe_batch(q, v, ref.q, ref.v, ref.a)


class BatchedActionMap:
    """:class:`PolicyInterface`'s action map for N robots: ``τ = u ⊙ τ_scale`` or, residual,
    ``τ = τ_base + ρ u ⊙ τ_scale`` with the base law (PD + gravity or computed torque) run
    batched on ``dynamics``; and its observation (:class:`BatchObservation`).

    Args:
        interface: The training environment's observation and action map.
        dynamics: Where the base law's terms come from.
    """

    def __init__(self, interface: PolicyInterface, dynamics: BatchDynamics) -> None:
        if interface.dof != dynamics.dof:
            raise DimensionMismatch("dynamics", (interface.dof,), (dynamics.dof,))
        self.interface = interface
        self.observe = BatchObservation(interface)
        self.base: BatchedPDGravity | BatchedComputedTorque | None = None
        base = interface.base
        if isinstance(base, PDGravityController):
            self.base = BatchedPDGravity(
                dynamics,
                base.gains,
                friction=base.friction,
                friction_velocity=base.friction_velocity,
            )
        elif isinstance(base, ComputedTorqueController):
            self.base = BatchedComputedTorque(
                dynamics,
                base.gains,
                friction=base.friction,
                friction_velocity=base.friction_velocity,
            )
        self._scale = interface.action_torque_scale

    def torque(
        self, u: FloatArray, q: FloatArray, v: FloatArray, ref: BatchJointReference
    ) -> FloatArray:
        """Joint torques [N·m] of clipped actions ``u`` (N, n) (:meth:`PolicyInterface.torque`
        row by row)."""
        tau: FloatArray = u * self._scale
        if self.base is not None:
            tau += self.base.compute(q, v, ref)
        return tau


class BatchedPolicyLaw:
    """:class:`~roboctl.learning.policy_controller.PolicyController` for N robots:
    ``τ = τ_base + ρ π(o) ⊙ τ_scale`` (residual) or ``τ = π(o) ⊙ τ_scale``, the actor
    evaluated once on the ``(N, obs)`` batch (a torch policy's forward pass and a
    :class:`~roboctl.learning.numpy_actor.NumpyActor` both take rows).

    Args:
        actor: Maps ``(N, obs)`` observations to ``(N, n)`` actions in [-1, 1].
        interface: The training environment's observation and action map; its base law
            (if residual) is run batched on ``dynamics``.
        dynamics: Where the base law's terms come from.
    """

    def __init__(
        self, actor: BatchActor, interface: PolicyInterface, dynamics: BatchDynamics
    ) -> None:
        self.actor = actor
        self.action_map = BatchedActionMap(interface, dynamics)

    def reset(self) -> None:
        """Nothing to clear: the actor is a function of the observation."""

    def compute(self, q: FloatArray, v: FloatArray, ref: BatchJointReference) -> FloatArray:
        """Joint torques [N·m] of every world, (N, n)."""
        action_map = self.action_map
        action = np.asarray(self.actor(action_map.observe(q, v, ref)), dtype=float)
        return action_map.torque(clipped_actions(action, q.shape), q, v, ref)


def clipped_actions(action: FloatArray, shape: tuple[int, ...]) -> FloatArray:
    """Normalised actions [-] as float64 (N, n), clipped to [-1, 1]
    (:meth:`PolicyInterface.clipped_action` row by row)."""
    u: FloatArray = np.minimum(
        np.maximum(np.asarray(action, dtype=float).reshape(shape), -1.0), 1.0
    )
    return u
