"""Sim-to-real: policies trained with and without domain randomisation, met with a held-out
plant that stands in for the real robot."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import NamedTuple

import numpy as np

from roboctl.controllers.controller import Controller
from roboctl.experiments.metrics import Metrics, summarize
from roboctl.learning.algorithm import Algorithm
from roboctl.learning.domain_randomization import DomainRandomization
from roboctl.learning.env_config import EnvConfig
from roboctl.learning.episode import Episode
from roboctl.learning.plant_parameters import PlantParameters
from roboctl.learning.policy_controller import PolicyController
from roboctl.learning.registration import env_config
from roboctl.learning.training import train
from roboctl.models.builtin import load_robot, robot_description
from roboctl.runtime.simulate import simulate

#: The held-out "real" robot: heavier, loaded, with friction, one tick of latency and noisy
#: sensors. Inside the default randomisation ranges, but never the nominal plant.
REAL_PLANT = PlantParameters(
    mass_scale=1.15,
    payload_mass=1.0,
    viscous_friction=0.3,
    coulomb_friction=0.3,
    delay_ticks=1,
    position_noise_std=5e-4,
    velocity_noise_std=5e-3,
    noise_seed=2027,
)

#: Seed of the evaluation episodes: different from every training and EvalCallback seed.
EVALUATION_SEED = 987_654


class PolicyEvaluation(NamedTuple):
    """Metrics of one controller over a set of episodes on one plant.

    Attributes:
        rms_joint_error_rad: Mean over episodes of the RMS joint error [rad].
        max_joint_error_rad: Largest joint error of any episode [rad].
        max_abs_torque_nm: Largest applied torque of any episode [N·m].
        metrics: Each episode's :class:`~roboctl.experiments.metrics.Metrics`.
    """

    rms_joint_error_rad: float
    max_joint_error_rad: float
    max_abs_torque_nm: float
    metrics: tuple[Metrics, ...]


class SimToRealComparison(NamedTuple):
    """Side-by-side metrics of a policy trained without and with domain randomisation.

    Attributes:
        real_plant: The held-out plant both were evaluated on.
        nominal_on_sim: Trained on the nominal plant, evaluated on it.
        nominal_on_real: Trained on the nominal plant, evaluated on the held-out plant.
        randomized_on_sim: Trained with randomisation, evaluated on the nominal plant.
        randomized_on_real: Trained with randomisation, evaluated on the held-out plant.
    """

    real_plant: PlantParameters
    nominal_on_sim: PolicyEvaluation
    nominal_on_real: PolicyEvaluation
    randomized_on_sim: PolicyEvaluation
    randomized_on_real: PolicyEvaluation

    def rows(self) -> list[tuple[str, float, float]]:
        """``(policy, RMS error on sim [rad], RMS error on real [rad])`` per policy."""
        return [
            (
                "trained on nominal plant",
                self.nominal_on_sim.rms_joint_error_rad,
                self.nominal_on_real.rms_joint_error_rad,
            ),
            (
                "trained with randomisation",
                self.randomized_on_sim.rms_joint_error_rad,
                self.randomized_on_real.rms_joint_error_rad,
            ),
        ]


def evaluate_policy(
    controller: Controller,
    config: EnvConfig,
    plant: PlantParameters,
    *,
    episodes: int = 3,
    seed: int = EVALUATION_SEED,
) -> PolicyEvaluation:
    """Run ``controller`` through :func:`roboctl.runtime.simulate` on ``episodes`` tasks of
    ``config`` (drawn with ``seed``) on ``plant``, and summarise with the standard metrics.

    Any controller works (a PolicyController or a classical law, for a baseline); it runs at
    ``config.control_period`` on a plant built from ``plant`` (of ``config.plant_kind``).

    Args:
        controller: The law to evaluate.
        config: Task, robot, timing.
        plant: The plant to evaluate on.
        episodes: Number of tasks, positive.
        seed: Seed of the task draws (the same seed gives the same tasks).
    """
    if episodes < 1:
        raise ValueError(f"episodes must be positive, got {episodes}")
    description = robot_description(config.robot)
    model = load_robot(config.robot)
    rng = np.random.default_rng(seed)
    metrics = []
    for _ in range(episodes):
        episode = Episode.sample(config, model, rng)
        log = simulate(
            plant.build(description, model, timestep=config.plant_timestep, kind=config.plant_kind),
            controller,
            episode.trajectory,
            duration=config.episode_duration,
            control_period=config.control_period,
            q0=episode.q0,
            v0=episode.v0,
        )
        metrics.append(summarize(log, model))
    return PolicyEvaluation(
        rms_joint_error_rad=float(
            np.mean([_joint_metric(m.rms_joint_error_rad, "RMS joint error") for m in metrics])
        ),
        max_joint_error_rad=max(
            _joint_metric(m.max_joint_error_rad, "largest joint error") for m in metrics
        ),
        max_abs_torque_nm=max(m.max_abs_torque_nm for m in metrics),
        metrics=tuple(metrics),
    )


def _joint_metric(value: float | None, name: str) -> float:
    # Every episode tracks a joint reference, so summarize() always gives its joint metrics.
    if value is None:
        raise RuntimeError(f"the evaluation run has no {name}: it did not track a joint reference")
    return value


def compare_domain_randomization(
    env_id: str,
    steps: int,
    out_dir: str | Path,
    seed: int = 0,
    *,
    algo: Algorithm = Algorithm.SAC,
    config: EnvConfig | None = None,
    randomization: DomainRandomization | None = None,
    real_plant: PlantParameters = REAL_PLANT,
    episodes: int = 3,
    eval_every: int | None = None,
) -> SimToRealComparison:
    """Train one policy on the nominal plant and one with domain randomisation (same budget,
    seed and algorithm), then evaluate both on the nominal and on the held-out plant.

    Args:
        env_id: A registered id; its config (or ``config``) is the nominal task.
        steps: Training budget of each policy [environment steps].
        out_dir: Gets ``nominal/`` and ``randomized/`` training folders.
        seed: Training seed of both policies.
        algo: PPO or SAC.
        config: Replaces the id's default config; its ``randomization`` is ignored.
        randomization: The training distribution (default: :class:`DomainRandomization`'s).
        real_plant: The held-out plant standing in for the real robot.
        episodes: Evaluation episodes per plant.
        eval_every: Periodic evaluation during training (see :func:`train`); 0 for none.
    """
    base = config if config is not None else env_config(env_id)
    nominal_config = dataclasses.replace(base, randomization=None)
    randomized_config = dataclasses.replace(
        base, randomization=randomization if randomization is not None else DomainRandomization()
    )
    out = Path(out_dir)
    evaluations: dict[str, PolicyEvaluation] = {}
    for name, training_config in (("nominal", nominal_config), ("randomized", randomized_config)):
        result = train(
            algo, env_id, steps, out / name, seed, config=training_config, eval_every=eval_every
        )
        controller = PolicyController.load(result.out_dir)
        for plant_name, plant in (("sim", nominal_config.plant), ("real", real_plant)):
            evaluations[f"{name}_on_{plant_name}"] = evaluate_policy(
                controller, nominal_config, plant, episodes=episodes
            )
    return SimToRealComparison(real_plant=real_plant, **evaluations)
