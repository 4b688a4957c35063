"""ManipulatorEnv: a Gymnasium environment over a roboctl rigid-body plant, stepped by the
engine one tick at a time."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from roboctl.errors import SimulationDiverged
from roboctl.learning.env_config import EnvConfig
from roboctl.learning.episode import Episode
from roboctl.learning.held_action_layer import HeldActionLayer
from roboctl.learning.plant_parameters import PlantParameters
from roboctl.learning.policy_interface import OBSERVATION_BOUND, PolicyInterface
from roboctl.models.builtin import load_robot, robot_description
from roboctl.plants.plant import SimulatedPlant
from roboctl.runtime.executor import (
    EngineRun,
    LayerRole,
    MultiRateExecutor,
    ScheduledLayer,
    TrajectoryLayer,
)
from roboctl.trajectories.setpoint import Setpoint
from roboctl.trajectories.sinusoid import SinusoidTrajectory
from roboctl.types import JointReference, RobotState, SensorReading

Observation = NDArray[np.float32]
Action = NDArray[np.float32]

#: ``Δt₀`` [s]: the time unit of the return (one step at the default 100 Hz).
REWARD_TIME_UNIT = 0.01


class ManipulatorEnv(gym.Env[Observation, Action]):
    """Reach a joint target or track a joint trajectory with torques (or residual torques).

    One step is one control period, one tick of the engine
    (:class:`~roboctl.runtime.executor.MultiRateExecutor`, started at every reset): its motion
    layer samples the episode's reference, its servo layer (:class:`HeldActionLayer`) turns
    the action into joint torques (see :class:`PolicyInterface`), held for
    ``config.substeps`` plant steps, and the plant's sensor readings become the next
    observation: the same loop as every other run of the engine. The controller's model is
    the nominal robot; the plant is ``config.plant`` (an unknown payload, friction, ...), or
    a fresh draw from ``config.randomization`` at every reset.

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
        self._description = robot_description(self.config.robot)
        self.model = load_robot(self.config.robot)
        self.interface = PolicyInterface(self.config, self.model)
        self.servo = HeldActionLayer(self.interface)
        n = self.model.dof
        self.observation_space = gym.spaces.Box(
            -OBSERVATION_BOUND, OBSERVATION_BOUND, (self.interface.observation_size,), np.float32
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n,), np.float32)
        self.plant: SimulatedPlant = self.config.plant.build(
            self._description,
            self.model,
            timestep=self.config.plant_timestep,
            kind=self.config.plant_kind,
        )
        self.plant_parameters: PlantParameters = self.config.plant
        limits = self.model.limits
        self._q_min, self._q_max, self._v_max = (
            limits.position_min,
            limits.position_max,
            limits.velocity_max,
        )
        dt = self.config.control_period
        self._rate = 1.0 / dt
        self._reward_factor = dt / REWARD_TIME_UNIT
        self._inverse_error_scale = 1.0 / self.config.error_scale
        self._worst_cost_rate = n * (self.config.max_error / self.config.error_scale) ** 2
        self._worst_cost_rate += self.config.torque_weight * n
        self._trajectory: Setpoint | SinusoidTrajectory | None = None
        self._run: EngineRun | None = None
        self._state: RobotState | None = None
        self._ref: JointReference | None = None
        self._ticks = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        """Draw a task (and a plant, when randomising), start the engine on them and return
        the first observation."""
        super().reset(seed=seed)
        rng = self.np_random
        if self.config.randomization is not None:
            self.plant_parameters = self.config.randomization.sample(rng)
            self.plant = self.plant_parameters.build(
                self._description,
                self.model,
                timestep=self.config.plant_timestep,
                kind=self.config.plant_kind,
            )
        episode = Episode.sample(self.config, self.model, rng)
        self._trajectory = episode.trajectory
        engine = MultiRateExecutor(
            self.plant,
            [
                ScheduledLayer(LayerRole.MOTION, TrajectoryLayer(episode.trajectory), self._rate),
                ScheduledLayer(LayerRole.SERVO, self.servo, self._rate),
            ],
        )
        # Resets the plant to the episode's start and the servo layer (and its base law).
        self._run = engine.start(
            episode.q0, episode.v0, max_ticks=self.config.steps_per_episode, record_log=False
        )
        self._ticks = 0
        self._state = _state(self._run.reading)
        self._ref = episode.trajectory.sample(0.0)
        error = self._ref.q - self.plant.ground_truth().q
        return self.interface.observe(self._state, self._ref), _info(
            error, np.zeros(self.model.dof)
        )

    def step(self, action: Action) -> tuple[Observation, SupportsFloat, bool, bool, dict[str, Any]]:
        """Apply ``action`` for one control period (one engine tick); see the class docstring
        for the reward.

        Raises:
            RuntimeError: Before the first ``reset()``, or past the episode's last step.
        """
        run, state, trajectory = self._run, self._state, self._trajectory
        if run is None or state is None or trajectory is None:
            raise RuntimeError("call reset() before step()")
        if self._ticks >= self.config.steps_per_episode:
            raise RuntimeError(
                f"the episode ended after its {self.config.steps_per_episode} steps "
                "(truncated); call reset() to start the next one"
            )
        servo = self.servo
        servo.hold(action)
        u = servo.action
        self._ticks += 1
        # The engine's own clock (tick / rate): the reference observed now is the one its
        # motion layer hands the servo at the next tick.
        t = self._ticks / self._rate
        ref = trajectory.sample(t)
        reading: SensorReading | None
        try:
            reading = run.advance(1)
        except SimulationDiverged:
            reading = None
        diverged = reading is None
        truth = self.plant.ground_truth()
        if reading is None:
            error = np.full(self.model.dof, self.config.max_error)
        else:
            error = ref.q - truth.q
            state = self._state = _state(reading)
        observation = self.interface.observe(state, ref)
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
        return observation, reward, terminated, truncated, _info(error, servo.tau)


def _state(reading: SensorReading) -> RobotState:
    return RobotState(t=reading.t, q=reading.q, v=reading.v)


def _info(error: NDArray[np.float64], tau: NDArray[np.float64]) -> dict[str, Any]:
    return {
        "tracking_error_rad": float(np.sqrt(np.mean(error**2))),
        "tau": np.array(tau, dtype=float),
    }
