"""MujocoPlant: the robot simulated by MuJoCo, driven by joint torques."""

from __future__ import annotations

import enum
from collections.abc import Callable, Sequence
from typing import cast

import mujoco
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from roboctl._numba import kernel
from roboctl._validation import ArrayLike, as_vector
from roboctl.capability import Capability
from roboctl.errors import NonFiniteValue, RobotDescriptionError, SimulationDiverged
from roboctl.models.description import RobotDescription
from roboctl.models.friction import JointFriction, ViscousCoulombFriction
from roboctl.models.robot_model import Payload
from roboctl.plants.contact import ContactSurface
from roboctl.plants.force_sensor import ForceTorqueSensor
from roboctl.plants.mujoco_model import CollisionGeometry, mujoco_model
from roboctl.plants.plant import MAX_PLAUSIBLE_SPEED
from roboctl.plants.sensors import JointSensors
from roboctl.types import FloatArray, RobotState, SensorReading

IntArray = NDArray[np.int32]

#: Bound once: a module attribute lookup per step shows at 10 kHz.
_mj_step = mujoco.mj_step
_ndarray = np.ndarray
_float64 = np.dtype(np.float64)
#: Index of MuJoCo's bad-acceleration counter in ``MjData.warning.number``.
_BAD_QACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
#: ``tuple.__new__`` of the reading: the named tuple's generated ``__new__`` is a Python
#: function around it that costs as much again, and a plant builds a reading every step.
_new_reading = cast(Callable[[type, tuple[object, ...]], SensorReading], tuple.__new__)


@kernel
def _torque_into(tau: FloatArray, limits: FloatArray, out: FloatArray, warnings: IntArray) -> int:
    """``out = min(max(tau, limits[0]), limits[1])`` (the clip ufunc's arithmetic) and
    MuJoCo's count of bad accelerations so far (``warnings[_BAD_QACC]``, ≥ 0); -1, with
    nothing written, if an entry of ``tau`` is NaN or infinite: a non-finite torque never
    reaches MuJoCo, and a huge-but-finite one is clipped. One compiled call for what took a
    Python sum, the clip ufunc and a read through the bindings."""
    n = tau.shape[0]
    for i in range(n):
        if not np.isfinite(tau[i]):
            return -1
    for i in range(n):
        out[i] = min(max(tau[i], limits[0, i]), limits[1, i])
    return int(warnings[_BAD_QACC])


@kernel
def _step_fault(qvel: FloatArray, warnings: IntArray, bad_qacc_before: int) -> int:
    """After a step: 1 if MuJoCo counted a bad acceleration since ``bad_qacc_before`` (it
    then resets the data), 2 if ``‖q̇‖`` is not below MAX_PLAUSIBLE_SPEED [rad/s] (a NaN
    fails the comparison too), 0 if the step is sound."""
    if warnings[_BAD_QACC] != bad_qacc_before:
        return 1
    total = 0.0
    for i in range(qvel.shape[0]):
        total += qvel[i] * qvel[i]
    if not np.sqrt(total) < MAX_PLAUSIBLE_SPEED:
        return 2
    return 0


class MujocoIntegrator(enum.Enum):
    """MuJoCo's integrators (``mjtIntegrator``)."""

    EULER = mujoco.mjtIntegrator.mjINT_EULER
    RK4 = mujoco.mjtIntegrator.mjINT_RK4
    IMPLICIT = mujoco.mjtIntegrator.mjINT_IMPLICIT
    IMPLICITFAST = mujoco.mjtIntegrator.mjINT_IMPLICITFAST


class MujocoPlant:
    """A MuJoCo simulation of the robot in a description file, actuated by joint torques.

    Torques go straight to the joints (``qfrc_applied``); any actuators in the file are
    disabled, so no position servo hides in the loop. Commands are clipped to the robot's
    torque limits, and the clipped torque is reported in each reading.

    Friction: a :class:`ViscousCoulombFriction` is handed to MuJoCo's joint damping (implicit
    in the ``IMPLICIT*`` integrators) and frictionloss (a proper stick-slip constraint); any
    other law (e.g. Gaz's sigmoid for the Panda) is applied as ``-τ_f(q̇)`` at every plant step.

    Brakes (:class:`~roboctl.plants.plant.Brakes`): engaged, each joint is locked where it is
    by MuJoCo's joint-limit constraint with both limits at the current position — a stiff,
    damped lock the constraint solver holds without creep (the Panda leaning forward with zero
    torque sags 0.7 mrad and then stays put; a brake modelled as frictionloss at the rated
    torque creeps 0.03 rad/s). Released (and at every ``reset``) the file's limits return.

    Args:
        description: The robot (the same description the controller's model is built from).
        timestep: Plant integration step [s].
        friction: Friction law of the simulated joints; ``None`` for frictionless joints.
        sensors: Joint sensor model (ideal by default).
        integrator: MuJoCo integrator; the file's choice when ``None``.
        apply_torque_limits: Clip torques to ``description.limits.torque_max``.
        mass_scale: Factor on every body's mass and rotational inertia (model error the
            controller does not know about); centres of mass stay put.
        payload: A load fixed to the tool frame, also unknown to the controller.
        environment: Surfaces the tool can touch (see ``roboctl.plants.contact``).
        tool_radius: Radius [m] of the spherical tool tip that touches them.
        force_sensor: A wrist F/T sensor; readings then carry the tool wrench.
        collision: Collision geometry of a plant generated from a URDF (MJCF files keep
            their own geoms).
    """

    def __init__(
        self,
        description: RobotDescription,
        *,
        timestep: float = 1e-3,
        friction: JointFriction | None = None,
        sensors: JointSensors | None = None,
        integrator: MujocoIntegrator | None = None,
        apply_torque_limits: bool = True,
        mass_scale: float = 1.0,
        payload: Payload | None = None,
        environment: Sequence[ContactSurface] = (),
        tool_radius: float = 0.0,
        force_sensor: ForceTorqueSensor | None = None,
        collision: CollisionGeometry = CollisionGeometry.NONE,
    ) -> None:
        if not (np.isfinite(timestep) and timestep > 0):
            raise ValueError(f"timestep must be a positive number of seconds, got {timestep}")
        self._model = mujoco_model(description, collision)
        m = self._model
        _check_joints(description, m)
        m.opt.timestep = timestep
        _scale_masses(m, mass_scale)
        if payload is not None:
            _attach_payload(m, description.tool_frame, payload)
        if integrator is not None:
            m.opt.integrator = integrator.value
        # Direct torque actuation: actuators in the file (often position servos) are off.
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_ACTUATION
        self._data = mujoco.MjData(m)
        # Derived constants (subtree masses, solver weights) must follow the edited inertias.
        mujoco.mj_setConst(m, self._data)
        self._dof = int(m.nv)
        self.name = description.name
        limits = description.limits
        if limits is not None and limits.dof != self._dof:
            raise RobotDescriptionError(
                f"{description.name!r}: limits are for {limits.dof} joints, MuJoCo sees {m.nv}"
            )
        torque_max = np.full(self._dof, np.inf) if limits is None else limits.torque_max
        self.torque_max: FloatArray = (
            torque_max if apply_torque_limits else np.full(self._dof, np.inf)
        )
        # Lower and upper torque limits [N·m] in one array: one kernel argument fewer a step.
        self._limits: FloatArray = np.stack([-self.torque_max, self.torque_max])
        self.torque_max = self._limits[1]
        self._shape = (self._dof,)
        self._explicit_friction: JointFriction | None = None
        # The file's joint damping and friction are the description's friction law: the plant
        # simulates exactly the law it is given (none: frictionless joints).
        m.dof_damping[:] = 0.0
        m.dof_frictionloss[:] = 0.0
        if friction is not None:
            if friction.dof != self._dof:
                raise ValueError(
                    f"friction law is for {friction.dof} joints, the robot has {self._dof}"
                )
            if isinstance(friction, ViscousCoulombFriction):
                m.dof_damping[:] = friction.viscous
                m.dof_frictionloss[:] = friction.coulomb
            else:
                self._explicit_friction = friction
        self.sensors = sensors or JointSensors()
        self._ideal_sensors = self.sensors.is_ideal
        self._rng = self.sensors.generator()
        self._tau_applied = np.zeros(self._dof)
        # Views into MjData (they stay valid across mj_resetData); attribute lookups through
        # the bindings cost more than the arithmetic on a 7-vector.
        d = self._data
        self._qpos, self._qvel, self._qfrc_applied = d.qpos, d.qvel, d.qfrc_applied
        self._warnings: IntArray = d.warning.number  # a view, like qpos
        # What every step uses, in one attribute (seven lookups cost a third of a µs).
        self._hot = (m, d, self._qpos, self._qvel, self._qfrc_applied, self._limits, self._warnings)
        self._q = self._qpos.copy()
        self._v = self._qvel.copy()
        self._t = float(d.time)  # of the latest reading (and of _q, _v)
        self._wrench: FloatArray | None = None
        self._tool_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, description.tool_frame)
        self.environment: tuple[ContactSurface, ...] = tuple(environment)
        if not (np.isfinite(tool_radius) and tool_radius >= 0):
            raise ValueError(f"tool_radius must be non-negative [m], got {tool_radius}")
        self.tool_radius = float(tool_radius)
        if (self.environment or force_sensor is not None) and self._tool_site < 0:
            raise RobotDescriptionError(
                f"{description.name!r} has no <site name={description.tool_frame!r}>; contact "
                "and force sensing act at the tool site, so add one to the MJCF file"
            )
        self.force_sensor = force_sensor
        self._ft_rng = None if force_sensor is None else force_sensor.generator()
        self._plain_sensors = self._ideal_sensors and force_sensor is None
        self._tool_wrench = np.zeros(6)
        self._jacp = np.zeros((3, m.nv))
        self._jacr = np.zeros((3, m.nv))
        # The file's limits, restored when the brakes (which borrow the limit constraint) let go.
        self._free_range = m.jnt_range.copy()
        self._free_limited = m.jnt_limited.copy()
        self._joint_qpos = np.array(m.jnt_qposadr)
        self._brakes_engaged = False
        # The kernels' first call in a process loads their machine code (most of a second):
        # paid here, not by the first step of a run that may be paced by the wall clock.
        _torque_into(np.zeros(self._dof), self._limits, np.empty(self._dof), self._warnings)
        _step_fault(self._qvel, self._warnings, 0)
        if self._explicit_friction is not None:  # a friction law's kernel, on what steps pass
            self._explicit_friction.torque(self._qvel)

    # ------------------------------------------------------------------------- protocol

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self._dof

    @property
    def timestep(self) -> float:
        """Integration step [s]."""
        return float(self._model.opt.timestep)

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self._data.time)

    def reset(self, q: ArrayLike, v: ArrayLike | None = None) -> SensorReading:
        """Reset to ``(q [rad], v [rad/s])`` at time 0 and re-seed the sensor noise."""
        q = as_vector("q", q, self._dof)
        v = np.zeros(self._dof) if v is None else as_vector("v", v, self._dof)
        self.release_brakes()
        mujoco.mj_resetData(self._model, self._data)
        self._data.qpos[:] = q
        self._data.qvel[:] = v
        mujoco.mj_forward(self._model, self._data)
        self._rng = self.sensors.generator()
        if self.force_sensor is not None:
            self._ft_rng = self.force_sensor.generator()
        self._tau_applied = np.zeros(self._dof)
        self._tool_wrench = np.zeros(6)
        if self.environment or self._wrench is not None:
            self._interaction_wrench()  # a reset inside a surface already reads its force
        return self._read()

    def step(self, tau: ArrayLike, substeps: int = 1) -> SensorReading:
        """Hold joint torques ``tau`` [N·m] (clipped to the limits) for ``substeps`` steps."""
        if type(tau) is not _ndarray or tau.dtype is not _float64 or tau.shape != self._shape:
            tau = as_vector("tau", tau, self._dof, finite=False)  # finiteness: just below
        m, d, qpos, qvel, qfrc_applied, limits, warnings = self._hot
        if self._explicit_friction is None and self._wrench is None and not self.environment:
            # Clipped straight into MuJoCo's input; the reading gets its own copy.
            bad_qacc_before = _torque_into(tau, limits, qfrc_applied, warnings)
            if bad_qacc_before < 0:
                raise NonFiniteValue("tau", tau)
            applied = qfrc_applied.copy()
            _mj_step(m, d, substeps)
        else:
            applied = np.empty(self._dof)
            bad_qacc_before = _torque_into(tau, limits, applied, warnings)
            if bad_qacc_before < 0:
                raise NonFiniteValue("tau", tau)
            interacting = self._wrench is not None or bool(self.environment)
            for _ in range(substeps):
                if self._explicit_friction is None:
                    qfrc_applied[:] = applied
                else:
                    qfrc_applied[:] = applied - self._explicit_friction.torque(qvel)
                if interacting:
                    self._apply_tool_wrench(self._interaction_wrench())
                _mj_step(m, d)
        self._tau_applied = applied
        fault = _step_fault(qvel, warnings, bad_qacc_before)
        if fault == 1:
            # MuJoCo has already reset the data; report the state before the failed step.
            raise SimulationDiverged("MuJoCo bad qacc", d.time, self._q, self._v)
        if fault:
            raise SimulationDiverged("non-finite or runaway velocity", d.time, qpos, qvel)
        if not self._plain_sensors:
            return self._read()
        # _read without its branches (ideal joint sensors, no F/T sensor): every step.
        q = self._q = qpos.copy()
        v = self._v = qvel.copy()
        t = self._t = d.time  # a Python float
        return _new_reading(SensorReading, (t, q, v, applied, None))

    @property
    def brakes_engaged(self) -> bool:
        """Whether the brakes lock the joints."""
        return self._brakes_engaged

    def engage_brakes(self) -> None:
        """Lock every joint at its current position (a joint still moving is stopped by the
        lock's constraint force within its ~20 ms time constant)."""
        m = self._model
        q = self._qpos[self._joint_qpos]
        m.jnt_range[:, 0] = q
        m.jnt_range[:, 1] = q
        m.jnt_limited[:] = 1
        self._brakes_engaged = True

    def release_brakes(self) -> None:
        """Unlock the joints: the file's position limits again."""
        if not self._brakes_engaged:
            return
        m = self._model
        m.jnt_range[:] = self._free_range
        m.jnt_limited[:] = self._free_limited
        self._brakes_engaged = False

    def set_external_wrench(self, wrench: ArrayLike | None) -> None:
        """Apply a constant wrench to the tool from now on (``None`` removes it).

        Args:
            wrench: Force [N] and torque [N·m] on the robot, world axes, linear first, the
                torque taken about the tool frame's origin.
        """
        if wrench is None:
            self._wrench = None
            if not self.environment:
                self._clear_interaction()
            return
        if self._tool_site < 0:
            raise RobotDescriptionError(
                f"{self.name!r} has no site for its tool frame; add a <site> to the MJCF file "
                "to apply a tool wrench"
            )
        self._wrench = as_vector("wrench", wrench, 6).copy()

    def set_environment(self, surfaces: Sequence[ContactSurface]) -> None:
        """Replace the surfaces the tool can touch (e.g. take the table away mid-run)."""
        self.environment = tuple(surfaces)
        if not self.environment and self._wrench is None:
            self._clear_interaction()

    def _clear_interaction(self) -> None:
        # xfrc_applied persists in MjData between steps: zero it when nothing acts any more.
        self._data.xfrc_applied[:] = 0.0
        self._tool_wrench = np.zeros(6)

    @property
    def provides(self) -> Capability:
        """``FT_SENSOR`` when a force sensor is fitted (readings carry the tool wrench)."""
        return Capability.FT_SENSOR if self.force_sensor is not None else Capability.NONE

    def tool_wrench(self) -> FloatArray:
        """True wrench [N, N·m] on the tool over the last step (contact plus any external
        wrench), world axes, linear first, torque about the tool origin (tests and metrics)."""
        # Each step builds a new array (never written to afterwards): no copy needed.
        return self._tool_wrench

    def _interaction_wrench(self) -> FloatArray:
        """Contact plus external wrench at the tool, from the current (not last step's) state."""
        wrench = np.zeros(6) if self._wrench is None else self._wrench.copy()
        if self.environment:
            m, d, site = self._model, self._data, self._tool_site
            # mj_step's data hold the kinematics of the previous state; contact needs now.
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_jacSite(m, d, self._jacp, self._jacr, site)
            position = np.array(d.site_xpos[site])
            velocity = self._jacp @ d.qvel
            for surface in self.environment:
                lever = -self.tool_radius * surface.normal
                force = surface.force(position + lever, velocity)
                if force.any():
                    wrench[:3] += force
                    wrench[3:] += np.cross(lever, force)
        self._tool_wrench = wrench
        return wrench

    def _apply_tool_wrench(self, wrench: FloatArray) -> None:
        # MuJoCo applies xfrc_applied at the body's centre of mass: shift the torque there.
        d = self._data
        body = self._model.site_bodyid[self._tool_site]
        lever = d.site_xpos[self._tool_site] - d.xipos[body]
        d.xfrc_applied[body, :3] = wrench[:3]
        d.xfrc_applied[body, 3:] = wrench[3:] + np.cross(lever, wrench[:3])

    def ground_truth(self) -> RobotState:
        """Exact simulated state (tests and metrics only)."""
        return RobotState(self._t, self._q, self._v)

    @property
    def readings_are_exact(self) -> bool:
        """Whether the joint sensors are ideal (then a reading is the exact state)."""
        return self._ideal_sensors

    # ----------------------------------------------------------------- for cross-checks

    def mass_matrix(self) -> FloatArray:
        """MuJoCo's joint-space inertia at the current state [kg·m²], armature included."""
        M = np.zeros((self._dof, self._dof))
        mujoco.mj_fullM(self._model, self._data, M)
        return M

    def bias_forces(self) -> FloatArray:
        """MuJoCo's ``C(q, v) v + g(q)`` at the current state [N·m]."""
        return np.array(self._data.qfrc_bias)

    def set_state(self, q: ArrayLike, v: ArrayLike) -> None:
        """Set ``(q, v)`` without advancing time and recompute derived quantities."""
        self._data.qpos[:] = as_vector("q", q, self._dof)
        self._data.qvel[:] = as_vector("v", v, self._dof)
        mujoco.mj_forward(self._model, self._data)
        self._q, self._v = self._data.qpos.copy(), self._data.qvel.copy()

    @property
    def mj_model(self) -> mujoco.MjModel:
        """The compiled MjModel with this plant's perturbations (masses, payload, friction,
        timestep, actuation off): what ``roboctl.batch`` steps many of. Never for controllers."""
        return self._model

    # -------------------------------------------------------------------------- internals

    def _read(self) -> SensorReading:
        # Fresh copies each step; the arrays handed out are never written to afterwards.
        q = self._q = self._qpos.copy()
        v = self._v = self._qvel.copy()
        if not self._ideal_sensors:
            q, v = self.sensors.measure(q, v, self._rng)
        wrench = None
        if self.force_sensor is not None and self._ft_rng is not None:
            wrench = self.force_sensor.measure(self._tool_wrench, self._ft_rng)
        t = self._t = self._data.time  # a Python float
        return _new_reading(SensorReading, (t, q, v, self._tau_applied, wrench))

    def __repr__(self) -> str:
        return f"MujocoPlant({self.name!r}, dof={self._dof}, timestep={self.timestep})"


def _check_joints(description: RobotDescription, m: mujoco.MjModel) -> None:
    """The plant's joints are the model's, in the same order (names are compared)."""
    model = description.pinocchio_model()
    plant_joints = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    one_dof = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    free = [name for j, name in enumerate(plant_joints) if int(m.jnt_type[j]) not in one_dof]
    if free:
        raise RobotDescriptionError(
            f"{description.source or description.name!r}: joint {free[0]!r} is a free or ball "
            "joint; roboctl plants are fixed-base arms with hinge or slide joints"
        )
    model_joints = list(model.names[1:])
    if plant_joints != model_joints:
        raise RobotDescriptionError(
            f"{description.source or description.name!r}: MuJoCo's joints {plant_joints} differ "
            f"from the model's {model_joints}; name every joint in the file"
        )


def _scale_masses(m: mujoco.MjModel, scale: float) -> None:
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"mass_scale must be a positive factor, got {scale}")
    m.body_mass[1:] *= scale
    m.body_inertia[1:] *= scale


def _attach_payload(m: mujoco.MjModel, tool_frame: str, payload: Payload) -> None:
    """Merge a rigid payload into the body carrying the tool frame (site or body name)."""
    if not payload.mass > 0:
        raise ValueError(f"payload mass must be positive [kg], got {payload.mass}")
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, tool_frame)
    if site >= 0:
        body = int(m.site_bodyid[site])
        placement = pin.SE3(_rotation(m.site_quat[site]), np.array(m.site_pos[site]))
    else:
        body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, tool_frame)
        body = body if body >= 0 else m.nbody - 1
        placement = pin.SE3.Identity()
    rotation = _rotation(m.body_iquat[body])
    own = pin.Inertia(
        float(m.body_mass[body]),
        np.array(m.body_ipos[body]),
        rotation @ np.diag(m.body_inertia[body]) @ rotation.T,
    )
    inertia = np.zeros((3, 3)) if payload.inertia is None else np.asarray(payload.inertia)
    load = pin.Inertia(float(payload.mass), as_vector("payload.com", payload.com, 3), inertia)
    total = own + placement.act(load)
    principal, axes = np.linalg.eigh(total.inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]  # a proper rotation for the principal frame
    quaternion = pin.Quaternion(axes).coeffs()  # (x, y, z, w)
    m.body_mass[body] = total.mass
    m.body_ipos[body] = total.lever
    m.body_inertia[body] = principal
    m.body_iquat[body] = [quaternion[3], quaternion[0], quaternion[1], quaternion[2]]


def _rotation(quaternion_wxyz: FloatArray) -> FloatArray:
    w, x, y, z = (float(c) for c in quaternion_wxyz)
    return np.array(pin.Quaternion(w, x, y, z).normalized().toRotationMatrix())
