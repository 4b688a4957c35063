"""The batch sweep backend: the points of a sweep that share a robot, a law and every
structural setting run as one batched simulation (:class:`~roboctl.batch.plant.
BatchedMujocoPlant` on MuJoCo's thread pool, the law, the velocity estimator and the safety
layer's limiter evaluated for all worlds in one call), then each world's log goes through the
same metrics function as a single run (:func:`~roboctl.experiments.metrics.summarize`).

**What differs within a batch** (one world each): ``plant.mass_scale``,
``plant.payload_kg``, ``plant.actuation_delay_ticks`` and ``seed`` (the sensor-noise stream,
drawn from the world's own generator in the single plant's order). Points differing in
anything else go to separate batches (a grid over ``controller.name`` gives one batch per law).

**Same records.** Every batched part is its single counterpart's arithmetic in the same order
(the per-world products a stacked product would reorder stay per world), so a batched run's
deterministic metrics equal the process pool's bit for bit; the tests check it. The wall-clock
ones (compute time per tick: the batched law's time per world; real-time factor) differ, as
they do between any two runs.

**The honest fallback.** What the batch cannot reproduce exactly runs point by point through
:func:`~roboctl.experiments.sweep_backends.execute_point`, the process pool's own function
(the same record by construction), in this process; its record says why
(:attr:`RunRecord.fallback`) and a log line counts them. That is: a law without a batched form
(only PD + gravity, computed torque, sliding mode and H∞ have one), a velocity estimator other
than none or Kalman, the rigid-body plant, task-space and contact runs, laws that learn over
trials, a setup that does not build, and — per world — the safety layer doing more than
limiting (a joint in the soft band of its limits, a speed at its limit, a non-finite state or
command) or a diverged simulation.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator, Sequence
from typing import Any, NamedTuple

import numpy as np

from roboctl.batch.estimators import BatchedKalmanVelocity
from roboctl.batch.laws import BatchedLaw, BatchJointReference, ModelDynamics, batched_law
from roboctl.batch.plant import BatchedMujocoPlant, WorldPerturbation
from roboctl.batch.recorder import BatchRecorder
from roboctl.batch.safety import BatchedSafetyLimiter
from roboctl.errors import RoboctlError
from roboctl.estimators.kalman import KalmanVelocityEstimator
from roboctl.experiments.metrics import summarize
from roboctl.experiments.scenario import (
    PlantKind,
    Scenario,
    TaskKind,
    VelocityEstimatorKind,
)
from roboctl.experiments.setup import Setup, build_setup, saturation_warning
from roboctl.experiments.sweep_backends import execute_point
from roboctl.experiments.sweep_point import SweepPoint
from roboctl.experiments.sweep_record import RunRecord
from roboctl.models.description import RobotDescription
from roboctl.models.robot_model import Payload
from roboctl.plants.mujoco_model import CollisionGeometry
from roboctl.runtime.safety import SafetyController
from roboctl.types import JointReference

#: The scenario fields a batch's worlds may differ in, and the value each is keyed at when
#: points are grouped (any fixed value: only equality of the rest matters).
PER_WORLD_FIELDS: dict[str, Any] = {
    "plant.mass_scale": 1.0,
    "plant.payload_kg": 0.0,
    "plant.actuation_delay_ticks": 0,
    "seed": 0,
}
#: Most worlds in one batched simulation: bounds the recorder's memory (about 1 MB per world
#: for a 7-joint arm over 2 s at 1 kHz); larger groups run as several batches.
MAX_WORLDS = 256

_log = logging.getLogger(__name__)


def execute_batched(points: Sequence[SweepPoint], *, threads: int = 0) -> Iterator[RunRecord]:
    """Run ``points`` as batched simulations where they can be, the rest point by point;
    yield each record as its batch (or its single run) finishes.

    Args:
        points: The runs.
        threads: Threads of MuJoCo's rollout pool; 0 (default) steps every world on the
            calling thread, which measured fastest for 12–48 Panda worlds on a shared 2-core
            machine (the pool's hand-over costs more than a world's step there).
    """
    for group in group_points(points):
        yield from _run_group(group, threads)


def group_points(points: Sequence[SweepPoint]) -> list[list[SweepPoint]]:
    """``points`` in batches: equal scenarios but for :data:`PER_WORLD_FIELDS`, at most
    :data:`MAX_WORLDS` each, in first-seen order."""
    groups: dict[str, list[SweepPoint]] = {}
    for point in points:
        groups.setdefault(_group_key(point), []).append(point)
    return [
        group[start : start + MAX_WORLDS]
        for group in groups.values()
        for start in range(0, len(group), MAX_WORLDS)
    ]


class _Plan(NamedTuple):
    """A batchable group's built single setup and the parts of it that get batched."""

    setup: Setup
    description: RobotDescription
    guard: SafetyController | None
    kalman: KalmanVelocityEstimator | None


class _Outcome(NamedTuple):
    """A batched simulation's per-world results: a record, or why the world falls back."""

    records: list[RunRecord | None]
    reasons: list[str | None]


def _group_key(point: SweepPoint) -> str:
    try:
        return point.scenario.with_overrides(PER_WORLD_FIELDS).to_toml()
    except RoboctlError:  # a field combination the keying cannot express: a batch of its own
        return f"run {point.run_id}"


def _run_group(points: list[SweepPoint], threads: int) -> Iterator[RunRecord]:
    start = time.perf_counter()
    plan = _plan(points[0].scenario)
    if isinstance(plan, str):
        yield from _fall_back(points, plan)
        return
    try:
        outcome = _simulate(plan, points, threads)
    except (RoboctlError, ValueError) as e:  # e.g. a world's plant that does not build:
        # its single run records the same error the process pool's would
        yield from _fall_back(points, f"the batched run raised {type(e).__name__}")
        return
    wall = time.perf_counter() - start
    batched = sum(r is not None for r in outcome.records)
    _log.info(
        "batch: %d of %d runs of %r in one batched simulation (%.3g s)",
        batched, len(points), points[0].scenario.law, wall,
    )  # fmt: skip
    for point, record, reason in zip(points, outcome.records, outcome.reasons, strict=True):
        if record is not None:
            yield record._replace(wall_s=wall / len(points))
        else:
            assert reason is not None  # every world has a record or a reason
            yield from _fall_back([point], reason)


def _fall_back(points: Sequence[SweepPoint], reason: str) -> Iterator[RunRecord]:
    """Run ``points`` one by one as the process pool does, each record saying why."""
    _log.warning("batch: %d runs fall back to single runs: %s", len(points), reason)
    for point in points:
        yield execute_point(point)._replace(fallback=reason)


def _plan(s: Scenario) -> _Plan | str:
    """The group's single setup and its batched parts, or why the group cannot be batched."""
    if s.plant.kind is not PlantKind.MUJOCO:
        return f"the {s.plant.kind.value} plant has no batched form (only mujoco)"
    if isinstance(s.reference.task, TaskKind):
        return "task-space and contact runs have no batched form (only joint references)"
    if s.estimator.velocity not in (VelocityEstimatorKind.NONE, VelocityEstimatorKind.KALMAN):
        return f"the {s.estimator.velocity.value} velocity estimator has no batched form"
    if s.controller.trials != 1:
        return "a law that learns over trials has no batched form"
    try:
        setup = build_setup(s)
        description = s.robot.description()
    except RoboctlError as e:  # the single runs record the same error
        return f"its setup does not build ({type(e).__name__})"
    if setup.learning is not None or setup.motion_rate_hz is not None:
        return "a law that learns over trials or a slower motion layer has no batched form"
    guard = setup.controller if isinstance(setup.controller, SafetyController) else None
    inner = setup.controller if guard is None else guard.inner
    if batched_law(inner, ModelDynamics(setup.model, 1)) is None:
        return f"the law {s.law!r} has no batched form"
    if guard is not None and np.isfinite(guard.limits.compute_deadline):
        return "a safety layer with a compute deadline trips on the wall clock"
    estimator = setup.estimator
    if estimator is not None and not isinstance(estimator, KalmanVelocityEstimator):
        return f"the estimator {type(estimator).__name__} has no batched form"
    return _Plan(setup, description, guard, estimator)


def _world(s: Scenario, description: RobotDescription) -> WorldPerturbation:
    """The perturbation of one point's plant: what ``build_plant`` gives its MujocoPlant
    (and DelayedPlant) from the scenario."""
    payload_kg = s.plant.payload_kg
    return WorldPerturbation(
        mass_scale=s.plant.mass_scale,
        payload=Payload(mass=payload_kg) if payload_kg > 0 else None,
        friction=description.friction if s.plant.friction else None,
        delay_ticks=s.plant.actuation_delay_ticks,
        sensors=s.sensors.joint_sensors(s.seed),
    )


def _simulate(plan: _Plan, points: Sequence[SweepPoint], threads: int) -> _Outcome:
    """The engine's lockstep loop (estimator, reference, guarded law, record, step) for every
    world at once; worlds the batch cannot follow exactly are dropped with a reason."""
    setup, base = plan.setup, points[0].scenario
    model, engine = setup.model, setup.engine
    worlds = [_world(p.scenario, plan.description) for p in points]
    N, n = len(worlds), model.dof
    plant = BatchedMujocoPlant(
        plan.description,
        worlds,
        timestep=base.plant.timestep,
        collision=CollisionGeometry(base.robot.collision.value),
        nthread=threads,
    )
    try:
        guard = plan.guard
        inner = setup.controller if guard is None else guard.inner
        law = batched_law(inner, ModelDynamics(model, N))
        assert law is not None  # checked by the plan
        limiter = None if guard is None else BatchedSafetyLimiter(guard, N)
        kalman = None if plan.kalman is None else BatchedKalmanVelocity(plan.kalman, N, n)
        rate, substeps = engine.base_rate_hz, engine.substeps
        ticks = engine.ticks(setup.duration)
        recorder = BatchRecorder(N, n, ticks, kalman is not None)
        start = time.perf_counter()
        reasons = _loop(setup, plant, law, limiter, kalman, recorder, rate, substeps, ticks)
        wall = (time.perf_counter() - start) / N  # each world's share of the loop's wall time
    finally:
        plant.close()
    duration = ticks / rate
    records: list[RunRecord | None] = []
    for i, point in enumerate(points):
        if reasons[i] is not None:
            records.append(None)
            continue
        log = recorder.log(i, _metadata(point.scenario, plan, rate, duration, wall, N))
        warning = saturation_warning(log, model, setup.name)
        if warning is not None:
            _log.warning("%s", warning)
        metrics = summarize(log, model).to_dict()
        records.append(RunRecord(point.run_id, point.overrides, dict(metrics), None))
    return _Outcome(records, reasons)


def _loop(
    setup: Setup,
    plant: BatchedMujocoPlant,
    law: BatchedLaw,
    limiter: BatchedSafetyLimiter | None,
    kalman: BatchedKalmanVelocity | None,
    recorder: BatchRecorder,
    rate: float,
    substeps: int,
    ticks: int,
) -> list[str | None]:
    N = plant.num_worlds
    reasons: list[str | None] = [None] * N
    dropped = np.zeros(N, dtype=bool)

    def drop(worlds: np.ndarray, reason: str) -> None:
        if worlds.any():  # the common case, every tick: nothing to drop
            for i in np.flatnonzero(worlds & ~dropped).tolist():
                reasons[i] = reason
            dropped[:] |= worlds

    reading = plant.reset(setup.start)
    q_state = reading.q
    v_state = reading.v if kalman is None else kalman.reset(reading.q)
    law.reset()
    if limiter is not None:
        limiter.reset(q_state)
    sample = setup.trajectory.sample
    clock = time.perf_counter
    for k in range(ticks):
        t = k / rate
        if k > 0:
            q_state = reading.q
            v_state = reading.v if kalman is None else kalman.update(reading.q)
        ref = sample(t)
        if type(ref) is not JointReference:  # the plan admits joint references only
            raise TypeError(f"the batch follows joint references, got {type(ref).__name__}")
        start = clock()
        if limiter is not None:
            drop(
                limiter.acts(reading.t, q_state, v_state),
                "the safety layer acts beyond its limiter",
            )
        if not (np.isfinite(ref.q).all() and np.isfinite(ref.v).all() and np.isfinite(ref.a).all()):
            drop(np.ones(N, dtype=bool), "the reference is not finite")
        rows = BatchJointReference(ref.q, ref.v, ref.a)  # (n,): broadcast over the worlds
        with np.errstate(invalid="ignore", over="ignore"):  # dropped worlds may hold NaN
            tau = law.compute(q_state, v_state, rows)
        finite = np.asarray(np.isfinite(tau).all(axis=1), dtype=bool)
        drop(~finite, "the law's command is not finite")
        if limiter is not None:
            tau = limiter.limit(tau)
        tau[dropped] = 0.0  # a dropped world only has to keep the rollout finite
        elapsed = clock() - start
        recorder.record(
            k, t, plant.ground_truth(), (reading.q, reading.v), v_state,
            (ref.q, ref.v, ref.a), tau, elapsed / N,
        )  # fmt: skip
        reading = plant.step(tau, substeps)
        recorder.applied(k, reading.tau_applied)
        if reading.diverged.any():
            drop(reading.diverged, "the simulation diverged")
            reading = plant.reset(setup.start, worlds=np.flatnonzero(reading.diverged))
    return reasons


def _metadata(
    s: Scenario, plan: _Plan, rate: float, duration: float, wall: float, num_worlds: int
) -> dict[str, Any]:
    """What a single run's log says about its run, as far as a batched world has it."""
    return {
        "controller_name": s.law,
        "controller": s.law,
        "plant": "BatchedMujocoPlant",
        "estimator": None if plan.kalman is None else type(plan.kalman).__name__,
        "control_period": 1.0 / rate,
        "plant_timestep": s.plant.timestep,
        "duration": duration,
        "wall_time": wall,
        "realtime_factor": duration / wall if wall > 0 else float("inf"),
        "robot": plan.setup.model.name,
        "seed": s.seed,
        "batched_worlds": num_worlds,
    }
