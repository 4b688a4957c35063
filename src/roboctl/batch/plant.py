"""BatchedMujocoPlant: N copies of one robot, each with its own perturbation, stepped together
by MuJoCo's own thread pool (``mujoco.rollout``)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import mujoco
import numpy as np
from mujoco import rollout
from numpy.typing import NDArray

from roboctl._validation import ArrayLike
from roboctl.errors import DimensionMismatch, NonFiniteValue
from roboctl.models.description import RobotDescription
from roboctl.models.friction import JointFriction, ViscousCoulombFriction
from roboctl.models.robot_model import Payload
from roboctl.plants.delayed_plant import DelayStart
from roboctl.plants.mujoco_model import CollisionGeometry
from roboctl.plants.mujoco_plant import MujocoIntegrator, MujocoPlant
from roboctl.plants.plant import MAX_PLAUSIBLE_SPEED
from roboctl.plants.sensors import JointSensors
from roboctl.types import FloatArray

#: The state rollout reads and writes: time, qpos, qvel, act, history, plugin state.
_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
#: Torques enter as ``qfrc_applied``, exactly as MujocoPlant applies them (actuation is off).
_CONTROL = int(mujoco.mjtState.mjSTATE_QFRC_APPLIED)


@dataclass(frozen=True, kw_only=True)
class WorldPerturbation:
    """How one world of a batch differs from the nominal robot (MujocoPlant's arguments, plus
    the actuation delay DelayedPlant adds).

    Attributes:
        mass_scale: Factor on every body's mass and rotational inertia [-], positive.
        payload: A load fixed to the tool frame, unknown to the controller; ``None`` for none.
        friction: Joint friction law; ``None`` for frictionless joints. Viscous–Coulomb goes
            to MuJoCo's damping and frictionloss; any other law is applied at every plant step.
        delay_ticks: Control ticks (calls to ``step``) between a command and its effect, ≥ 0.
        delay_start: What the drives apply until the first command has come through.
        sensors: Joint sensor model with its noise seed (ideal by default).
    """

    mass_scale: float = 1.0
    payload: Payload | None = None
    friction: JointFriction | None = None
    delay_ticks: int = 0
    delay_start: DelayStart = DelayStart.FIRST_COMMAND
    sensors: JointSensors = JointSensors()  # noqa: RUF009 (frozen: safe to share)

    def __post_init__(self) -> None:
        if isinstance(self.delay_ticks, bool) or int(self.delay_ticks) != self.delay_ticks:
            raise ValueError(f"delay_ticks must be a whole number of ticks, got {self.delay_ticks}")
        if self.delay_ticks < 0:
            raise ValueError(f"delay_ticks must be 0 or more, got {self.delay_ticks}")
        if not isinstance(self.delay_start, DelayStart):
            raise TypeError(
                f"delay_start must be a DelayStart member, got {self.delay_start!r}; choose one "
                f"of {', '.join(m.name for m in DelayStart)}"
            )
        object.__setattr__(self, "delay_ticks", int(self.delay_ticks))


class BatchReading(NamedTuple):
    """Sensor readings of every world after a step, one row per world (fresh arrays).

    Attributes:
        t: Simulated time of each world [s], shape (N,).
        q: Measured joint positions [rad], shape (N, n).
        v: Measured joint velocities [rad/s], shape (N, n).
        tau_applied: Torque each world's joints received [N·m] (delayed, clipped), (N, n).
        diverged: Worlds whose simulation blew up in this step, shape (N,); reset them.
    """

    t: FloatArray
    q: FloatArray
    v: FloatArray
    tau_applied: FloatArray
    diverged: np.ndarray


def checked_worlds(
    worlds: Sequence[WorldPerturbation], delay_capacity: int
) -> tuple[tuple[WorldPerturbation, ...], int]:
    """``worlds`` as a tuple and the rows of their delay ring (the longest delay, of the worlds
    or the capacity asked for later, plus one), or a one-line error (both batches)."""
    worlds = tuple(worlds)
    if not worlds:
        raise ValueError("a batch needs at least one world; pass one WorldPerturbation each")
    for i, world in enumerate(worlds):
        if not isinstance(world, WorldPerturbation):
            raise TypeError(f"worlds[{i}] must be a WorldPerturbation, got {world!r}")
    if isinstance(delay_capacity, bool) or not isinstance(delay_capacity, int):
        raise ValueError(f"delay_capacity must be a whole number of ticks, got {delay_capacity!r}")
    return worlds, max(delay_capacity, *(w.delay_ticks for w in worlds)) + 1


def check_delay_fits(world: WorldPerturbation, ring_rows: int) -> None:
    """ValueError if ``world``'s delay needs more rows than the batch's delay ring has."""
    if world.delay_ticks >= ring_rows:
        raise ValueError(
            f"delay_ticks {world.delay_ticks} exceeds this batch's delay_capacity "
            f"{ring_rows - 1}; build it with delay_capacity={world.delay_ticks}"
        )


def world_plant(
    description: RobotDescription,
    world: WorldPerturbation,
    *,
    timestep: float,
    integrator: MujocoIntegrator | None,
    apply_torque_limits: bool,
    collision: CollisionGeometry,
) -> MujocoPlant:
    """The single plant of one world (``timestep`` [s]; the world's payload [kg], mass scale
    [-] and friction): its perturbed model is the one a batch steps (the model building is
    MujocoPlant's, never a second copy)."""
    return MujocoPlant(
        description,
        timestep=timestep,
        friction=world.friction,
        sensors=world.sensors,
        integrator=integrator,
        apply_torque_limits=apply_torque_limits,
        mass_scale=world.mass_scale,
        payload=world.payload,
        collision=collision,
    )


def world_rows(name: str, value: ArrayLike, k: int, dof: int) -> FloatArray:
    """``value`` (joint positions [rad] or velocities [rad/s]) as ``k`` finite rows of ``dof``
    (a single ``(dof,)`` row is repeated)."""
    array = np.asarray(value, dtype=float)
    if array.shape == (dof,):
        array = np.broadcast_to(array, (k, dof))
    if array.shape != (k, dof):
        raise DimensionMismatch(name, (k, dof), array.shape)
    if not np.isfinite(array).all():
        raise NonFiniteValue(name, array)
    return array


class BatchedMujocoPlant:
    """``N`` MuJoCo simulations of one robot, one per :class:`WorldPerturbation`, stepped
    together in C by ``mujoco.rollout`` on a persistent thread pool.

    Each world's MjModel is built by :class:`~roboctl.plants.mujoco_plant.MujocoPlant` itself
    (same file, same perturbation code, torques on ``qfrc_applied`` with actuation off), and
    each world follows the same trajectory as a separate ``MujocoPlant`` (behind a
    ``DelayedPlant`` when delayed) to round-off: the worlds differ in parameters, not in
    structure, so rollout steps them all in one call. Two things are not carried between
    calls: the constraint solver's warm start (rollout starts each call from zero; with
    MuJoCo's default Newton solver the solution is exact for the active set, so this changes
    only its iteration count). Where a single plant raises SimulationDiverged (MuJoCo's
    bad-``qacc`` reset, a runaway velocity), the batch flags that world ``diverged`` in the
    reading and steps the others on; reset it. No contact surfaces, external wrenches or F/T
    sensors: those stay with MujocoPlant.

    Cost per control tick: one rollout call for all worlds (``substeps`` plant steps each);
    a friction law other than viscous–Coulomb needs one call per plant step, with the law
    evaluated in NumPy for all worlds sharing it. Noisy sensors draw from each world's own
    generator (one small NumPy call per noisy world and tick), which is what keeps every world
    equal to its single plant; encoders that only quantise are rounded for all such worlds in
    one call (the same elementwise arithmetic).

    Args:
        description: The robot.
        worlds: One perturbation per world (``N = len(worlds)`` ≥ 1).
        timestep: Plant integration step [s].
        integrator: MuJoCo integrator; the file's choice when ``None``.
        apply_torque_limits: Clip torques to ``description.limits.torque_max``.
        collision: Collision geometry of a plant generated from a URDF.
        nthread: Threads of the rollout pool (default: ``os.cpu_count()``); 0 steps on the
            calling thread.
        delay_capacity: The longest delay [ticks] :meth:`set_world` may give a world later
            (a domain randomisation's upper bound); the worlds' own delays always fit.
    """

    def __init__(
        self,
        description: RobotDescription,
        worlds: Sequence[WorldPerturbation],
        *,
        timestep: float = 1e-3,
        integrator: MujocoIntegrator | None = None,
        apply_torque_limits: bool = True,
        collision: CollisionGeometry = CollisionGeometry.NONE,
        nthread: int | None = None,
        delay_capacity: int = 0,
    ) -> None:
        worlds, ring_rows = checked_worlds(worlds, delay_capacity)
        self.worlds = worlds
        self._description = description
        self._timestep, self._integrator = timestep, integrator
        self._apply_torque_limits, self._collision = apply_torque_limits, collision
        # One MujocoPlant per world builds (and keeps) its perturbed model: no second copy of
        # the model building, and their MjData serve the per-world dynamics terms.
        self._plants = [self._single(w) for w in worlds]
        self.name = description.name
        self._models = [p.mj_model for p in self._plants]
        m = self._models[0]
        n = self._dof = int(m.nv)
        N = self._num_worlds = len(worlds)
        self.torque_max: FloatArray = self._plants[0].torque_max.copy()
        self._torque_min: FloatArray = -self.torque_max
        self._nstate = mujoco.mj_stateSize(m, _STATE)
        # FULLPHYSICS is laid out in mjtState bit order: time, qpos, qvel, then the rest.
        self._q_slice = slice(1, 1 + int(m.nq))
        self._v_slice = slice(1 + int(m.nq), 1 + int(m.nq) + n)
        self._state = np.zeros((N, self._nstate))
        if nthread is None:
            nthread = os.cpu_count() or 1
        if nthread < 0:
            raise ValueError(f"nthread must be 0 or more, got {nthread}")
        self._rollout = rollout.Rollout(nthread=nthread)
        self._datas = [mujoco.MjData(m) for _ in range(max(nthread, 1))]
        self._nsensordata = int(m.nsensordata)
        self._outputs: dict[int, tuple[FloatArray, FloatArray]] = {}
        # Delay: a ring of the last (longest delay + 1) commands per world.
        self._ring = np.zeros((ring_rows, N, n))
        self._ticks = np.zeros(N, dtype=np.int64)
        self._rows = np.arange(N)
        self._rngs = [w.sensors.generator() for w in worlds]
        self._derive()
        self._tau_applied = np.zeros((N, n))
        self._shape = (N, n)
        # The last measured readings: a partial reset re-reads only the worlds it resets.
        self._q_measured = np.zeros((N, n))
        self._v_measured = np.zeros((N, n))

    # ------------------------------------------------------------------------- protocol

    @property
    def num_worlds(self) -> int:
        """Number of worlds ``N``."""
        return self._num_worlds

    @property
    def dof(self) -> int:
        """Number of joints of each world."""
        return self._dof

    @property
    def timestep(self) -> float:
        """Integration step [s]."""
        return float(self._models[0].opt.timestep)

    @property
    def time(self) -> FloatArray:
        """Simulated time of each world [s], shape (N,)."""
        return self._state[:, 0].copy()

    def reset(
        self,
        q: ArrayLike,
        v: ArrayLike | None = None,
        *,
        worlds: Sequence[int] | NDArray[np.integer[Any]] | None = None,
    ) -> BatchReading:
        """Reset worlds to ``(q [rad], v [rad/s])`` at time 0, drop the commands in flight and
        re-seed their sensor noise, as ``MujocoPlant.reset`` (and ``DelayedPlant.reset``) do.

        Args:
            q: Joint positions, shape (n,) for every reset world or (k, n) one row each.
            v: Joint velocities, same shapes; zero by default.
            worlds: Indices of the worlds to reset (k of them); all when ``None``. The others
                keep running; the reading covers every world.
        """
        rows = self._rows if worlds is None else np.asarray(worlds, dtype=np.int64).reshape(-1)
        k = rows.size
        q_rows = self._rows_of("q", q, k)
        v_rows = np.zeros((k, self._dof)) if v is None else self._rows_of("v", v, k)
        self._state[rows] = 0.0
        self._state[rows, self._q_slice] = q_rows
        self._state[rows, self._v_slice] = v_rows
        self._ticks[rows] = 0
        self._tau_applied[rows] = 0.0
        for i in rows.tolist():
            self._rngs[i] = self.worlds[i].sensors.generator()
        return self._read(np.zeros(self._num_worlds, dtype=bool), rows)

    def step(self, tau: ArrayLike, substeps: int = 1) -> BatchReading:
        """Hold torques ``tau`` [N·m], shape (N, n), for ``substeps`` plant steps in every world
        (each world's delay applies first, then its torque limits).

        Raises:
            DimensionMismatch: If ``tau`` is not (N, n).
            NonFiniteValue: If ``tau`` holds NaN or infinities (nothing is applied).
        """
        tau = np.asarray(tau, dtype=float)
        if tau.shape != self._shape:
            raise DimensionMismatch("tau", self._shape, tau.shape)
        if not np.isfinite(tau).all():
            raise NonFiniteValue("tau", tau)
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        command = self._delay(tau) if self._delayed else tau
        time_before = self._state[:, 0].copy()
        applied = np.minimum(np.maximum(command, self._torque_min), self.torque_max)
        if not self._explicit:
            self._roll(np.repeat(applied[:, None, :], substeps, axis=1), substeps)
        else:
            for _ in range(substeps):
                force = applied.copy()
                qvel = self._state[:, self._v_slice]
                for law, rows in self._explicit:
                    force[rows] = applied[rows] - law.torque(qvel[rows])
                self._roll(force[:, None, :], 1)
        self._tau_applied = applied
        qvel = self._state[:, self._v_slice]
        speed_squared = np.einsum("ij,ij->i", qvel, qvel)
        # NaN compares False: a non-finite world is flagged too. MuJoCo resets a world whose
        # acceleration blew up (bad qacc) to time 0 mid-rollout: its clock fell behind.
        advanced = self._state[:, 0] - time_before
        diverged = ~(speed_squared < MAX_PLAUSIBLE_SPEED**2) | (
            advanced < (substeps - 0.5) * self.timestep
        )
        return self._read(diverged, self._rows)

    def ground_truth(self) -> tuple[FloatArray, FloatArray]:
        """Exact ``(q [rad], v [rad/s])`` of every world, (N, n) each (tests and metrics)."""
        return (
            self._state[:, self._q_slice].copy(),
            self._state[:, self._v_slice].copy(),
        )

    def close(self) -> None:
        """Stop the thread pool (also done when the plant is garbage-collected)."""
        self._rollout.close()

    def set_world(self, index: int, world: WorldPerturbation) -> None:
        """Give world ``index`` another perturbation (a domain randomisation's new draw);
        reset it before stepping it again. Builds one MujocoPlant (≈ 2 ms on the Panda).

        Raises:
            ValueError: If the new delay exceeds the ``delay_capacity`` the batch was built with.
        """
        if not isinstance(world, WorldPerturbation):
            raise TypeError(f"world must be a WorldPerturbation, got {world!r}")
        check_delay_fits(world, self._ring.shape[0])
        plant = self._single(world)
        self._plants[index] = plant
        self._models[index] = plant.mj_model
        worlds = list(self.worlds)
        worlds[index] = world
        self.worlds = tuple(worlds)
        self._rngs[index] = world.sensors.generator()
        self._derive()

    def _single(self, world: WorldPerturbation) -> MujocoPlant:
        return world_plant(
            self._description, world, timestep=self._timestep, integrator=self._integrator,
            apply_torque_limits=self._apply_torque_limits, collision=self._collision,
        )  # fmt: skip

    def _derive(self) -> None:
        """The per-world tables that follow from ``worlds``."""
        worlds = self.worlds
        # Friction laws MuJoCo does not simulate itself, grouped by law: one NumPy call each.
        groups: dict[int, tuple[JointFriction, list[int]]] = {}
        for i, w in enumerate(worlds):
            if w.friction is not None and not isinstance(w.friction, ViscousCoulombFriction):
                groups.setdefault(id(w.friction), (w.friction, []))[1].append(i)
        self._explicit = [(law, np.array(rows)) for law, rows in groups.values()]
        self._delays = np.array([w.delay_ticks for w in worlds])
        self._delayed = bool(self._delays.any())
        self._zero_start = np.array([w.delay_start is DelayStart.ZERO_TORQUE for w in worlds])
        # Worlds whose sensors draw noise read one by one from their own generator; worlds
        # that only quantise are rounded together (the same elementwise arithmetic).
        self._noisy = [
            i
            for i, w in enumerate(worlds)
            if w.sensors.position_noise_std > 0 or w.sensors.velocity_noise_std > 0
        ]
        quantised = [
            i
            for i, w in enumerate(worlds)
            if i not in self._noisy and w.sensors.encoder_resolution > 0
        ]
        self._quantised = np.array(quantised, dtype=np.int64)
        self._quantum = np.array([[worlds[i].sensors.encoder_resolution] for i in quantised])

    # ---------------------------------------------------- dynamics terms for batched laws

    def dynamics_terms(self, q: ArrayLike, v: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Each world's own ``M(q)`` [kg·m²] (N, n, n), armature included, and bias
        ``C(q, q̇) q̇ + g(q)`` [N·m] (N, n), at ``(q, v)`` (N, n) each: one ``mj_forward`` per
        world in C (its perturbed masses and payload included)."""
        q_rows, v_rows = self._rows_of("q", q, self._num_worlds), self._rows_of("v", v, None)
        M = np.empty((self._num_worlds, self._dof, self._dof))
        bias = np.empty((self._num_worlds, self._dof))
        for i, plant in enumerate(self._plants):
            plant.set_state(q_rows[i], v_rows[i])
            M[i] = plant.mass_matrix()
            bias[i] = plant.bias_forces()
        return M, bias

    def gravity(self, q: ArrayLike) -> FloatArray:
        """Each world's own ``g(q)`` [N·m] (N, n): the bias at rest, one ``mj_forward`` per
        world."""
        q_rows = self._rows_of("q", q, self._num_worlds)
        zero = np.zeros(self._dof)
        g = np.empty((self._num_worlds, self._dof))
        for i, plant in enumerate(self._plants):
            plant.set_state(q_rows[i], zero)
            g[i] = plant.bias_forces()
        return g

    # -------------------------------------------------------------------------- internals

    def _rows_of(self, name: str, value: ArrayLike, k: int | None) -> FloatArray:
        return world_rows(name, value, self._num_worlds if k is None else k, self._dof)

    def _delay(self, tau: FloatArray) -> FloatArray:
        """The command each world applies now: its own from ``delay_ticks`` ticks ago."""
        ring, ticks, rows = self._ring, self._ticks, self._rows
        size = ring.shape[0]
        ring[ticks % size, rows] = tau
        source = ticks - self._delays
        early = source < 0
        # Before its first command has come through, a world repeats it (held at tick 0,
        # which the ring keeps until then) or applies nothing.
        command = ring[np.where(early, 0, source % size), rows]
        command[early & self._zero_start] = 0.0
        self._ticks = ticks + 1
        return command

    def _roll(self, control: FloatArray, nstep: int) -> None:
        state, sensordata = self._outputs.get(nstep, (None, None))
        if state is None or sensordata is None:
            state = np.empty((self._num_worlds, nstep, self._nstate))
            sensordata = np.empty((self._num_worlds, nstep, self._nsensordata))
            self._outputs[nstep] = (state, sensordata)
        self._rollout.rollout(
            self._models,
            self._datas,
            self._state,
            np.ascontiguousarray(control),
            control_spec=_CONTROL,
            skip_checks=True,
            nstep=nstep,
            initial_warmstart=None,
            state=state,
            sensordata=sensordata,
            chunk_size=None,
        )
        self._state[:] = state[:, -1]

    def _read(self, diverged: np.ndarray, rows: np.ndarray) -> BatchReading:
        """Measure the worlds in ``rows`` (each from its own noise generator, in the same
        order of draws as its single plant) and read out every world."""
        q_true, v_true = self._state[:, self._q_slice], self._state[:, self._v_slice]
        self._q_measured[rows] = q_true[rows]
        self._v_measured[rows] = v_true[rows]
        if self._quantised.size:
            # JointSensors.measure's rounding, for every quantising world at once (a partial
            # reset re-reads only its own worlds).
            quantum, worlds = self._quantum, self._quantised
            if rows is not self._rows:
                keep = np.isin(worlds, rows)
                quantum, worlds = quantum[keep], worlds[keep]
            self._q_measured[worlds] = np.round(q_true[worlds] / quantum) * quantum
        if self._noisy:
            update = np.zeros(self._num_worlds, dtype=bool)
            update[rows] = True
            for i in self._noisy:
                if update[i]:
                    self._q_measured[i], self._v_measured[i] = self.worlds[i].sensors.measure(
                        q_true[i], v_true[i], self._rngs[i]
                    )
        return BatchReading(
            t=self._state[:, 0].copy(),
            q=self._q_measured.copy(),
            v=self._v_measured.copy(),
            tau_applied=self._tau_applied.copy(),
            diverged=diverged,
        )

    def __repr__(self) -> str:
        return (
            f"BatchedMujocoPlant({self.name!r}, worlds={self._num_worlds}, dof={self._dof}, "
            f"timestep={self.timestep})"
        )
