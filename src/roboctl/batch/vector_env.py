"""BatchedManipulatorEnv: the roboctl learning environments as one Gymnasium ``VectorEnv`` over
a :class:`~roboctl.batch.plant.BatchedMujocoPlant`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from roboctl.batch.laws import (
    BatchedActionMap,
    BatchJointReference,
    ModelDynamics,
    clipped_actions,
)
from roboctl.batch.plant import BatchedMujocoPlant, WorldPerturbation
from roboctl.learning.env_config import EnvConfig
from roboctl.learning.episode import Episode
from roboctl.learning.manipulator_env import REWARD_TIME_UNIT
from roboctl.learning.plant_parameters import PlantParameters
from roboctl.learning.policy_interface import OBSERVATION_BOUND, PolicyInterface
from roboctl.models.builtin import load_robot, robot_description
from roboctl.models.robot_model import Payload
from roboctl.trajectories.setpoint import Setpoint
from roboctl.trajectories.sinusoid import SinusoidTrajectory
from roboctl.types import FloatArray

if TYPE_CHECKING:
    from roboctl.batch.warp_plant import BatchedWarpPlant

Observations = NDArray[np.float32]
Actions = NDArray[np.float32]


class ResetStep(NamedTuple):
    """One step of every copy with the ended copies reset within it (the convention of
    stable-baselines3, Isaac Lab and skrl), from :meth:`BatchedManipulatorEnv.step_and_reset`.

    Attributes:
        observations: (N, obs) [-]: the next observation; an ended copy's is its next
            episode's first.
        rewards: (N,) [-].
        terminated: (N,) flags: the episode failed (diverged, off the reference, limits).
        truncated: (N,) flags: the episode reached its duration without failing.
        final_observations: (N, obs) [-]: each copy's observation after the step, before any
            reset (equal to ``observations`` where no episode ended).
        infos: ``tracking_error_rad`` (N,) [rad] and ``tau`` (N, n) [N·m] of the step.
        reset_infos: The reset's infos (the first tracking error of the new episodes), in
            the same vector layout; empty when no episode ended.
    """

    observations: Observations
    rewards: FloatArray
    terminated: NDArray[np.bool_]
    truncated: NDArray[np.bool_]
    final_observations: Observations
    infos: dict[str, Any]
    reset_infos: dict[str, Any]


def world_perturbation(parameters: PlantParameters, dof: int) -> WorldPerturbation:
    """The batch world of one :class:`PlantParameters` draw: the single environment's plant
    arguments (:meth:`PlantParameters.plant_arguments`: friction, payload, delay with the
    drives disabled at the start, sensors) as a :class:`WorldPerturbation`."""
    arguments = parameters.plant_arguments(dof)
    payload = Payload(mass=arguments.payload_kg) if arguments.payload_kg > 0 else None
    return WorldPerturbation(
        mass_scale=arguments.mass_scale,
        payload=payload,
        friction=arguments.friction,
        delay_ticks=arguments.delay_ticks,
        delay_start=arguments.delay_start,
        sensors=arguments.sensors,
    )


class BatchedManipulatorEnv(gym.vector.VectorEnv[Observations, Actions, NDArray[Any]]):
    """``num_envs`` copies of a :class:`~roboctl.learning.manipulator_env.ManipulatorEnv` task
    (same config, observation, action map, reward, termination and seeding) on one batched
    MuJoCo plant: one thread-pooled rollout call per step for every copy.

    The physics is always MuJoCo (``config.plant_kind`` is not read): each copy equals a
    ``ManipulatorEnv`` of the same config with ``plant_kind=PlantKind.MUJOCO`` (the single
    environment's default is the rigid-body model), in a ``SyncVectorEnv``: copy ``i`` is
    seeded ``seed + i``, and autoreset is
    Gymnasium 1.x's default, next step (the step after an episode ends resets that copy,
    ignores its action, and returns its first observation with reward 0 and no flags).
    Per step the worlds' references are sampled one by one and the residual base law runs
    on the controller's nominal model (:class:`~roboctl.batch.laws.ModelDynamics`, one
    Pinocchio call per world); everything else is one NumPy call for all copies.

    With ``warp_device`` the plant is a :class:`~roboctl.batch.warp_plant.BatchedWarpPlant`
    (MuJoCo Warp, float32, the ``gpu`` extra) on that device instead: the physics state stays
    there and the task (references, observation, reward, resets) runs here in NumPy, the same
    code on either plant; each step moves the torques (N, n) to the device and the readings
    back.

    Args:
        num_envs: Number of copies ``N`` ≥ 1.
        config: The environment; default: planar2 tracking with whole torques.
        nthread: Threads of the rollout pool (default: every core); CPU batch only.
        render_mode: Must be ``None`` (no rendering).
        warp_device: Warp device of a MuJoCo Warp plant (``"cuda"``, ``"cuda:1"``, or
            ``"cpu"``: Warp's CPU device, slow, for tests); ``None``: the CPU batch.

    Raises:
        DeviceUnavailable: If ``warp_device`` names a CUDA device and none is present.
        ValueError: For a Warp plant with ``config.randomization`` (not supported there).
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (Gymnasium's attribute)
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": [],
    }

    def __init__(
        self,
        num_envs: int,
        config: EnvConfig | None = None,
        *,
        nthread: int | None = None,
        render_mode: str | None = None,
        warp_device: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(
                f"BatchedManipulatorEnv does not render; got render_mode={render_mode!r}"
            )
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.config = config = config if config is not None else EnvConfig()
        self.render_mode = render_mode
        self.num_envs = N = num_envs
        self.model = model = load_robot(config.robot)
        n = model.dof
        self.interface = PolicyInterface(config, model)
        self.single_observation_space = gym.spaces.Box(
            -OBSERVATION_BOUND, OBSERVATION_BOUND, (self.interface.observation_size,), np.float32
        )
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (n,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, N)
        self.action_space = batch_space(self.single_action_space, N)
        self.plant_parameters = [config.plant] * N
        randomization = config.randomization
        capacity = 0 if randomization is None else randomization.delay_ticks[1]
        worlds = [world_perturbation(config.plant, n)] * N
        self.plant: BatchedMujocoPlant | BatchedWarpPlant
        if warp_device is None:
            self.plant = BatchedMujocoPlant(
                robot_description(config.robot),
                worlds,
                timestep=config.plant_timestep,
                nthread=nthread,
                delay_capacity=capacity,
            )
        else:
            if randomization is not None:
                # A draw changes fields the Warp batch fixes at construction, and adds noise.
                raise ValueError(
                    "the MuJoCo Warp batch cannot randomise plants per episode (its sensors are "
                    "ideal and its per-world model fields fixed when built); drop "
                    "config.randomization or use the CPU batch (warp_device=None)"
                )
            # Imported here: MuJoCo Warp is the optional gpu extra.
            from roboctl.batch.warp_plant import BatchedWarpPlant

            self.plant = BatchedWarpPlant(
                robot_description(config.robot),
                worlds,
                timestep=config.plant_timestep,
                device=warp_device,
                delay_capacity=capacity,
            )
        self._law = BatchedActionMap(self.interface, ModelDynamics(model, N))
        limits = model.limits
        self._q_min, self._q_max, self._v_max = (
            limits.position_min,
            limits.position_max,
            limits.velocity_max,
        )
        dt = config.control_period
        self._rate = 1.0 / dt
        self._reward_factor = dt / REWARD_TIME_UNIT
        self._inverse_error_scale = 1.0 / config.error_scale
        self._worst_cost_rate = n * (config.max_error / config.error_scale) ** 2
        self._worst_cost_rate += config.torque_weight * n
        self._rngs: list[np.random.Generator | None] = [None] * N
        # Every copy's reference as one sinusoid row (a setpoint has zero gain): one
        # vectorised evaluation per step instead of a Python loop over the copies.
        self._reference_rows = _SinusoidRows(N, Setpoint(model.home))
        self._ticks = np.zeros(N, dtype=np.int64)
        self._q = np.zeros((N, n))
        self._v = np.zeros((N, n))
        self._autoreset = np.zeros(N, dtype=bool)
        self._observations = np.zeros((N, self.interface.observation_size), np.float32)
        self._ref = BatchJointReference(np.zeros((N, n)), np.zeros((N, n)), np.zeros((N, n)))
        self._started = False

    # ------------------------------------------------------------------------- gymnasium

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[Observations, dict[str, Any]]:
        """Draw a task (and a plant, when randomising) for every copy and return the first
        observations. ``seed`` seeds copy ``i`` with ``seed + i`` (or ``seed[i]``);
        ``options={"reset_mask": mask}`` resets only the copies where ``mask`` is true."""
        N = self.num_envs
        seeds: list[int | None]
        if seed is None:
            seeds = [None] * N
        elif isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(N)]
        else:
            seeds = list(seed)
            if len(seeds) != N:
                raise ValueError(f"give one seed per copy: {len(seeds)} seeds for {N} copies")
        mask = np.ones(N, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool).reshape(N)
        elif not self._started and options:
            raise ValueError(f"unknown reset options {sorted(options)}; known: reset_mask")
        if not self._started and not mask.all():
            raise ValueError("the first reset must reset every copy (no reset_mask)")
        for i in np.flatnonzero(mask).tolist():
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
        observations, infos = self._reset_rows(np.flatnonzero(mask))
        self._started = True
        return observations, infos

    def step(
        self, actions: Actions
    ) -> tuple[Observations, FloatArray, NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        """Apply ``actions`` (N, n) [-] (normalised, clipped to [-1, 1]) for one control
        period in every copy; copies whose episode ended at the previous step are reset
        instead (next-step autoreset).

        Returns:
            Observations (N, obs) [-], rewards (N,) [-], terminated and truncated flags (N,),
            and the infos: ``tracking_error_rad`` (N,) [rad] and ``tau`` (N, n) [N·m].
        """
        if not self._started:
            raise RuntimeError("call reset() before step()")
        config = self.config
        u = clipped_actions(np.asarray(actions), self._q.shape)
        resetting = self._autoreset.copy()
        ref = self._ref  # each copy's reference at its current tick (sampled last step)
        tau = self._law.torque(u, self._q, self._v, ref)
        # A copy being reset is stepped with zero torque (the batch steps all), then reset.
        tau[resetting] = 0.0
        reading = self.plant.step(tau, config.substeps)
        self._ticks[~resetting] += 1
        ticks = self._ticks
        ref = self._ref = self._references(ticks)
        q_true, v_true = self.plant.ground_truth()
        diverged = reading.diverged & ~resetting
        error = np.where(diverged[:, None], config.max_error, ref.q - q_true)
        alive = ~diverged
        self._q[alive] = reading.q[alive]
        self._v[alive] = reading.v[alive]
        observations = self._law.observe(self._q, self._v, ref)
        scaled = error * self._inverse_error_scale
        cost = np.einsum("ij,ij->i", scaled, scaled)
        cost += config.torque_weight * np.einsum("ij,ij->i", u, u)
        rewards = -cost * self._reward_factor
        terminated = diverged | (
            (np.abs(error).max(axis=1) > config.max_error)
            | (q_true < self._q_min).any(axis=1)
            | (q_true > self._q_max).any(axis=1)
            | (np.abs(v_true) > self._v_max).any(axis=1)
        )
        t = ticks / self._rate
        remaining = np.maximum(config.episode_duration - t, 0.0)
        rewards = np.where(
            terminated, rewards - self._worst_cost_rate * remaining / REWARD_TIME_UNIT, rewards
        )
        truncated = ~terminated & (ticks >= config.steps_per_episode)
        infos = _infos(error, tau)
        if resetting.any():
            rows = np.flatnonzero(resetting)
            reset_observations, reset_infos = self._reset_rows(rows)
            observations[rows] = reset_observations[rows]
            rewards[rows] = 0.0
            terminated[rows] = False
            truncated[rows] = False
            for key in ("tracking_error_rad", "tau"):
                infos[key][rows] = reset_infos[key][rows]
        self._observations = observations
        self._autoreset = terminated | truncated
        return observations.copy(), rewards, terminated, truncated, infos

    def step_and_reset(self, actions: Actions) -> ResetStep:
        """:meth:`step` with the copies whose episode ends in it reset at once (a partial
        ``reset_mask`` reset, drawing from each copy's generator in the order a
        ``DummyVecEnv`` of single environments does), rather than at the next step.

        Args:
            actions: (N, n) [-], normalised, clipped to [-1, 1].
        """
        observations, rewards, terminated, truncated, infos = self.step(actions)
        final = observations.copy()
        ended = terminated | truncated
        reset_infos: dict[str, Any] = {}
        if ended.any():
            fresh, reset_infos = self.reset(options={"reset_mask": ended})
            observations[ended] = fresh[ended]
        return ResetStep(observations, rewards, terminated, truncated, final, infos, reset_infos)

    def close_extras(self) -> None:  # Gymnasium calls it with close()'s (no) options
        """Stop the plant's thread pool (``close()`` calls it)."""
        self.plant.close()

    # -------------------------------------------------------------------------- internals

    def _reset_rows(self, rows: NDArray[np.int64]) -> tuple[Observations, dict[str, Any]]:
        """Reset copies ``rows`` the way ``ManipulatorEnv.reset`` does, each from its own
        generator: a plant draw when randomising, then the episode."""
        config, model = self.config, self.model
        q0 = np.empty((rows.size, model.dof))
        v0 = np.empty((rows.size, model.dof))
        for j, i in enumerate(rows.tolist()):
            rng = self._rngs[i]
            assert rng is not None  # seeded by reset() before any row is reset
            if config.randomization is not None:
                self.plant_parameters[i] = config.randomization.sample(rng)
                self.plant.set_world(i, world_perturbation(self.plant_parameters[i], model.dof))
            episode = Episode.sample(config, model, rng)
            self._reference_rows.set(i, episode.trajectory)
            q0[j], v0[j] = episode.q0, episode.v0
        reading = self.plant.reset(q0, v0, worlds=rows)
        self._ticks[rows] = 0
        self._autoreset[rows] = False
        self._q[rows] = reading.q[rows]
        self._v[rows] = reading.v[rows]
        ref = self._ref = self._references(self._ticks)
        q_true, _ = self.plant.ground_truth()
        self._observations[rows] = self._law.observe(self._q, self._v, ref)[rows]
        error = ref.q - q_true
        return self._observations.copy(), _infos(error, np.zeros_like(error))

    def _references(self, ticks: NDArray[np.int64]) -> BatchJointReference:
        """Every copy's reference at its own time ``tick / rate`` (the engine's clock)."""
        return self._reference_rows.sample(ticks / self._rate)


class _SinusoidRows:
    """The references of ``num_envs`` copies, each a :class:`SinusoidTrajectory` or a
    :class:`Setpoint` (offset ``[q; 0; 0]``, zero gain), as stacked coefficient rows.

    :meth:`sample` is each row's ``SinusoidTrajectory.sample`` arithmetic, element by element
    (so it equals the single trajectories' samples bit for bit), for every copy at once.
    """

    def __init__(self, num_envs: int, initial: Setpoint | SinusoidTrajectory) -> None:
        width = 3 * initial.dof
        self._n = initial.dof
        self._offset, self._gain, self._rate, self._shift = (
            np.zeros((num_envs, width)) for _ in range(4)
        )
        for row in range(num_envs):
            self.set(row, initial)

    def set(self, row: int, trajectory: Setpoint | SinusoidTrajectory) -> None:
        """Copy ``row`` follows ``trajectory`` from now on."""
        if isinstance(trajectory, SinusoidTrajectory):
            offset, gain, rate, shift = trajectory.coefficients()
            self._offset[row], self._gain[row] = offset, gain
            self._rate[row], self._shift[row] = rate, shift
        else:
            self._offset[row] = 0.0
            self._offset[row, : self._n] = trajectory.q
            self._gain[row] = self._rate[row] = self._shift[row] = 0.0

    def sample(self, t: NDArray[np.float64]) -> BatchJointReference:
        """Every copy's reference at its own time ``t[i]`` [s]."""
        # offset + gain · sin(rate · t + shift), the same operations in the same order, in
        # place in one fresh array: five (N, 3n) temporaries cost twice the arithmetic.
        r = np.multiply(self._rate, t[:, None])
        np.add(r, self._shift, out=r)
        np.sin(r, out=r)
        np.multiply(self._gain, r, out=r)
        np.add(self._offset, r, out=r)
        n = self._n
        return BatchJointReference(q=r[:, :n], v=r[:, n : 2 * n], a=r[:, 2 * n :])


def _infos(error: FloatArray, tau: FloatArray) -> dict[str, Any]:
    """``ManipulatorEnv``'s info per copy, in Gymnasium's vector layout (value and mask)."""
    every = np.ones(error.shape[0], dtype=bool)
    return {
        "tracking_error_rad": np.sqrt(np.mean(error**2, axis=1)),
        "_tracking_error_rad": every,
        "tau": np.array(tau, dtype=float),
        "_tau": every.copy(),
    }
