"""Engine benchmark: the multi-rate executor against a hand-written loop of the same parts, its
own cost per tick, its deadlines in wall-clock real time, and the size of the library.

Run: python benchmarks/bench_engine.py [--duration S] [--rt-duration S] [--repeats N]
     [--baseline-lines N] [--quick] [--json]

Everything runs in one process, one invocation, so the ratios compare like with like. The
machine is shared and noisy: every measurement is repeated ``--repeats`` times (interleaved,
so a burst of load hits all of them alike) and each figure is the median over the repeats;
ratios are taken within a repeat, then their median. No friction anywhere (plant and law), so
the figures are the engine's and not the friction model's.

Sections:

(a) simulated time, panda, 1 kHz computed torque on the MuJoCo plant, logged, ``--duration``
    s of the ``roboctl run`` reference (``experiments.setup.joint_trajectory``, quintic: from
    home to home ± 0.25 rad in the first half, then a hold), from home at rest:

    * the *raw loop* — the same parts with no engine: the same MJCF loaded as ``MujocoPlant``
      loads it (``MjModel.from_xml_path``, timestep 1 ms, actuation disabled, ``mj_setConst``;
      the file's integrator, no damping or frictionloss), the Pinocchio model of
      ``description.build_model()``, and per tick ``ref = trajectory.sample(t)``,
      ``tau = pin.rnea(model, data, q, v, a_ref + Kp e + Kd ė)`` with
      ``ComputedTorqueController.default_gains(model)``, ``qfrc_applied[:] = tau``,
      ``mj_step``, and q, v, tau, q_ref written into preallocated arrays (the engine logs, so
      the raw loop does too). Each tick is timed: p50/p99 per tick. It does not clip torques
      to the limits nor check for divergence, as the plant does: that is part of what the
      engine costs;
    * the *engine* — ``simulate(MujocoPlant(description, timestep=1e-3, friction=None),
      ComputedTorqueController(model, <the same gains>, friction=None), trajectory,
      duration=D)``: µs per tick is the log's ``wall_time`` over the ticks, p50/p99 are of
      the log's per-tick ``compute_time`` (the law alone);
    * the speed ratio engine / raw (raw µs per tick over engine µs per tick; target ≥ 0.8;
      also by tick p50, the engine's from its timing statistics in (b), which a loaded
      machine's preemptions skew less) and the real-time factor of each;
    * ``roboctl run --robot panda --controller computed_torque --no-friction --no-safety
      --duration D --json`` in a subprocess (the ``roboctl`` next to ``sys.executable``), the
      same setup as ``simulate()`` here: its ``realtime_factor`` next to the engine's, and
      their ratio (target within 20 %);
    * the same without ``--no-safety`` (``roboctl run``'s default: the law behind the safety
      layer), next to ``simulate()`` of the law behind the same layer
      (``SafetyController(law, model, SafetyLimits.from_model(model))``, as the setup guards
      it), and their ratio; and that layer's cost per tick (the two engines' µs per tick).

(b) wall-clock real time and the engine's own cost:

    * per-call cost (``_timing.per_call_us``, p50/p99) of ``trajectory.sample`` at a fixed
      time, of the law's ``compute`` at a fixed state and reference (a quarter into the run),
      and of ``plant.step`` (replaying the torques of the engine's run from (a), from the same
      start, so the arm follows the same motion; a reset every D s of replay is timed too),
      and, for comparison, of the raw loop's bare ``qfrc_applied[:] = tau; mj_step`` (same
      replay): the difference is what the plant's wrapper costs (checks, clipping, copies);
    * the executor as ``simulate`` wires it (``runtime.control_loop``: motion layer
      ``TrajectoryLayer`` at 1 kHz, zero-order hold, servo at 1 kHz, logged) for ``--duration`` s in
      simulated time and in real time (BUSY_WAIT): its tick cost from the timing statistics
      (wake-up to the end of the plant step, logging included), p50/p99, and the engine's
      overhead per tick = tick − sample − law − step, at p50 and at p99, twice: with the
      parts timed alone (above), and with the parts as they ran in that same run — the motion
      and servo layers' compute times from the executor's statistics, the plant step timed by
      a wrapper (:class:`TimedStep`, whose own call counts as overhead). The in-run figure is
      the one held to the target (≤ 10 µs p50): inside the loop every part runs slower than
      alone in a tight loop (caches shared with the rest of the tick; in real time, with a
      busy-wait between ticks), and charging that to the engine overstates it. Percentiles do
      not add, so the p99 ones (tick p99 minus the parts' p99s) are indicative;
    * PD + gravity (``PDGains.critically_damped(model, natural_frequency=20.0)``) at 10 kHz
      on the MuJoCo plant at a 0.1 ms step, motion layer at 500 Hz handed over linearly with
      ``lead_s`` = 2 ms, for ``--rt-duration`` s with BUSY_WAIT pacing, no log: deadline
      misses as a percentage of the scheduled ticks (target < 0.5 %);
    * computed torque at 1 kHz (motion layer 500 Hz, linear, 2 ms lead, as ``roboctl rt``)
      for ``--rt-duration`` s, BUSY_WAIT, no log: misses (target 0);
    * next to each, a bare busy-wait loop at the same rate for the same time, under the same
      process settings (garbage collector paused): it only spins on ``time.perf_counter_ns``
      to each deadline and skips the deadlines it missed, as the executor does — the
      machine's own floor (misses, period error p99).

(c) size: lines of the ``.py`` files under ``src/roboctl`` (``--baseline-lines N`` prints the
    change from N).

``--quick`` is a smoke test: 1 s runs, 2 s real-time runs, one repeat, 2 000 timed calls.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import cast

import mujoco
import numpy as np
import pinocchio as pin
from rich.console import Console
from rich.table import Table

from _timing import CALLS, per_call_us
from roboctl._validation import ArrayLike
from roboctl.controllers import (
    ComputedTorqueController,
    PDGains,
    PDGravityController,
)
from roboctl.controllers.controller import Controller
from roboctl.experiments.scenario import JointTrajectoryKind
from roboctl.experiments.setup import joint_trajectory
from roboctl.models import robot_description
from roboctl.models.description import RobotDescription
from roboctl.models.robot_model import RobotModel
from roboctl.plants import MujocoPlant
from roboctl.runtime import control_loop, simulate
from roboctl.runtime.executor import (
    ControllerLayer,
    ExecutorResult,
    Handover,
    LayerRole,
    MultiRateExecutor,
    ScheduledLayer,
    TrajectoryLayer,
)
from roboctl.runtime.pacing import PacingStrategy, RealTimeOptions, real_time_process
from roboctl.runtime.safety import SafetyController
from roboctl.runtime.safety_limits import SafetyLimits
from roboctl.runtime.timing import LayerTiming
from roboctl.trajectories.trajectory import Trajectory
from roboctl.types import JointReference, RobotState, SensorReading

#: Rate [Hz] of the 1 kHz loops and of the 10 kHz servo.
RATE_1KHZ = 1000.0
RATE_10KHZ = 10_000.0
#: Motion-layer rate [Hz] of the real-time runs (the top of its typical band, as ``roboctl rt``).
MOTION_RATE_HZ = 500.0
#: Targets the figures are printed against.
TARGET_SPEED_RATIO = 0.8
TARGET_CLI_TOLERANCE = 0.2
TARGET_OVERHEAD_US = 10.0
TARGET_MISSED_PERCENT_10KHZ = 0.5

Figures = dict[str, float | None]


# ----------------------------------------------------------------------------- (a) raw vs engine


def raw_mujoco(description: RobotDescription) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The panda's MuJoCo model and data, set up as MujocoPlant sets them up: its 1 ms step,
    torques straight to the joints (actuation disabled), derived constants recomputed."""
    m = mujoco.MjModel.from_xml_path(str(description.path))
    m.opt.timestep = 1.0 / RATE_1KHZ
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_ACTUATION
    d = mujoco.MjData(m)
    mujoco.mj_setConst(m, d)
    return m, d


def raw_reset(m: mujoco.MjModel, d: mujoco.MjData, q0: np.ndarray) -> None:
    """Start at ``q0`` [rad] at rest, as ``MujocoPlant.reset`` does."""
    mujoco.mj_resetData(m, d)
    d.qpos[:] = q0
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)


def raw_loop(
    description: RobotDescription, model: RobotModel, trajectory: Trajectory, duration: float
) -> Figures:
    """Computed torque on MuJoCo written out by hand (see the module docstring), logged."""
    m, d = raw_mujoco(description)
    pm = model.pinocchio_model
    pd = pm.createData()
    gains = ComputedTorqueController.default_gains(model)
    kp, kd = gains.kp, gains.kd
    ticks, n = round(duration * RATE_1KHZ), model.dof
    q_log, v_log, tau_log, q_ref_log = (np.empty((ticks, n)) for _ in range(4))
    samples = np.empty(ticks)
    qpos, qvel, qfrc_applied = d.qpos, d.qvel, d.qfrc_applied
    # A joint trajectory samples JointReferences; the cast costs nothing per tick.
    sample = cast(Callable[[float], JointReference], trajectory.sample)
    raw_reset(m, d, sample(0.0).q)
    rnea, step = pin.rnea, mujoco.mj_step
    clock = time.perf_counter_ns
    period = 1.0 / RATE_1KHZ
    wall_start = clock()
    for k in range(ticks):
        start = clock()
        ref = sample(k * period)
        q = q_log[k]
        v = v_log[k]
        q[:] = qpos
        v[:] = qvel
        tau = rnea(pm, pd, q, v, ref.a + kp * (ref.q - q) + kd * (ref.v - v))
        qfrc_applied[:] = tau
        step(m, d)
        tau_log[k] = tau
        q_ref_log[k] = ref.q
        samples[k] = clock() - start
    wall = (clock() - wall_start) * 1e-9
    if not np.isfinite(q_log).all():
        raise RuntimeError("the raw loop diverged; its figures would mean nothing")
    return {
        "us_per_tick": wall / ticks * 1e6,
        "tick_us_p50": float(np.median(samples) / 1e3),
        "tick_us_p99": float(np.percentile(samples, 99) / 1e3),
        "realtime_factor": ticks * period / wall,
    }


def engine_run(
    plant: MujocoPlant, controller: Controller, trajectory: Trajectory, duration: float
) -> tuple[Figures, np.ndarray, np.ndarray, np.ndarray]:
    """``simulate`` on the same parts; also the log's q, v and tau for section (b)."""
    log = simulate(plant, controller, trajectory, duration=duration)
    ticks = len(log.t)
    wall = float(log.metadata["wall_time"])
    compute_us = np.asarray(log.compute_time) * 1e6
    figures: Figures = {
        "us_per_tick": wall / ticks * 1e6,
        "compute_us_p50": float(np.median(compute_us)),
        "compute_us_p99": float(np.percentile(compute_us, 99)),
        "realtime_factor": float(log.metadata["realtime_factor"]),
    }
    return figures, np.asarray(log.q), np.asarray(log.v), np.asarray(log.tau)


def cli_run(duration: float, safety: bool) -> tuple[float | None, str]:
    """``realtime_factor`` of ``roboctl run`` (None and the reason where there is none),
    with its safety layer or with ``--no-safety``."""
    roboctl_cli = Path(sys.executable).parent / "roboctl"
    command = [
        str(roboctl_cli), "run", "--robot", "panda", "--controller", "computed_torque",
        "--no-friction", "--duration", f"{duration:g}", "--json",
    ] + ([] if safety else ["--no-safety"])  # fmt: skip
    try:
        done = subprocess.run(command, capture_output=True, text=True, check=False, timeout=600)
    except (OSError, subprocess.TimeoutExpired) as e:
        return None, f"{roboctl_cli} did not run: {e}"
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines() or [f"exit status {done.returncode}"]
        return None, lines[-1]
    try:
        metrics = json.loads(done.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        return None, "no JSON on stdout"
    value = metrics.get("realtime_factor")
    if not isinstance(value, int | float):
        return None, "no realtime_factor in its JSON"
    return float(value), ""


# ------------------------------------------------------------------------ (b) engine overhead


def per_call_costs(
    description: RobotDescription,
    plant: MujocoPlant,
    controller: Controller,
    trajectory: Trajectory,
    q_log: np.ndarray,
    v_log: np.ndarray,
    tau_log: np.ndarray,
    calls: int,
) -> Figures:
    """p50/p99 [µs] of one trajectory sample, one law compute and one plant step, alone; and
    of one bare ``mj_step`` as the raw loop makes it (what the plant wraps)."""
    k = len(q_log) // 4
    t = k / RATE_1KHZ
    state = RobotState(t=t, q=q_log[k].copy(), v=v_log[k].copy())
    ref = trajectory.sample(t)
    controller.reset(state)
    q0 = q_log[0].copy()
    m, d = raw_mujoco(description)
    qfrc_applied = d.qfrc_applied

    def mj_step(tau: np.ndarray) -> None:
        qfrc_applied[:] = tau
        mujoco.mj_step(m, d)

    figures: Figures = {}
    for name, call in (
        ("sample", lambda: trajectory.sample(t)),
        ("law", lambda: controller.compute(state, ref)),
        ("step", _Replay(plant.step, lambda: plant.reset(q0), tau_log)),
        ("mj_step", _Replay(mj_step, lambda: raw_reset(m, d, q0), tau_log)),
    ):
        p50, p99 = per_call_us(call, calls)
        figures[f"{name}_us_p50"], figures[f"{name}_us_p99"] = p50, p99
    return figures


class _Replay:
    """Steps a plant with a logged torque sequence from its start, over and over: the arm
    follows the logged motion instead of drifting off under an open-loop torque."""

    def __init__(
        self, step: Callable[[np.ndarray], object], reset: Callable[[], object], torques: np.ndarray
    ) -> None:
        self.step, self.reset = step, reset
        self.torques = list(torques)
        self.k = len(self.torques)

    def __call__(self) -> object:
        k = self.k
        if k == len(self.torques):
            self.reset()
            k = 0
        self.k = k + 1
        return self.step(self.torques[k])


def real_time_executor(
    plant: MujocoPlant, controller: Controller, trajectory: Trajectory, rate_hz: float
) -> MultiRateExecutor:
    """Motion at 500 Hz handed over linearly with one period of lead, servo at ``rate_hz``."""
    return MultiRateExecutor(
        plant,
        [
            ScheduledLayer(
                LayerRole.MOTION,
                TrajectoryLayer(trajectory, lead_s=1.0 / MOTION_RATE_HZ),
                MOTION_RATE_HZ,
            ),
            ScheduledLayer(LayerRole.SERVO, ControllerLayer(controller), rate_hz, Handover.LINEAR),
        ],
    )


class TimedStep:
    """``plant.step`` with the duration of each call recorded, for one run: what the step
    costs inside the engine's loop (caches shared with the rest of the tick), which a step
    timed alone understates. The wrapper's own call is outside what it times, so it counts as
    engine overhead, not as step."""

    def __init__(self, plant: MujocoPlant) -> None:
        self.plant = plant
        self.ns: list[int] = []

    def __enter__(self) -> TimedStep:
        step, record, clock = self.plant.step, self.ns.append, time.perf_counter_ns

        def timed(tau: ArrayLike, substeps: int = 1) -> SensorReading:
            start = clock()
            reading = step(tau, substeps)
            record(clock() - start)
            return reading

        self.plant.step = timed  # type: ignore[method-assign]  # the engine binds the instance's
        return self

    def __exit__(self, *_: object) -> None:
        delattr(self.plant, "step")

    def us(self, percentile: float) -> float:
        """A percentile [µs] of the recorded step durations."""
        return float(np.percentile(self.ns, percentile) / 1e3)


def tick_overhead(
    result: ExecutorResult, costs: Mapping[str, float | None], step: TimedStep
) -> Figures:
    """Tick cost from the executor's statistics, and what is left of it after the work: with
    the parts' costs measured alone (``costs``), and with the costs they had in this run (the
    layers' compute times from the executor's statistics, the step's from ``step``)."""
    timing = result.timing
    overall = timing.overall
    motion, servo = timing.layer("motion"), timing.layer("servo")
    figures: Figures = {
        "tick_us_p50": overall.compute_us_p50,
        "tick_us_p99": overall.compute_us_p99,
        "motion_us_p50": motion.compute_us_p50,
        "servo_us_p50": servo.compute_us_p50,
        "step_us_p50_in_run": step.us(50),
    }
    for p, q in (("p50", 50), ("p99", 99)):
        tick = getattr(overall, f"compute_us_{p}")
        work = sum(float(costs[f"{name}_us_{p}"] or 0.0) for name in ("sample", "law", "step"))
        figures[f"overhead_us_{p}"] = tick - work
        in_run = getattr(motion, f"compute_us_{p}") + getattr(servo, f"compute_us_{p}")
        figures[f"overhead_us_{p}_in_run"] = tick - in_run - step.us(q)
    return figures


def deadline_figures(result: ExecutorResult) -> Figures:
    """Misses, overruns and period error of a real-time run's base tick."""
    overall: LayerTiming = result.timing.overall
    scheduled = overall.ticks + overall.deadline_misses
    return {
        "scheduled": float(scheduled),
        "deadline_misses": float(overall.deadline_misses),
        "missed_percent": 100.0 * overall.deadline_misses / scheduled,
        "overruns": float(overall.overruns),
        "period_error_us_p99": overall.period_error_us_p99,
        "tick_us_p50": overall.compute_us_p50,
        "tick_us_p99": overall.compute_us_p99,
    }


def bare_busy_wait(rate_hz: float, duration: float) -> Figures:
    """A loop that only spins on ``perf_counter_ns`` to each deadline, skipping the deadlines
    it missed as the executor does, under the executor's process settings."""
    period = round(1e9 / rate_hz)
    ticks = round(duration * rate_hz)
    clock = time.perf_counter_ns
    wake = np.zeros(ticks, dtype=np.int64)
    executed = 0
    with real_time_process(RealTimeOptions(pacing=PacingStrategy.BUSY_WAIT)):
        t0 = clock() + period
        k = 0
        while k < ticks:
            deadline = t0 + k * period
            now = clock()
            while now < deadline:
                now = clock()
            wake[executed] = now
            executed += 1
            k += 1
            end = clock()
            while k < ticks and t0 + k * period < end:
                k += 1
    error_us = np.abs(np.diff(wake[:executed]) - period) / 1e3
    misses = ticks - executed
    return {
        "scheduled": float(ticks),
        "deadline_misses": float(misses),
        "missed_percent": 100.0 * misses / ticks,
        "period_error_us_p99": float(np.percentile(error_us, 99)) if error_us.size else None,
    }


# ------------------------------------------------------------------------------------ (c) size


def source_lines() -> int:
    """Lines of the ``.py`` files under ``src/roboctl`` of this checkout."""
    package = Path(__file__).resolve().parents[1] / "src" / "roboctl"
    return sum(len(path.read_text().splitlines()) for path in package.rglob("*.py"))


# ------------------------------------------------------------------------------------ the run


def median_of(runs: list[Figures]) -> Figures:
    """Each figure's median over repeated runs (None where no run has it)."""
    result: Figures = {}
    for key in runs[0]:
        values = [value for run in runs if (value := run[key]) is not None]
        result[key] = float(np.median(values)) if values else None
    return result


def run_all(args: argparse.Namespace) -> dict[str, object]:
    duration, rt_duration, calls = args.duration, args.rt_duration, args.calls
    description = robot_description("panda")
    model = description.build_model()
    # The reference `roboctl run` follows, so that its real-time factor compares.
    trajectory = joint_trajectory(JointTrajectoryKind.QUINTIC, model, duration)
    plant = MujocoPlant(description, timestep=1.0 / RATE_1KHZ, friction=None)
    gains = ComputedTorqueController.default_gains(model)
    controller = ComputedTorqueController(model, gains, friction=None)
    # As the setup guards a law (roboctl run's default), rated limits of the model.
    guarded = SafetyController(controller, model, SafetyLimits.from_model(model))
    # The engine exactly as simulate() wires it.
    overhead_executor = control_loop(plant, controller, trajectory, control_period=1.0 / RATE_1KHZ)
    real_time = RealTimeOptions(pacing=PacingStrategy.BUSY_WAIT)

    rt_trajectory = joint_trajectory(JointTrajectoryKind.QUINTIC, model, rt_duration)
    plant_10khz = MujocoPlant(description, timestep=1.0 / RATE_10KHZ, friction=None)
    servo_10khz = real_time_executor(
        plant_10khz,
        PDGravityController(model, PDGains.critically_damped(model, natural_frequency=20.0)),
        rt_trajectory,
        RATE_10KHZ,
    )
    computed_torque_1khz = real_time_executor(plant, controller, rt_trajectory, RATE_1KHZ)

    runs: dict[str, list[Figures]] = {}
    cli_errors: list[str] = []

    def add(name: str, figures: Figures) -> None:
        runs.setdefault(name, []).append(figures)

    # Compiled kernels load (or, after a source change, compile) on their first call in a
    # process: paid here, before anything is timed.
    for law in (controller, guarded):
        simulate(plant, law, trajectory, duration=0.1)
    for _ in range(args.repeats):  # interleaved, so a burst of load hits all alike
        raw = raw_loop(description, model, trajectory, duration)
        engine, q_log, v_log, tau_log = engine_run(plant, controller, trajectory, duration)
        guarded_engine, *_ = engine_run(plant, guarded, trajectory, duration)
        cli_rtf, error = cli_run(duration, safety=False)
        guarded_cli_rtf, guarded_error = cli_run(duration, safety=True)
        cli_errors.extend(e for e in (error, guarded_error) if e)
        add("a_raw_loop", raw)
        add("a_engine", engine)
        add("a_engine_guarded", guarded_engine)
        ratios: Figures = {
            "speed_engine_over_raw": _ratio(raw["us_per_tick"], engine["us_per_tick"]),
            "cli_realtime_factor": cli_rtf,
            "cli_over_engine_realtime_factor": _ratio(cli_rtf, engine["realtime_factor"]),
            "guarded_cli_realtime_factor": guarded_cli_rtf,
            "guarded_cli_over_engine_realtime_factor": _ratio(
                guarded_cli_rtf, guarded_engine["realtime_factor"]
            ),
            "safety_layer_us_per_tick": _difference(
                guarded_engine["us_per_tick"], engine["us_per_tick"]
            ),
        }
        costs = per_call_costs(
            description, plant, controller, trajectory, q_log, v_log, tau_log, calls
        )
        add("b_per_call_us", costs)
        with TimedStep(plant) as step:
            simulated = overhead_executor.run(duration, q0=model.home, record_log=True)
        tick = tick_overhead(simulated, costs, step)
        add("b_tick_simulated", tick)
        # Medians per tick too: the means above carry every preemption of a loaded machine.
        ratios["speed_engine_over_raw_p50"] = _ratio(raw["tick_us_p50"], tick["tick_us_p50"])
        add("a_ratios", ratios)
        with TimedStep(plant) as step:
            paced = overhead_executor.run(
                duration, q0=model.home, real_time=real_time, record_log=True
            )
        add("b_tick_real_time", tick_overhead(paced, costs, step))
        result = servo_10khz.run(rt_duration, q0=model.home, real_time=real_time, record_log=False)
        add("b_pd_gravity_10khz", deadline_figures(result))
        add("b_bare_loop_10khz", bare_busy_wait(RATE_10KHZ, rt_duration))
        result = computed_torque_1khz.run(
            rt_duration, q0=model.home, real_time=real_time, record_log=False
        )
        add("b_computed_torque_1khz", deadline_figures(result))
        add("b_bare_loop_1khz", bare_busy_wait(RATE_1KHZ, rt_duration))

    lines = source_lines()
    result_json: dict[str, object] = {
        "machine": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "load_average_1min_at_start": args.load[0],
        "load_average_1min_at_end": os.getloadavg()[0],
        "duration_s": duration,
        "rt_duration_s": rt_duration,
        "repeats": args.repeats,
        **{name: median_of(samples) for name, samples in runs.items()},
        "a_cli_errors": sorted(set(cli_errors)),
        "c_source_lines": {
            "lines": lines,
            "baseline_lines": args.baseline_lines,
            "change": None if args.baseline_lines is None else lines - args.baseline_lines,
        },
    }
    return result_json


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0, help="simulated-time runs [s]")
    parser.add_argument("--rt-duration", type=float, default=60.0, help="real-time runs [s]")
    parser.add_argument("--repeats", type=int, default=5, help="runs of every measurement")
    parser.add_argument(
        "--baseline-lines", type=int, default=None, help="src/roboctl lines before a change (c)"
    )
    parser.add_argument("--quick", action="store_true", help="smoke test: everything short")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    args.calls = CALLS
    if args.quick:
        args.duration, args.rt_duration, args.repeats, args.calls = 1.0, 2.0, 1, 2000
    args.repeats = max(args.repeats, 1)
    args.load = os.getloadavg()
    if not args.json:
        estimate = args.repeats * (4 * args.rt_duration + 6 * args.duration + 5)
        print(f"running for about {estimate / 60:.0f} min…", file=sys.stderr)
    result = run_all(args)
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print_tables(result, args)


def print_tables(result: Mapping[str, object], args: argparse.Namespace) -> None:
    console = Console(width=120)
    console.print(
        f"load average {result['load_average_1min_at_start']:.2f} → "
        f"{result['load_average_1min_at_end']:.2f} on {result['cpus']} CPUs; "
        f"{args.duration:g} s simulated-time runs, {args.rt_duration:g} s real-time runs; "
        f"medians of {args.repeats} repeat(s)"
    )
    raw: Figures = result["a_raw_loop"]  # type: ignore[assignment]
    engine: Figures = result["a_engine"]  # type: ignore[assignment]
    ratios: Figures = result["a_ratios"]  # type: ignore[assignment]
    tick: Figures = result["b_tick_simulated"]  # type: ignore[assignment]
    table = Table(
        title="(a) computed torque, panda MuJoCo 1 ms, 1 kHz, simulated time, logged; simulate()'s "
        "tick p50/p99 from the same engine (control_loop) in (b)"
    )
    for column in ("loop", "µs / tick", "tick p50 [µs]", "tick p99 [µs]", "law p50 [µs]",
                   "law p99 [µs]", "real-time factor"):  # fmt: skip
        table.add_column(column, justify="right")
    table.add_row(
        "raw loop", _fmt(raw["us_per_tick"]), _fmt(raw["tick_us_p50"]),
        _fmt(raw["tick_us_p99"]), "–", "–", _fmt(raw["realtime_factor"]),
    )  # fmt: skip
    table.add_row(
        "simulate()", _fmt(engine["us_per_tick"]), _fmt(tick["tick_us_p50"]),
        _fmt(tick["tick_us_p99"]),
        _fmt(engine["compute_us_p50"]), _fmt(engine["compute_us_p99"]),
        _fmt(engine["realtime_factor"]),
    )  # fmt: skip
    table.add_row(
        "roboctl run --no-safety", "–", "–", "–", "–", "–", _fmt(ratios["cli_realtime_factor"])
    )
    guarded: Figures = result["a_engine_guarded"]  # type: ignore[assignment]
    table.add_row(
        "simulate(), safety layer", _fmt(guarded["us_per_tick"]), "–", "–",
        _fmt(guarded["compute_us_p50"]), _fmt(guarded["compute_us_p99"]),
        _fmt(guarded["realtime_factor"]),
    )  # fmt: skip
    table.add_row(
        "roboctl run", "–", "–", "–", "–", "–", _fmt(ratios["guarded_cli_realtime_factor"])
    )
    console.print(table)
    speed = ratios["speed_engine_over_raw"]
    console.print(
        f"speed engine / raw, µs per tick: {_fmt(speed)} (target ≥ {TARGET_SPEED_RATIO}: "
        f"{_verdict(speed is not None and speed >= TARGET_SPEED_RATIO)}); by tick p50: "
        f"{_fmt(ratios['speed_engine_over_raw_p50'])}"
    )
    for key, label in (
        ("cli_over_engine_realtime_factor", "roboctl run --no-safety / simulate()"),
        ("guarded_cli_over_engine_realtime_factor", "roboctl run / simulate(), safety layer"),
    ):
        cli = ratios[key]
        if cli is None:
            errors = "; ".join(result["a_cli_errors"]) or "?"  # type: ignore[arg-type]
            console.print(f"real-time factor {label}: n/a ({errors})")
        else:
            within = abs(cli - 1.0) <= TARGET_CLI_TOLERANCE
            console.print(
                f"real-time factor {label}: {_fmt(cli)} (target within "
                f"{TARGET_CLI_TOLERANCE:.0%}: {_verdict(within)})"
            )
    console.print(f"safety layer: {_fmt(ratios['safety_layer_us_per_tick'])} µs per tick")

    costs: Figures = result["b_per_call_us"]  # type: ignore[assignment]
    table = Table(title="(b) the work of one tick, each part alone (per_call_us)")
    for column in ("call", "p50 [µs]", "p99 [µs]"):
        table.add_column(column, justify="right")
    for name, label in (
        ("sample", "trajectory.sample"),
        ("law", "controller.compute"),
        ("step", "plant.step (1 ms)"),
        ("mj_step", "bare mj_step (1 ms)"),
    ):
        table.add_row(label, _fmt(costs[f"{name}_us_p50"]), _fmt(costs[f"{name}_us_p99"]))
    console.print(table)

    table = Table(
        title="(b) executor tick, configured as simulate (1 kHz motion + servo, logged); "
        "overhead = tick − sample − law − step, with the parts timed alone (above) and as they "
        "ran in this run (motion, servo, step in run)"
    )
    for column in ("run", "tick p50 [µs]", "tick p99 [µs]", "motion p50 [µs]", "servo p50 [µs]",
                   "step in run p50 [µs]", "overhead p50 [µs] parts alone",
                   "overhead p99 [µs] parts alone", "overhead p50 [µs] in run",
                   "overhead p99 [µs] in run"):  # fmt: skip
        table.add_column(column, justify="right")
    for name, label in (("b_tick_simulated", "simulated time"),
                        ("b_tick_real_time", "real time")):  # fmt: skip
        row: Figures = result[name]  # type: ignore[assignment]
        table.add_row(label, *(_fmt(row[key]) for key in (
            "tick_us_p50", "tick_us_p99", "motion_us_p50", "servo_us_p50", "step_us_p50_in_run",
            "overhead_us_p50", "overhead_us_p99", "overhead_us_p50_in_run",
            "overhead_us_p99_in_run")))  # fmt: skip
    console.print(table)
    for name, label in (("b_tick_simulated", "simulated"), ("b_tick_real_time", "real time")):
        figures: Figures = result[name]  # type: ignore[assignment]
        alone, in_run = figures["overhead_us_p50"], figures["overhead_us_p50_in_run"]
        met = in_run is not None and in_run <= TARGET_OVERHEAD_US
        console.print(
            f"overhead p50 ({label}): {_fmt(in_run)} µs in run (target ≤ "
            f"{TARGET_OVERHEAD_US:g} µs: {_verdict(met)}); {_fmt(alone)} µs against the parts "
            "timed alone"
        )

    table = Table(
        title=f"(b) wall-clock real time, BUSY_WAIT, {args.rt_duration:g} s, no log: PD+g on "
        "MuJoCo 0.1 ms and CT on MuJoCo 1 ms, 500 Hz motion layer (linear hand-over); bare = "
        "a busy-wait that does nothing else"
    )
    for column in ("loop", "scheduled", "misses", "missed [%]", "overruns", "period err p99 [µs]",
                   "tick p50 [µs]", "tick p99 [µs]"):  # fmt: skip
        table.add_column(column, justify="right")
    for name, label in (
        ("b_pd_gravity_10khz", "PD+g 10 kHz"),
        ("b_bare_loop_10khz", "bare 10 kHz"),
        ("b_computed_torque_1khz", "CT 1 kHz"),
        ("b_bare_loop_1khz", "bare 1 kHz"),
    ):
        row = result[name]  # type: ignore[assignment]
        table.add_row(label, *(_fmt(row.get(key)) for key in (
            "scheduled", "deadline_misses", "missed_percent", "overruns", "period_error_us_p99",
            "tick_us_p50", "tick_us_p99")))  # fmt: skip
    console.print(table)
    missed = result["b_pd_gravity_10khz"]["missed_percent"]  # type: ignore[index]
    floor_10khz = result["b_bare_loop_10khz"]["missed_percent"]  # type: ignore[index]
    misses = result["b_computed_torque_1khz"]["deadline_misses"]  # type: ignore[index]
    floor_1khz = result["b_bare_loop_1khz"]["deadline_misses"]  # type: ignore[index]
    console.print(
        f"10 kHz PD+g missed: {_fmt(missed)} % (target < {TARGET_MISSED_PERCENT_10KHZ} %: "
        f"{_verdict(missed < TARGET_MISSED_PERCENT_10KHZ)}; bare loop {_fmt(floor_10khz)} %)"
    )
    console.print(
        f"1 kHz CT misses: {_fmt(misses)} (target 0: {_verdict(misses == 0)}; bare loop "
        f"{_fmt(floor_1khz)})"
    )

    size: dict[str, int | None] = result["c_source_lines"]  # type: ignore[assignment]
    if size["baseline_lines"] is None:
        console.print(f"(c) src/roboctl: {size['lines']} lines of Python")
    else:
        console.print(
            f"(c) src/roboctl: {size['baseline_lines']} → {size['lines']} lines of Python "
            f"({size['change']:+d})"
        )


def _ratio(numerator: float | None, denominator: float | None) -> float | None:
    if numerator is None or not denominator:
        return None
    return numerator / denominator


def _difference(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a - b


def _fmt(value: object) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def _verdict(ok: bool) -> str:
    return "[green]met[/green]" if ok else "[red]not met[/red]"


if __name__ == "__main__":
    main()
