# Warp's array methods (numpy, assign, zero_) and wp.init carry no annotations.
# mypy: disable-error-code="no-untyped-call"
"""BatchedWarpPlant: N copies of one robot stepped together by MuJoCo Warp, on a CUDA device
(or Warp's CPU device, for tests), with the state kept on the device.

The optional ``gpu`` extra (``mujoco-warp``, which brings ``warp-lang``) provides the two
libraries; only the batch's device modules import them (this one, the device laws of
:mod:`roboctl.batch.warp_laws`, and the torch environments).
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NamedTuple, cast, no_type_check

import mujoco
import mujoco_warp as mjw  # type: ignore[import-untyped]
import numpy as np
import warp as wp
from numpy.typing import NDArray

from roboctl._validation import ArrayLike
from roboctl.batch.plant import (
    BatchReading,
    WorldPerturbation,
    check_delay_fits,
    checked_worlds,
    world_plant,
    world_rows,
)
from roboctl.errors import DimensionMismatch, NonFiniteValue, RoboctlError
from roboctl.models.description import RobotDescription
from roboctl.models.friction import ViscousCoulombFriction
from roboctl.plants.delayed_plant import DelayStart
from roboctl.plants.mujoco_model import CollisionGeometry
from roboctl.plants.mujoco_plant import MujocoIntegrator, MujocoPlant
from roboctl.plants.plant import MAX_PLAUSIBLE_SPEED
from roboctl.types import FloatArray

if TYPE_CHECKING:
    import torch

#: MuJoCo Warp's model fields that may differ between worlds (their array spec leads with
#: ``*``: one row shared, or one per world). A perturbation that changes any other field of
#: the model cannot be batched.
BATCHABLE_FIELDS: frozenset[str] = frozenset(
    f.name
    for f in dataclasses.fields(mjw.Model)
    if tuple(getattr(f.type, "shape", ()) or ())[:1] == ("*",)
)

#: Fields MuJoCo Warp reads only for sleeping islands (``mjENBL_SLEEP``), which a batch never
#: enables: worlds may differ in them (``mj_setConst`` derives them from the inertias).
_SLEEP_ONLY_FIELDS: frozenset[str] = frozenset({"dof_length"})


class DeviceUnavailable(RoboctlError, RuntimeError):
    """The compute device a batched plant was asked for is not present."""


class DeviceReading(NamedTuple):
    """Sensor readings of every world after a step, as fresh float32 Warp arrays on the
    plant's device (ideal sensors: the readings are the state).

    Attributes:
        t: Simulated time of each world [s], shape (N,).
        q: Joint positions [rad], shape (N, n).
        v: Joint velocities [rad/s], shape (N, n).
        tau_applied: Torque each world's joints received [N·m] (delayed, clipped), (N, n).
        diverged: 1 for worlds whose simulation blew up in this step, else 0, shape (N,).
    """

    t: wp.array[Any]
    q: wp.array[Any]
    v: wp.array[Any]
    tau_applied: wp.array[Any]
    diverged: wp.array[Any]

    def torch(self) -> tuple[torch.Tensor, ...]:
        """The same five arrays as torch tensors sharing their memory (no copy).

        Raises:
            DeviceUnavailable: If the arrays are on CUDA and this torch build has no CUDA.
        """
        import torch

        on_cuda = self.q.device is not None and self.q.device.is_cuda
        if on_cuda and not torch.cuda.is_available():
            raise DeviceUnavailable(
                "this torch build has no CUDA (roboctl's rl extra pins the CPU build); install "
                "a CUDA build of torch to share the readings, or copy them with .host()"
            )
        return tuple(wp.to_torch(a) for a in self)

    def host(self) -> BatchReading:
        """A :class:`~roboctl.batch.plant.BatchReading` of float64 NumPy copies."""
        return BatchReading(
            t=self.t.numpy().astype(float),
            q=self.q.numpy().astype(float),
            v=self.v.numpy().astype(float),
            tau_applied=self.tau_applied.numpy().astype(float),
            diverged=self.diverged.numpy() != 0,
        )


@wp.kernel
@no_type_check  # a Warp kernel: compiled by Warp, not Python that mypy can check
def _command(
    tau: wp.array2d[wp.float32],
    ring: wp.array3d[wp.float32],
    ticks: wp.array[wp.int32],
    delays: wp.array[wp.int32],
    zero_start: wp.array[wp.int32],
    tau_max: wp.array[wp.float32],
    qfrc_applied: wp.array2d[wp.float32],
    tau_applied: wp.array2d[wp.float32],
) -> None:
    """One world per thread: push the command into its ring, take the one ``delay`` ticks
    old (BatchedMujocoPlant's rule), clip it, and apply it."""
    i = wp.tid()
    size = ring.shape[0]
    n = tau.shape[1]
    tick = ticks[i]
    for j in range(n):
        ring[tick % size, i, j] = tau[i, j]
    source = tick - delays[i]
    slot = wp.int32(0)
    zero = False
    if source >= 0:
        slot = source % size
    elif zero_start[i] != 0:
        zero = True
    for j in range(n):
        c = ring[slot, i, j]
        if zero:
            c = wp.float32(0.0)
        c = wp.clamp(c, -tau_max[j], tau_max[j])
        tau_applied[i, j] = c
        qfrc_applied[i, j] = c
    ticks[i] = tick + 1


@wp.kernel
@no_type_check  # a Warp kernel: compiled by Warp, not Python that mypy can check
def _count_nonfinite(tau: wp.array2d[wp.float32], count: wp.array[wp.int32]) -> None:
    i, j = wp.tid()
    if not wp.isfinite(tau[i, j]):
        wp.atomic_add(count, 0, 1)


@wp.kernel
@no_type_check  # a Warp kernel: compiled by Warp, not Python that mypy can check
def _flag_diverged(
    qvel: wp.array2d[wp.float32],
    time: wp.array[wp.float32],
    time_before: wp.array[wp.float32],
    min_advance: wp.float32,
    max_speed_squared: wp.float32,
    diverged: wp.array[wp.int32],
) -> None:
    """A world diverged when its speed is implausible or not finite (NaN fails ``<``), or its
    clock did not advance (the same test as BatchedMujocoPlant)."""
    i = wp.tid()
    speed_squared = wp.float32(0.0)
    for j in range(qvel.shape[1]):
        speed_squared += qvel[i, j] * qvel[i, j]
    ok = speed_squared < max_speed_squared and time[i] - time_before[i] >= min_advance
    diverged[i] = wp.where(ok, 0, 1)


def _device(device: str | None) -> Any:
    """The Warp device to run on; a CUDA device unless ``"cpu"`` is asked for."""
    wp.init()
    if (device is None or device.startswith("cuda")) and not wp.is_cuda_available():
        raise DeviceUnavailable(
            "no CUDA device found (Warp sees: "
            f"{', '.join(d.alias for d in wp.get_devices())}); run on a machine with an "
            "NVIDIA GPU and driver, pass device='cpu' (slow, for tests), or use "
            "roboctl.batch.plant.BatchedMujocoPlant"
        )
    try:
        return wp.get_device(device)
    except (RuntimeError, ValueError) as e:
        raise DeviceUnavailable(
            f"Warp has no device {device!r}; known: {', '.join(d.alias for d in wp.get_devices())}"
        ) from e


def _check_supported(index: int, world: WorldPerturbation) -> None:
    """Refuse what MuJoCo Warp cannot simulate per world, before any model is built."""
    if not isinstance(world, WorldPerturbation):
        raise TypeError(f"worlds[{index}] must be a WorldPerturbation, got {world!r}")
    if world.friction is not None and not isinstance(world.friction, ViscousCoulombFriction):
        raise ValueError(
            f"worlds[{index}]: the GPU batch simulates only ViscousCoulombFriction (MuJoCo's "
            f"damping and frictionloss), not {type(world.friction).__name__}; fit one or use "
            "BatchedMujocoPlant"
        )
    if not world.sensors.is_ideal:
        raise ValueError(
            f"worlds[{index}]: the GPU batch reads ideal sensors only; add noise to the "
            "readings yourself or use BatchedMujocoPlant"
        )


class BatchedWarpPlant:
    """``N`` MuJoCo Warp simulations of one robot, one per :class:`WorldPerturbation`, with
    the state on one device and the same interface as
    :class:`~roboctl.batch.plant.BatchedMujocoPlant`.

    Each world's MjModel is built by :class:`~roboctl.plants.mujoco_plant.MujocoPlant` (one
    per distinct perturbation object), and the fields in which the worlds differ become
    MuJoCo Warp's per-world model rows. Supported per world: ``mass_scale``, ``payload``
    (body mass, inertia, centre of mass and the derived subtree masses and solver weights),
    ``ViscousCoulombFriction`` (dof damping and frictionloss), ``delay_ticks`` and
    ``delay_start`` (a ring of commands on the device). Refused with a one-line error: other
    friction laws (they need a host-side law every plant step), noisy sensors, and worlds
    differing in a model field MuJoCo Warp holds once for all worlds (:data:`BATCHABLE_FIELDS`
    lists the others). :meth:`dynamics_terms` and :meth:`gravity` give each world's own
    terms, as the CPU batch does.

    Precision: MuJoCo Warp computes in float32, so worlds follow their ``MujocoPlant`` to a
    float32 tolerance (see ``tests/batch/test_warp_plant.py``), not round-off.

    :meth:`step` takes NumPy, a Warp array or a torch tensor on the plant's device (both
    zero-copy) and returns host NumPy readings; :meth:`step_device` keeps everything on the
    device (:meth:`DeviceReading.torch` views it from torch). On CUDA the ``substeps`` plant
    steps of a tick are one captured CUDA graph.

    Args:
        description: The robot.
        worlds: One perturbation per world (``N = len(worlds)`` ≥ 1).
        timestep: Plant integration step [s].
        integrator: MuJoCo integrator; the file's choice when ``None``.
        apply_torque_limits: Clip torques to ``description.limits.torque_max``.
        collision: Collision geometry of a plant generated from a URDF.
        device: Warp device (``"cuda"``, ``"cuda:1"``, ``"cpu"``); the default CUDA device
            when ``None``.
        delay_capacity: The longest delay [ticks] :meth:`set_world` may give a world later.

    Raises:
        DeviceUnavailable: If no CUDA device is present (and ``device`` is not ``"cpu"``).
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
        device: str | None = None,
        delay_capacity: int = 0,
    ) -> None:
        worlds, ring_rows = checked_worlds(worlds, delay_capacity)
        for i, world in enumerate(worlds):
            _check_supported(i, world)
        self.device = _device(device)
        self.worlds = worlds
        self._description = description
        self._timestep, self._integrator = timestep, integrator
        self._apply_torque_limits, self._collision = apply_torque_limits, collision
        self.name = description.name
        # One MujocoPlant per distinct perturbation object (a randomised batch of 16k worlds
        # usually repeats a few): the same model building as the CPU batch, no second copy.
        plants: dict[int, MujocoPlant] = {}
        for world in worlds:
            if id(world) not in plants:
                plants[id(world)] = self._single(world)
        distinct = list(plants.values())
        base = distinct[0].mj_model
        self._base = base
        self._sleeping = bool(base.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP)
        self._batched = tuple(
            sorted({name for p in distinct[1:] for name in self._differing(p.mj_model)})
        )
        N = self._num_worlds = len(worlds)
        n = self._dof = int(base.nv)
        self.torque_max: FloatArray = distinct[0].torque_max.copy()
        with wp.ScopedDevice(self.device):
            self._model = mjw.put_model(base, batch_sizes=dict.fromkeys(self._batched, N))
            self._data = mjw.make_data(base, nworld=N)
            rows = [plants[id(w)].mj_model for w in worlds]
            for name in self._batched:
                field = getattr(self._model, name)
                values = np.stack([getattr(m, name) for m in rows])
                field.assign(wp.array(values, dtype=field.dtype))
            self._ring = wp.zeros((ring_rows, N, n), dtype=wp.float32)
            self._ticks = wp.zeros(N, dtype=wp.int32)
            self._delays = wp.array([w.delay_ticks for w in worlds], dtype=wp.int32)
            self._zero_start = wp.array(
                [int(w.delay_start is DelayStart.ZERO_TORQUE) for w in worlds], dtype=wp.int32
            )
            self._tau_max = wp.array(self.torque_max.astype(np.float32), dtype=wp.float32)
            self._tau = wp.zeros((N, n), dtype=wp.float32)
            self._tau_applied = wp.zeros((N, n), dtype=wp.float32)
            self._time_before = wp.zeros(N, dtype=wp.float32)
            self._diverged = wp.zeros(N, dtype=wp.int32)
            self._nonfinite = wp.zeros(1, dtype=wp.int32)
        self._graphs: dict[int, Any] = {}
        self._scratch: Any = None  # a second state for dynamics_terms, made on first use
        self._shape = (N, n)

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
        return float(self._base.opt.timestep)

    @property
    def time(self) -> FloatArray:
        """Simulated time of each world [s], shape (N,) (float32 on the device)."""
        time: FloatArray = self._data.time.numpy().astype(float)
        return time

    @property
    def batched_fields(self) -> tuple[str, ...]:
        """MuJoCo Warp model fields that hold one row per world in this batch."""
        return self._batched

    def reset(
        self,
        q: ArrayLike,
        v: ArrayLike | None = None,
        *,
        worlds: Sequence[int] | NDArray[np.integer[Any]] | None = None,
    ) -> BatchReading:
        """Reset worlds to ``(q [rad], v [rad/s])`` at time 0 and drop the commands in flight,
        as ``BatchedMujocoPlant.reset`` does.

        Args:
            q: Joint positions, shape (n,) for every reset world or (k, n) one row each.
            v: Joint velocities, same shapes; zero by default.
            worlds: Indices of the worlds to reset (k of them); all when ``None``.
        """
        N, n = self._shape
        rows = np.arange(N) if worlds is None else np.asarray(worlds, dtype=np.int64).reshape(-1)
        q_rows = self._rows_of("q", q, rows.size)
        v_rows = np.zeros((rows.size, n)) if v is None else self._rows_of("v", v, rows.size)
        mask = np.zeros(N, dtype=bool)
        mask[rows] = True
        d = self._data
        with wp.ScopedDevice(self.device):
            mjw.reset_data(self._model, d, reset=wp.array(mask, dtype=bool))
            # A reset is rare next to steps: a host round trip of (N, n) keeps this simple.
            for target, values in ((d.qpos, q_rows), (d.qvel, v_rows)):
                host = target.numpy()
                host[rows] = values
                target.assign(host)
            for state in (self._ticks, self._diverged):
                host_int = state.numpy()
                host_int[rows] = 0
                state.assign(host_int)
            applied = self._tau_applied.numpy()
            applied[rows] = 0.0
            self._tau_applied.assign(applied)
        return self._reading().host()

    def step(
        self, tau: ArrayLike | wp.array[Any] | torch.Tensor, substeps: int = 1
    ) -> BatchReading:
        """Hold torques ``tau`` [N·m], shape (N, n), for ``substeps`` plant steps in every world
        (each world's delay applies first, then its torque limits); readings on the host.

        Raises:
            DimensionMismatch: If ``tau`` is not (N, n).
            NonFiniteValue: If ``tau`` holds NaN or infinities (nothing is applied).
        """
        return self.step_device(tau, substeps).host()

    def step_device(
        self, tau: ArrayLike | wp.array[Any] | torch.Tensor, substeps: int = 1
    ) -> DeviceReading:
        """:meth:`step` (``tau`` [N·m], ``(N, n)``) with the readings (``q`` [rad], ``v``
        [rad/s], ``tau_applied`` [N·m]) left on the device (fresh float32 arrays).

        ``tau`` on the device (a float32 Warp array or torch tensor) is used in place;
        anything else is copied there once. Each call reads one integer back to the host (the
        finiteness check of ``tau``, so that a bad command raises before anything is applied).
        """
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        command = self._on_device(tau)
        with wp.ScopedDevice(self.device):
            self._nonfinite.zero_()
            wp.launch(_count_nonfinite, dim=self._shape, inputs=[command, self._nonfinite])
            if int(self._nonfinite.numpy()[0]):
                raise NonFiniteValue("tau", command.numpy())
            d = self._data
            wp.launch(
                _command,
                dim=self._num_worlds,
                inputs=[
                    command,
                    self._ring,
                    self._ticks,
                    self._delays,
                    self._zero_start,
                    self._tau_max,
                    d.qfrc_applied,
                    self._tau_applied,
                ],
            )
            wp.copy(self._time_before, d.time)
            self._advance(substeps)
            wp.launch(
                _flag_diverged,
                dim=self._num_worlds,
                inputs=[
                    d.qvel,
                    d.time,
                    self._time_before,
                    wp.float32((substeps - 0.5) * self.timestep),
                    wp.float32(MAX_PLAUSIBLE_SPEED**2),
                    self._diverged,
                ],
            )
        return self._reading()

    def ground_truth(self) -> tuple[FloatArray, FloatArray]:
        """``(q [rad], v [rad/s])`` of every world, (N, n) each, float64 copies on the host."""
        return (
            self._data.qpos.numpy().astype(float),
            self._data.qvel.numpy().astype(float),
        )

    def close(self) -> None:
        """Drop the captured graphs (device memory goes with the plant)."""
        self._graphs.clear()

    def set_world(self, index: int, world: WorldPerturbation) -> None:
        """Give world ``index`` another perturbation (a domain randomisation's new draw);
        reset it before stepping it again.

        Raises:
            ValueError: If the new world differs from the batch's first world in a model field
                the batch was not built to vary, or its delay exceeds ``delay_capacity``.
        """
        _check_supported(index, world)
        check_delay_fits(world, self._ring.shape[0])
        model = self._single(world).mj_model
        fixed = sorted(set(self._differing(model)) - set(self._batched))
        if fixed:
            raise ValueError(
                f"world {index} would differ in {', '.join(fixed)}, which this batch holds once "
                "for all worlds; build the batch with one such world among its worlds"
            )
        with wp.ScopedDevice(self.device):
            for name in self._batched:
                row = getattr(self._model, name)[index : index + 1]
                row.assign(wp.array(np.asarray(getattr(model, name))[None], dtype=row.dtype))
            self._delays[index : index + 1].assign(np.array([world.delay_ticks], np.int32))
            zero = int(world.delay_start is DelayStart.ZERO_TORQUE)
            self._zero_start[index : index + 1].assign(np.array([zero], np.int32))
        worlds = list(self.worlds)
        worlds[index] = world
        self.worlds = tuple(worlds)

    # ---------------------------------------------------- dynamics terms for batched laws

    def dynamics_terms(self, q: ArrayLike, v: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Each world's own ``M(q)`` [kg·m²] (N, n, n), armature included, and bias
        ``C(q, q̇) q̇ + g(q)`` [N·m] (N, n), at ``(q, v)`` (N, n) each, as
        ``BatchedMujocoPlant.dynamics_terms`` gives them (float32 on the device, returned as
        float64 host copies): MuJoCo Warp's position and velocity stages on a scratch copy of
        the state, then ``M`` one column per joint (n products with unit vectors)."""
        scratch = self._terms_at(q, v)
        N, n = self._shape
        M = np.empty((N, n, n))
        with wp.ScopedDevice(self.device):
            unit = wp.zeros((N, n), dtype=wp.float32)
            column = wp.zeros((N, n), dtype=wp.float32)
            for j in range(n):
                unit.zero_()
                unit[:, j : j + 1].fill_(1.0)
                mjw.mul_m(self._model, scratch, column, unit)
                M[:, :, j] = column.numpy()
        return M, scratch.qfrc_bias.numpy().astype(float)

    def gravity(self, q: ArrayLike) -> FloatArray:
        """Each world's own ``g(q)`` [N·m] (N, n): the bias at rest."""
        scratch = self._terms_at(q, np.zeros(self._dof))
        g: FloatArray = scratch.qfrc_bias.numpy().astype(float)
        return g

    def device_terms(
        self, q: wp.array[Any], v: wp.array[Any], x: wp.array[Any] | None = None
    ) -> tuple[wp.array[Any] | None, wp.array[Any]]:
        """Each world's own ``M(q) x`` (``None`` without ``x``) and bias ``C(q, q̇) q̇ + g(q)``
        [N·m] at ``(q [rad], v [rad/s])``, everything (N, n) float32 on the device and the
        results fresh arrays: the device laws' terms, with nothing leaving the device."""
        for name, array in (("q", q), ("v", v), ("x", x)):
            if array is not None:
                self.check_device_rows(name, array)
        with wp.ScopedDevice(self.device):
            if self._scratch is None:
                self._scratch = mjw.make_data(self._base, nworld=self._num_worlds)
            scratch = self._scratch
            wp.copy(scratch.qpos, q)
            wp.copy(scratch.qvel, v)
            mjw.fwd_position(self._model, scratch)
            mjw.fwd_velocity(self._model, scratch)
            product = None
            if x is not None:
                product = wp.empty(self._shape, dtype=wp.float32)
                mjw.mul_m(self._model, scratch, product, x)
            return product, wp.clone(scratch.qfrc_bias)

    # -------------------------------------------------------------------------- internals

    def check_device_rows(self, name: str, array: wp.array[Any]) -> None:
        """``array`` is (N, n) float32 on this plant's device, or a one-line error."""
        if not isinstance(array, wp.array) or tuple(array.shape) != self._shape:
            raise DimensionMismatch(name, self._shape, tuple(getattr(array, "shape", ())))
        if array.device != self.device or array.dtype != wp.float32:
            raise ValueError(
                f"{name} must be float32 on {self.device.alias}, got {array.dtype.__name__} "
                f"on {array.device}; move it there first"
            )

    def _terms_at(self, q: ArrayLike, v: ArrayLike) -> Any:
        """A scratch MuJoCo Warp state at ``(q, v)`` with positions and velocities computed
        (the simulation's own state, warm start included, stays as it is)."""
        q_rows = self._rows_of("q", q, self._num_worlds)
        v_rows = self._rows_of("v", v, self._num_worlds)
        with wp.ScopedDevice(self.device):
            if self._scratch is None:
                self._scratch = mjw.make_data(self._base, nworld=self._num_worlds)
            scratch = self._scratch
            scratch.qpos.assign(q_rows.astype(np.float32))
            scratch.qvel.assign(v_rows.astype(np.float32))
            mjw.fwd_position(self._model, scratch)
            mjw.fwd_velocity(self._model, scratch)
        return scratch

    def _single(self, world: WorldPerturbation) -> MujocoPlant:
        return world_plant(
            self._description, world, timestep=self._timestep, integrator=self._integrator,
            apply_torque_limits=self._apply_torque_limits, collision=self._collision,
        )  # fmt: skip

    def _differing(self, model: mujoco.MjModel) -> list[str]:
        """MuJoCo Warp model fields in which ``model`` differs from the batch's first world;
        raises on one that cannot vary per world."""
        names = []
        for f in dataclasses.fields(mjw.Model):
            ours, theirs = getattr(self._base, f.name, None), getattr(model, f.name, None)
            if not isinstance(ours, np.ndarray) or np.array_equal(ours, np.asarray(theirs)):
                continue
            if f.name in _SLEEP_ONLY_FIELDS and not self._sleeping:
                continue
            if f.name not in BATCHABLE_FIELDS:
                raise ValueError(
                    f"these worlds differ in the MuJoCo model field {f.name!r}, which MuJoCo "
                    "Warp cannot vary per world; use BatchedMujocoPlant for such a batch"
                )
            names.append(f.name)
        return names

    def _on_device(self, tau: ArrayLike | wp.array[Any] | torch.Tensor) -> wp.array[Any]:
        torch_module = sys.modules.get("torch")
        if torch_module is not None and isinstance(tau, torch_module.Tensor):
            tensor = cast("torch.Tensor", tau).detach()
            if wp.device_from_torch(tensor.device) != self.device:
                tau = tensor.cpu().numpy()  # host data like any other
            else:
                # A float32 contiguous tensor is shared as it is; others are converted once.
                shared = tensor.to(torch_module.float32).contiguous()
                tau = cast("wp.array[Any]", wp.from_torch(shared))
        if isinstance(tau, wp.array):
            array: wp.array[Any] = tau
            self.check_device_rows("tau", array)
            return array
        host = np.asarray(tau, dtype=float)
        if host.shape != self._shape:
            raise DimensionMismatch("tau", self._shape, host.shape)
        self._tau.assign(host.astype(np.float32))
        return self._tau

    def _advance(self, substeps: int) -> None:
        """``substeps`` MuJoCo Warp steps; on CUDA replayed from a graph captured once."""
        if not self.device.is_cuda:
            for _ in range(substeps):
                mjw.step(self._model, self._data)
            return
        graph = self._graphs.get(substeps)
        if graph is None:
            mjw.step(self._model, self._data)  # compiles the kernels outside the capture
            for _ in range(substeps - 1):
                mjw.step(self._model, self._data)
            with wp.ScopedCapture() as capture:
                for _ in range(substeps):
                    mjw.step(self._model, self._data)
            self._graphs[substeps] = graph = capture.graph
            # The capture recorded without running: the warm-up already made this tick's steps.
            return
        wp.capture_launch(graph)

    def _reading(self) -> DeviceReading:
        d = self._data
        return DeviceReading(
            t=wp.clone(d.time),
            q=wp.clone(d.qpos),
            v=wp.clone(d.qvel),
            tau_applied=wp.clone(self._tau_applied),
            diverged=wp.clone(self._diverged),
        )

    def _rows_of(self, name: str, value: ArrayLike, k: int) -> FloatArray:
        return world_rows(name, value, k, self._dof)

    def __repr__(self) -> str:
        return (
            f"BatchedWarpPlant({self.name!r}, worlds={self._num_worlds}, dof={self._dof}, "
            f"device={self.device.alias!r}, timestep={self.timestep})"
        )
