"""PolicyInterface: what a policy observes and what its action means, shared by the
environment and the controller that runs the trained policy (so both agree exactly)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.computed_torque import (
    ComputedTorqueController,
)
from roboctl.controllers.joint.pd_gravity import PDGravityController
from roboctl.learning.action_mode import ActionMode
from roboctl.learning.env_config import EnvConfig
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, JointReference, RobotState

#: Observation entries are clipped to ±this after scaling: bounded, and large errors saturate.
OBSERVATION_BOUND = 10.0
#: The observation's blocks, in order, each one entry per joint (saved with every policy, so
#: a policy built on another layout is refused instead of fed the wrong inputs).
OBSERVATION_LAYOUT = (
    "q - q_home [rad]",
    "v [rad/s]",
    "q_ref - q [rad]",
    "v_ref - v [rad/s]",
    "v_ref [rad/s]",
    "a_ref [rad/s^2]",
)
#: Scales [rad, rad/s, rad/s²] that bring the observation's blocks to order one.
_POSITION_SCALE = 1.0
_VELOCITY_SCALE = 2.0
_VELOCITY_ERROR_SCALE = 1.0
_ACCELERATION_SCALE = 10.0


def observation_scales(config: EnvConfig) -> tuple[float, ...]:
    """The divisor of each :data:`OBSERVATION_LAYOUT` block, in the block's unit."""
    return (
        _POSITION_SCALE,
        _VELOCITY_SCALE,
        config.error_scale,
        _VELOCITY_ERROR_SCALE,
        _VELOCITY_SCALE,
        _ACCELERATION_SCALE,
    )


def resolved_torque_scale(config: EnvConfig, model: RobotModel) -> FloatArray:
    """Torque [N·m] per joint for a unit action: the config's, else the published torque
    limit where finite, else ``acceleration_scale · M_ii(home)`` (a unit action then gives
    about that joint acceleration)."""
    if config.torque_scale is not None:
        if len(config.torque_scale) not in (1, model.dof):
            raise ValueError(
                f"torque_scale has {len(config.torque_scale)} entries for a robot with "
                f"{model.dof} joints; give one per joint or a single value"
            )
        return np.broadcast_to(np.asarray(config.torque_scale, dtype=float), model.dof).copy()
    inertia_based = config.acceleration_scale * np.diag(model.mass_matrix(model.home))
    limit = model.limits.torque_max
    return np.where(np.isfinite(limit), limit, inertia_based)


def observation_size(dof: int) -> int:
    """Length of the observation of a robot with ``dof`` joints."""
    return len(OBSERVATION_LAYOUT) * dof


class PolicyInterface:
    """Observation and action map of a learning environment over one robot model.

    Observation, float32, each block one entry per joint, divided by a fixed scale and
    clipped to ±10: ``q − q_home`` [rad / 1], ``q̇`` [rad/s / 2], ``e = q_ref − q``
    [rad / σ_e], ``ė = q̇_ref − q̇`` [rad/s / 1], ``q̇_ref`` [rad/s / 2], ``q̈_ref`` [rad/s² / 10].

    Action ``u ∈ [-1, 1]ⁿ`` (clipped): ``τ = u ⊙ τ_scale`` in torque mode, or
    ``τ = τ_base + ρ u ⊙ τ_scale`` on a base controller in residual modes.

    Args:
        config: The environment's config.
        model: The controller's (nominal) model of the robot.
    """

    def __init__(self, config: EnvConfig, model: RobotModel) -> None:
        n = model.dof
        self.config = config
        self.model = model
        self.torque_scale = resolved_torque_scale(config, model)
        fraction = config.residual_fraction if config.action_mode.is_residual else 1.0
        self.action_torque_scale: FloatArray = fraction * self.torque_scale
        self.base: PDGravityController | ComputedTorqueController | None = None
        if config.action_mode is ActionMode.RESIDUAL_PD_GRAVITY:
            gains = PDGains.critically_damped(model, natural_frequency=config.natural_frequency)
            self.base = PDGravityController(model, gains)
        elif config.action_mode is ActionMode.RESIDUAL_COMPUTED_TORQUE:
            ct_gains = PDGains.from_natural_frequency(config.natural_frequency)
            self.base = ComputedTorqueController(model, ct_gains)
        self._inverse_scale = np.repeat(1.0 / np.asarray(observation_scales(config)), n)
        self._home = model.home.copy()
        self._buffer = np.empty(observation_size(n))
        self._n = n

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self._n

    @property
    def observation_size(self) -> int:
        """Length of the observation vector."""
        return observation_size(self._n)

    def reset(self, state: RobotState) -> None:
        """Check ``state`` fits the model (DimensionMismatch if not) and reset the base."""
        self.model.check_q(state.q)
        self.model.check_v(state.v)
        if self.base is not None:
            self.base.reset(state)

    def observe(self, state: RobotState, ref: JointReference) -> NDArray[np.float32]:
        """The observation [-] of ``state`` against ``ref``."""
        n, buffer = self._n, self._buffer
        buffer[:n] = state.q - self._home
        buffer[n : 2 * n] = state.v
        buffer[2 * n : 3 * n] = ref.q - state.q
        buffer[3 * n : 4 * n] = ref.v - state.v
        buffer[4 * n : 5 * n] = ref.v
        buffer[5 * n :] = ref.a
        scaled = buffer * self._inverse_scale
        bound = OBSERVATION_BOUND
        return np.minimum(np.maximum(scaled, -bound), bound).astype(np.float32)

    def observe_batch(
        self,
        q: FloatArray,
        v: FloatArray,
        q_ref: FloatArray,
        v_ref: FloatArray,
        a_ref: FloatArray,
    ) -> NDArray[np.float32]:
        """The observations [-] of N robots at once, one row each: :meth:`observe` of every
        row (the same blocks, scales and clipping, so the same float32 values).

        Args:
            q: Measured positions [rad], (N, n).
            v: Measured velocities [rad/s], (N, n).
            q_ref: Reference positions [rad], (N, n).
            v_ref: Reference velocities [rad/s], (N, n).
            a_ref: Reference accelerations [rad/s²], (N, n).

        Returns:
            (N, observation_size) float32.
        """
        # The blocks written into one fresh array and scaled and clipped in place: the same
        # operations as observe's, without a temporary per block.
        n = self._n
        scaled = np.empty((q.shape[0], observation_size(n)))
        np.subtract(q, self._home, out=scaled[:, :n])
        scaled[:, n : 2 * n] = v
        np.subtract(q_ref, q, out=scaled[:, 2 * n : 3 * n])
        np.subtract(v_ref, v, out=scaled[:, 3 * n : 4 * n])
        scaled[:, 4 * n : 5 * n] = v_ref
        scaled[:, 5 * n :] = a_ref
        np.multiply(scaled, self._inverse_scale, out=scaled)
        bound = OBSERVATION_BOUND
        np.maximum(scaled, -bound, out=scaled)
        np.minimum(scaled, bound, out=scaled)
        return scaled.astype(np.float32)

    def clipped_action(self, action: NDArray[np.floating]) -> FloatArray:
        """``action`` as float64, clipped to [-1, 1]."""
        u = np.asarray(action, dtype=float).reshape(self._n)
        clipped: FloatArray = np.minimum(np.maximum(u, -1.0), 1.0)
        return clipped

    def torque(self, u: FloatArray, state: RobotState, ref: JointReference) -> FloatArray:
        """Joint torques [N·m] for the clipped action ``u``."""
        tau = u * self.action_torque_scale
        if self.base is not None:
            tau += self.base.compute(state, ref).tau
        return tau
