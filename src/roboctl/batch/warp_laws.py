# Warp's array methods (numpy, assign, zero_) carry no annotations.
# mypy: disable-error-code="no-untyped-call"
"""Joint laws for every world of a :class:`~roboctl.batch.warp_plant.BatchedWarpPlant`, on
its device: PD + gravity, computed torque, joint impedance and a (residual) policy, each a few
Warp kernels over ``(N, n)`` float32 arrays, on each world's own dynamics terms (MuJoCo
Warp's, perturbations included: :meth:`BatchedWarpPlant.device_terms`).

With :meth:`BatchedWarpPlant.step_device`, a closed loop runs with nothing leaving the device
but the plant's one-integer finiteness check a step::

    law = DevicePDGravity(plant, gains)
    reading = plant.reset(q0)  # host, once
    state = plant.step_device(np.zeros((N, n)))
    for _ in range(ticks):
        state = plant.step_device(law.compute(state.q, state.v, reference))

Each law is the formula of its NumPy counterpart in :mod:`roboctl.batch.laws` on
:class:`~roboctl.batch.laws.SimulatorDynamics` (the simulator's own terms), evaluated in
float32: they agree to float32 round-off (``tests/batch/test_warp_laws.py`` states the bound),
not bit for bit. Friction compensation is not offered on the device (the NumPy laws have it).
The terms cost one MuJoCo Warp position-and-velocity pass each: one for PD + gravity and
computed torque, three for joint impedance's PD+ (``C q̇_d`` by polarisation, as
:meth:`SimulatorDynamics.pd_plus` does).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple, no_type_check

import numpy as np
import warp as wp

from roboctl.batch.laws import per_world_gains
from roboctl.batch.warp_plant import BatchedWarpPlant
from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.computed_torque import ComputedTorqueController
from roboctl.controllers.joint.joint_impedance import (
    JointImpedanceFeedforward,
    JointImpedanceGains,
    check_feedforward,
)
from roboctl.controllers.joint.pd_gravity import PDGravityController
from roboctl.errors import DimensionMismatch
from roboctl.learning.numpy_actor import NumpyActor
from roboctl.learning.policy_interface import (
    OBSERVATION_BOUND,
    PolicyInterface,
    observation_scales,
)


class DeviceJointReference(NamedTuple):
    """Joint references of every world on the plant's device, (N, n) float32 each.

    Attributes:
        q: Positions [rad].
        v: Velocities [rad/s].
        a: Accelerations [rad/s²].
    """

    q: wp.array[Any]
    v: wp.array[Any]
    a: wp.array[Any]

    @classmethod
    def from_host(cls, plant: BatchedWarpPlant, q: Any, v: Any, a: Any) -> DeviceJointReference:
        """Positions [rad], velocities [rad/s] and accelerations [rad/s²] as host rows (N, n),
        or one (n,) row for every world, copied to ``plant``'s device."""
        return cls(
            _world_rows("q", q, plant), _world_rows("v", v, plant), _world_rows("a", a, plant)
        )


@wp.kernel
@no_type_check  # a Warp kernel: compiled by Warp, not Python that mypy can check
def _pd_terms(
    q: wp.array2d[wp.float32],
    v: wp.array2d[wp.float32],
    q_ref: wp.array2d[wp.float32],
    v_ref: wp.array2d[wp.float32],
    kp: wp.array2d[wp.float32],
    kd: wp.array2d[wp.float32],
    base: wp.array2d[wp.float32],
    out: wp.array2d[wp.float32],
) -> None:
    """``out = base + kp (q_ref − q) + kd (v_ref − v)`` (the NumPy laws' order of sums)."""
    i, j = wp.tid()
    out[i, j] = base[i, j] + kp[i, j] * (q_ref[i, j] - q[i, j]) + kd[i, j] * (v_ref[i, j] - v[i, j])


@wp.kernel
@no_type_check  # a Warp kernel: compiled by Warp, not Python that mypy can check
def _add_scaled(
    x: wp.array2d[wp.float32],
    y: wp.array2d[wp.float32],
    scale: wp.float32,
    out: wp.array2d[wp.float32],
) -> None:
    """``out = x + scale · y``."""
    i, j = wp.tid()
    out[i, j] = x[i, j] + scale * y[i, j]


@wp.kernel
@no_type_check  # a Warp kernel: compiled by Warp, not Python that mypy can check
def _polarised(
    m_a: wp.array2d[wp.float32],
    h_plus: wp.array2d[wp.float32],
    h_minus: wp.array2d[wp.float32],
    g: wp.array2d[wp.float32],
    out: wp.array2d[wp.float32],
) -> None:
    """PD+'s feedforward ``M a_d + (h(v + v_d) − h(v − v_d)) / 4 + g``."""
    i, j = wp.tid()
    out[i, j] = m_a[i, j] + wp.float32(0.25) * (h_plus[i, j] - h_minus[i, j]) + g[i, j]


@wp.kernel
@no_type_check  # a Warp kernel: compiled by Warp, not Python that mypy can check
def _observe(
    q: wp.array2d[wp.float32],
    v: wp.array2d[wp.float32],
    q_ref: wp.array2d[wp.float32],
    v_ref: wp.array2d[wp.float32],
    a_ref: wp.array2d[wp.float32],
    home: wp.array[wp.float32],
    inverse_scale: wp.array[wp.float32],
    bound: wp.float32,
    out: wp.array2d[wp.float32],
) -> None:
    """:meth:`PolicyInterface.observe_batch`'s blocks ``q − q_home, q̇, e, ė, q̇_ref, q̈_ref``,
    scaled and clipped, one joint of one world per thread."""
    i, j = wp.tid()
    n = q.shape[1]
    out[i, j] = wp.clamp((q[i, j] - home[j]) * inverse_scale[j], -bound, bound)
    k = n + j
    out[i, k] = wp.clamp(v[i, j] * inverse_scale[k], -bound, bound)
    k = 2 * n + j
    out[i, k] = wp.clamp((q_ref[i, j] - q[i, j]) * inverse_scale[k], -bound, bound)
    k = 3 * n + j
    out[i, k] = wp.clamp((v_ref[i, j] - v[i, j]) * inverse_scale[k], -bound, bound)
    k = 4 * n + j
    out[i, k] = wp.clamp(v_ref[i, j] * inverse_scale[k], -bound, bound)
    k = 5 * n + j
    out[i, k] = wp.clamp(a_ref[i, j] * inverse_scale[k], -bound, bound)


#: What follows each layer, as :func:`_dense` codes: a hidden layer's activation, by
#: :class:`NumpyActor`'s names; the output layer's squash (``tanh``) or clip to [-1, 1].
_ACTIVATION_CODES = {"ReLU": 1, "Tanh": 2}
_SQUASH, _CLIP = _ACTIVATION_CODES["Tanh"], 3


@wp.kernel
@no_type_check  # a Warp kernel: compiled by Warp, not Python that mypy can check
def _dense(
    x: wp.array2d[wp.float32],
    weight: wp.array2d[wp.float32],
    bias: wp.array[wp.float32],
    activation: wp.int32,
    out: wp.array2d[wp.float32],
) -> None:
    """One layer ``act(W x + b)`` for one output of one world per thread (``activation``:
    1 ReLU, 2 tanh, 3 clip to [-1, 1], anything else none)."""
    i, k = wp.tid()
    total = bias[k]
    for j in range(x.shape[1]):
        total += weight[k, j] * x[i, j]
    if activation == 1:
        total = wp.max(total, wp.float32(0.0))
    elif activation == 2:
        total = wp.tanh(total)
    elif activation == 3:
        total = wp.clamp(total, wp.float32(-1.0), wp.float32(1.0))
    out[i, k] = total


@wp.kernel
@no_type_check  # a Warp kernel: compiled by Warp, not Python that mypy can check
def _residual(
    u: wp.array2d[wp.float32],
    scale: wp.array[wp.float32],
    base: wp.array2d[wp.float32],
    out: wp.array2d[wp.float32],
) -> None:
    """``out = clip(u, −1, 1) ⊙ τ_scale + base`` (the action map)."""
    i, j = wp.tid()
    out[i, j] = wp.clamp(u[i, j], wp.float32(-1.0), wp.float32(1.0)) * scale[j] + base[i, j]


class DeviceDynamics:
    """Each world's own terms on the device, from the plant's MuJoCo Warp model.

    Args:
        plant: The batch whose worlds' terms are used.
    """

    def __init__(self, plant: BatchedWarpPlant) -> None:
        self.plant = plant
        self._zeros = wp.zeros((plant.num_worlds, plant.dof), dtype=wp.float32, device=plant.device)

    def gravity(self, q: wp.array[Any]) -> wp.array[Any]:
        """``g(q)`` [N·m]: the bias at rest."""
        _, g = self.plant.device_terms(q, self._zeros)
        return g

    def inverse_dynamics(
        self, q: wp.array[Any], v: wp.array[Any], a: wp.array[Any]
    ) -> wp.array[Any]:
        """``M(q) a + C(q, q̇) q̇ + g(q)`` [N·m]."""
        m_a, bias = self.plant.device_terms(q, v, a)
        return _rows(self.plant, _add_scaled, m_a, bias, wp.float32(1.0))

    def pd_plus(
        self, q: wp.array[Any], v: wp.array[Any], v_d: wp.array[Any], a_d: wp.array[Any]
    ) -> wp.array[Any]:
        """``M a_d + C(q, q̇) q̇_d + g`` [N·m] (see :meth:`SimulatorDynamics.pd_plus`)."""
        plus = _rows(self.plant, _add_scaled, v, v_d, wp.float32(1.0))
        minus = _rows(self.plant, _add_scaled, v, v_d, wp.float32(-1.0))
        m_a, h_plus = self.plant.device_terms(q, plus, a_d)
        _, h_minus = self.plant.device_terms(q, minus)
        return _rows(self.plant, _polarised, m_a, h_plus, h_minus, self.gravity(q))


def _rows(plant: BatchedWarpPlant, kernel: Any, *inputs: Any) -> wp.array[Any]:
    """``kernel`` over every joint of every world of ``plant``, into a fresh (N, n) array."""
    out = wp.empty((plant.num_worlds, plant.dof), dtype=wp.float32, device=plant.device)
    wp.launch(kernel, dim=out.shape, inputs=list(inputs), outputs=[out], device=plant.device)
    return out


def _check_inputs(
    plant: BatchedWarpPlant, q: wp.array[Any], v: wp.array[Any], ref: DeviceJointReference
) -> None:
    """The state and the reference are (N, n) float32 on the plant's device (a one-line
    error before any kernel runs)."""
    for name, array in (("q", q), ("v", v), ("reference q", ref.q), ("reference v", ref.v),
                        ("reference a", ref.a)):  # fmt: skip
        plant.check_device_rows(name, array)


def _on_device(value: Any, device: Any) -> wp.array[Any]:
    """A float32 copy of ``value`` on ``device``."""
    array: wp.array[Any] = wp.array(np.ascontiguousarray(value, dtype=np.float32), device=device)
    return array


def _world_rows(name: str, value: Any, plant: BatchedWarpPlant) -> wp.array[Any]:
    """One row per world of ``plant`` on its device, (N, n) float32, from (N, n) rows or a
    single row, (n,) or (1, n), for every world."""
    N, n = plant.num_worlds, plant.dof
    array = np.asarray(value, dtype=float)
    if array.shape in ((n,), (1, n)):
        array = np.broadcast_to(array.reshape(n), (N, n))
    if array.shape != (N, n):
        raise DimensionMismatch(name, (N, n), array.shape)
    return _on_device(array, plant.device)


class _DevicePDLaw:
    """What PD + gravity and computed torque share: PD gains per world on the device."""

    def __init__(self, plant: BatchedWarpPlant, gains: PDGains | Sequence[PDGains]) -> None:
        each = per_world_gains(gains, PDGains, plant.dof)
        self.dynamics = DeviceDynamics(plant)
        self._kp = _world_rows("kp", [g.kp for g in each], plant)
        self._kd = _world_rows("kd", [g.kd for g in each], plant)

    def reset(self) -> None:
        """Nothing to clear: the law has no memory."""


class DevicePDGravity(_DevicePDLaw):
    """:class:`~roboctl.batch.laws.BatchedPDGravity` on the device:
    ``τ = g(q) + Kp (q_ref − q) + Kd (q̇_ref − q̇)`` with each world's own ``g``.

    Args:
        plant: The batch (its device and its worlds' terms).
        gains: One gain set for all worlds, or one per world [N·m/rad, N·m·s/rad].
    """

    def compute(
        self, q: wp.array[Any], v: wp.array[Any], ref: DeviceJointReference
    ) -> wp.array[Any]:
        """Joint torques [N·m] of every world, (N, n) float32 on the device."""
        dynamics = self.dynamics
        _check_inputs(dynamics.plant, q, v, ref)
        g = dynamics.gravity(q)
        return _rows(dynamics.plant, _pd_terms, q, v, ref.q, ref.v, self._kp, self._kd, g)


class DeviceComputedTorque(_DevicePDLaw):
    """:class:`~roboctl.batch.laws.BatchedComputedTorque` on the device:
    ``τ = M(q) (q̈_ref + Kp e + Kd ė) + C(q, q̇) q̇ + g(q)`` with each world's own terms.

    Args:
        plant: The batch.
        gains: Outer-loop gains [1/s², 1/s], one set for all worlds or one per world.
    """

    def compute(
        self, q: wp.array[Any], v: wp.array[Any], ref: DeviceJointReference
    ) -> wp.array[Any]:
        """Joint torques [N·m] of every world, (N, n) float32 on the device."""
        dynamics = self.dynamics
        _check_inputs(dynamics.plant, q, v, ref)
        a = _rows(dynamics.plant, _pd_terms, q, v, ref.q, ref.v, self._kp, self._kd, ref.a)
        return dynamics.inverse_dynamics(q, v, a)


class DeviceJointImpedance:
    """:class:`~roboctl.batch.laws.BatchedJointImpedance` on the device:
    ``τ = K (q_d − q) + D (q̇_d − q̇) + [M q̈_d + C q̇_d +] g`` with each world's own terms.

    Args:
        plant: The batch.
        gains: Stiffness [N·m/rad] and damping [N·m·s/rad], one set or one per world.
        feedforward: PD+ (default) or gravity only.
    """

    def __init__(
        self,
        plant: BatchedWarpPlant,
        gains: JointImpedanceGains | Sequence[JointImpedanceGains],
        *,
        feedforward: JointImpedanceFeedforward = JointImpedanceFeedforward.PD_PLUS,
    ) -> None:
        check_feedforward(feedforward)
        each = per_world_gains(gains, JointImpedanceGains, plant.dof)
        self.dynamics = DeviceDynamics(plant)
        self._K = _world_rows("stiffness", [g.stiffness for g in each], plant)
        self._D = _world_rows("damping", [g.damping for g in each], plant)
        self._pd_plus = feedforward is JointImpedanceFeedforward.PD_PLUS

    def reset(self) -> None:
        """Nothing to clear: the law has no memory."""

    def compute(
        self, q: wp.array[Any], v: wp.array[Any], ref: DeviceJointReference
    ) -> wp.array[Any]:
        """Joint torques [N·m] of every world, (N, n) float32 on the device."""
        dynamics = self.dynamics
        _check_inputs(dynamics.plant, q, v, ref)
        feedforward = dynamics.pd_plus(q, v, ref.v, ref.a) if self._pd_plus else dynamics.gravity(q)
        return _rows(dynamics.plant, _pd_terms, q, v, ref.q, ref.v, self._K, self._D, feedforward)


class DevicePolicyLaw:
    """:class:`~roboctl.batch.laws.BatchedPolicyLaw` on the device:
    ``τ = τ_base + ρ π(o) ⊙ τ_scale`` (residual on PD + gravity or computed torque) or
    ``τ = π(o) ⊙ τ_scale``, with the observation, the actor's layers and the base law all
    Warp kernels.

    Args:
        actor: The policy's deterministic actor (its weights go to the device as float32).
        interface: The training environment's observation and action map.
        plant: The batch; the base law runs on its worlds' own terms.

    Raises:
        DimensionMismatch: If the actor, the interface and the plant disagree on sizes.
    """

    def __init__(
        self, actor: NumpyActor, interface: PolicyInterface, plant: BatchedWarpPlant
    ) -> None:
        n = plant.dof
        if interface.dof != n:
            raise DimensionMismatch("policy interface joints", (n,), (interface.dof,))
        sizes = actor.layer_sizes
        if sizes[0] != interface.observation_size or actor.output_size != n:
            raise DimensionMismatch(
                "actor layers", (interface.observation_size, n), (sizes[0], actor.output_size)
            )
        device = plant.device
        self.plant = plant

        arrays = actor.to_arrays()
        count = len(actor.activation_names) + 1
        codes = [_ACTIVATION_CODES[a] for a in actor.activation_names]
        codes.append(_SQUASH if actor.squash else _CLIP)
        self._layers = [
            (
                _on_device(arrays[f"layers.{i}.weight"], device),
                _on_device(arrays[f"layers.{i}.bias"], device),
                code,
            )
            for i, code in zip(range(count), codes, strict=True)
        ]
        self._home = _on_device(interface.model.home, device)
        scales = np.asarray(observation_scales(interface.config), dtype=float)
        self._inverse_scale = _on_device(np.repeat(1.0 / scales, n), device)
        self._scale = _on_device(interface.action_torque_scale, device)
        self._zeros = wp.zeros((plant.num_worlds, n), dtype=wp.float32, device=device)
        base = interface.base
        self.base: DevicePDGravity | DeviceComputedTorque | None = None
        if isinstance(base, PDGravityController):
            self.base = DevicePDGravity(plant, base.gains)
        elif isinstance(base, ComputedTorqueController):
            self.base = DeviceComputedTorque(plant, base.gains)

    def reset(self) -> None:
        """Nothing to clear: the actor is a function of the observation."""

    def observe(
        self, q: wp.array[Any], v: wp.array[Any], ref: DeviceJointReference
    ) -> wp.array[Any]:
        """The observations [-] of every world, (N, 6n) float32 on the device."""
        plant = self.plant
        _check_inputs(plant, q, v, ref)
        N, n = plant.num_worlds, plant.dof
        out = wp.empty((N, 6 * n), dtype=wp.float32, device=plant.device)
        wp.launch(
            _observe,
            dim=(N, n),
            inputs=[q, v, ref.q, ref.v, ref.a, self._home, self._inverse_scale,
                    wp.float32(OBSERVATION_BOUND)],
            outputs=[out],
            device=plant.device,
        )  # fmt: skip
        return out

    def actions(self, observations: wp.array[Any]) -> wp.array[Any]:
        """The actor's mean actions [-] in [-1, 1], (N, n) float32 on the device."""
        x = observations
        device = self.plant.device
        for weight, bias, code in self._layers:
            out = wp.empty((x.shape[0], weight.shape[0]), dtype=wp.float32, device=device)
            wp.launch(_dense, dim=out.shape, inputs=[x, weight, bias, code], outputs=[out],
                      device=device)  # fmt: skip
            x = out
        return x

    def compute(
        self, q: wp.array[Any], v: wp.array[Any], ref: DeviceJointReference
    ) -> wp.array[Any]:
        """Joint torques [N·m] of every world, (N, n) float32 on the device."""
        u = self.actions(self.observe(q, v, ref))
        base = self._zeros if self.base is None else self.base.compute(q, v, ref)
        out = wp.empty(u.shape, dtype=wp.float32, device=self.plant.device)
        wp.launch(_residual, dim=u.shape, inputs=[u, self._scale, base], outputs=[out],
                  device=self.plant.device)  # fmt: skip
        return out
