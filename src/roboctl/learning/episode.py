"""Episode: the reference and the start state one learning episode draws."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from roboctl.learning.env_config import EnvConfig
from roboctl.learning.task_kind import TaskKind
from roboctl.models.robot_model import RobotModel
from roboctl.trajectories.setpoint import Setpoint
from roboctl.trajectories.sinusoid import SinusoidTrajectory
from roboctl.types import FloatArray

#: Half-width [rad] of the start box around home for reach episodes.
_REACH_START_SPREAD = 0.05
#: Margin [rad] kept from the joint limits by reach targets and tracking centres.
_LIMIT_MARGIN = 0.1
#: Half-width [rad] of the box around home that tracking centres come from.
_TRACK_CENTRE_SPREAD = 0.2


class Episode(NamedTuple):
    """One episode's task.

    Attributes:
        trajectory: The joint reference (a setpoint to reach, or a sinusoid to track).
        q0: Start joint positions [rad].
        v0: Start joint velocities [rad/s].
    """

    trajectory: Setpoint | SinusoidTrajectory
    q0: FloatArray
    v0: FloatArray

    @classmethod
    def sample(cls, config: EnvConfig, model: RobotModel, rng: np.random.Generator) -> Episode:
        """An episode of ``config.task`` for ``model`` drawn with ``rng`` (reproducible).

        Reach: start within 0.05 rad of home at rest, target uniform within
        ``reach_radius`` of home. Track: a sinusoid per joint about a centre near home, of
        amplitude, frequency and phase drawn from the config's ranges, started on it.
        """
        n = model.dof
        low = model.limits.position_min + _LIMIT_MARGIN
        high = model.limits.position_max - _LIMIT_MARGIN
        home = model.home
        if config.task is TaskKind.REACH:
            q0 = np.minimum(
                np.maximum(home + rng.uniform(-1, 1, n) * _REACH_START_SPREAD, low), high
            )
            target = home + rng.uniform(-1, 1, n) * config.reach_radius
            target = np.minimum(np.maximum(target, low), high)
            return cls(Setpoint(target), q0, np.zeros(n))
        amplitude = rng.uniform(*config.track_amplitude, n)
        frequency = rng.uniform(*config.track_frequency, n)
        phase = rng.uniform(0.0, 2.0 * np.pi, n)
        centre = home + rng.uniform(-1, 1, n) * _TRACK_CENTRE_SPREAD
        # Keep the whole swing inside the limits: shrink the amplitude where it would not fit.
        room = np.maximum(np.minimum(high - centre, centre - low), 0.0)
        amplitude = np.minimum(amplitude, room)
        trajectory = SinusoidTrajectory(centre, amplitude, frequency, phase)
        start = trajectory.sample(0.0)
        return cls(trajectory, start.q.copy(), start.v.copy())
