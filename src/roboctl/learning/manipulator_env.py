"""ManipulatorEnv: a Gymnasium environment over a roboctl rigid-body plant."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from roboctl.errors import SimulationDiverged
from roboctl.learning.env_config import EnvConfig
from roboctl.learning.episode import Episode
from roboctl.learning.plant_parameters import PlantParameters
from roboctl.learning.policy_interface import OBSERVATION_BOUND, PolicyInterface
from roboctl.models.builtin import load_robot
from roboctl.plants.plant import Plant
from roboctl.trajectories.trajectory import Trajectory
from roboctl.types import Reference, RobotState, SensorReading

Observation = NDArray[np.float32]
Action = NDArray[np.float32]

#: ``Δt₀`` [s]: the time unit of the return (one step at the default 100 Hz).
REWARD_TIME_UNIT = 0.01


class ManipulatorEnv(gym.Env[Observation, Action]):
    """Reach a joint target or track a joint trajectory with torques (or residual torques).

    One step is one control period: the action is turned into joint torques (see
    :class:`PolicyInterface`), held for ``config.substeps`` plant steps, and the plant's
    sensor readings become the next observation. The controller's model is the nominal
    robot; the plant is ``config.plant`` (an unknown payload, friction, ...), or a fresh
    draw from ``config.randomization`` at every reset.

    Reward, per step: ``r = −(‖e / σ_e‖² + c ‖u‖²) · Δt / Δt₀``, with ``e = q_ref − q`` the
    true joint error [rad] after the step, ``u`` the clipped action and ``Δt₀ = 10 ms``.
    Dividing by ``σ_e`` and using the normalised action makes both terms dimensionless, so
    ``c`` reads "a full-scale action costs as much as a joint error of σ_e / √c"; the
    quadratic error is the criterion the metrics report (RMS error), and the effort term
    keeps the torque from chattering. The factor ``Δt / Δt₀`` makes the return the time
    integral of the cost (in units of 10 ms), the same for any control period, while a
    per-step reward stays of order one at the default 100 Hz: the scale SAC's entropy
    temperature starts at (with a bare ``Δt`` the entropy bonus would swamp the cost).

    Termination (``terminated``): a joint error above ``max_error``, a joint outside its
    position limits or faster than its velocity limit, or a diverged plant. The remaining
    episode is then charged at the worst cost rate, ``n (max_error / σ_e)² + c n``, for the
    time left (in the same units), so ending an episode early never pays. Truncation
    (``truncated``): the episode reached ``episode_duration``.

    Seeding: ``reset(seed=s)`` reseeds the generator that draws the task and the plant, so
    the same seed and actions give the same episode.

    Args:
        config: The environment; default: planar2 tracking with whole torques.
        render_mode: Must be ``None`` (no rendering).
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (Gymnasium's attribute)

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None) -> None:
        if render_mode is not None:
            raise ValueError(f"ManipulatorEnv does not render; got render_mode={render_mode!r}")
        self.config = config if config is not None else EnvConfig()
        self.render_mode = render_mode
        self.model = load_robot(self.config.robot)
        self.interface = PolicyInterface(self.config, self.model)
        n = self.model.dof
        self.observation_space = gym.spaces.Box(
            -OBSERVATION_BOUND, OBSERVATION_BOUND, (self.interface.observation_size,), np.float32
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n,), np.float32)
        self._nominal_plant = self.config.plant.build(
            self.model, timestep=self.config.plant_timestep
        )
        self.plant: Plant = self._nominal_plant
        self.plant_parameters: PlantParameters = self.config.plant
        limits = self.model.limits
        self._q_min, self._q_max, self._v_max = (
            limits.position_min,
            limits.position_max,
            limits.velocity_max,
        )
        dt = self.config.control_period
        self._dt = dt
        self._reward_factor = dt / REWARD_TIME_UNIT
        self._inverse_error_scale = 1.0 / self.config.error_scale
        self._worst_cost_rate = n * (self.config.max_error / self.config.error_scale) ** 2
        self._worst_cost_rate += self.config.torque_weight * n
        self._trajectory: Trajectory | None = None
        self._state: RobotState | None = None
        self._ref: Reference | None = None
        self._ticks = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        """Draw a task (and a plant, when randomising) and return the first observation."""
        super().reset(seed=seed)
        rng = self.np_random
        if self.config.randomization is not None:
            self.plant_parameters = self.config.randomization.sample(rng)
            self.plant = self.plant_parameters.build(
                self.model, timestep=self.config.plant_timestep
            )
        episode = Episode.sample(self.config, self.model, rng)
        self._trajectory = episode.trajectory
        reading = self.plant.reset(episode.q0, episode.v0)
        self._ticks = 0
        self._state = _state(reading)
        self._ref = episode.trajectory.sample(0.0)
        self.interface.reset(self._state)
        error = self._ref.q - self.plant.ground_truth().q
        return self.interface.observe(self._state, self._ref), _info(
            error, np.zeros(self.model.dof)
        )

    def step(self, action: Action) -> tuple[Observation, SupportsFloat, bool, bool, dict[str, Any]]:
        """Apply ``action`` for one control period; see the class docstring for the reward."""
        if self._state is None or self._ref is None or self._trajectory is None:
            raise RuntimeError("call reset() before step()")
        u = self.interface.clipped_action(action)
        tau = self.interface.torque(u, self._state, self._ref)
        self._ticks += 1
        t = self._ticks * self._dt
        ref = self._trajectory.sample(t)
        diverged = False
        try:
            reading = self.plant.step(tau, self.config.substeps)
        except SimulationDiverged:
            diverged = True
            reading = None
        if reading is None:
            truth = self.plant.ground_truth()
            error = np.full(self.model.dof, self.config.max_error)
            observation = self.interface.observe(self._state, ref)
        else:
            truth = self.plant.ground_truth()
            error = ref.q - truth.q
            self._state = _state(reading)
            observation = self.interface.observe(self._state, ref)
        self._ref = ref
        scaled = error * self._inverse_error_scale
        cost = float(scaled @ scaled + self.config.torque_weight * (u @ u))
        reward = -cost * self._reward_factor
        terminated = diverged or bool(
            np.abs(error).max() > self.config.max_error
            or (truth.q < self._q_min).any()
            or (truth.q > self._q_max).any()
            or (np.abs(truth.v) > self._v_max).any()
        )
        if terminated:
            remaining = max(self.config.episode_duration - t, 0.0)
            reward -= self._worst_cost_rate * remaining / REWARD_TIME_UNIT
        truncated = not terminated and self._ticks >= self.config.steps_per_episode
        return observation, reward, terminated, truncated, _info(error, tau)


def _state(reading: SensorReading) -> RobotState:
    return RobotState(t=reading.t, q=reading.q, v=reading.v)


def _info(error: NDArray[np.float64], tau: NDArray[np.float64]) -> dict[str, Any]:
    return {
        "tracking_error_rad": float(np.sqrt(np.mean(error**2))),
        "tau": np.array(tau, dtype=float),
    }
