"""RigidBodyPlant: the exact rigid-body model integrated from Pinocchio's ABA."""

from __future__ import annotations

import enum
import math

import numpy as np
import pinocchio as pin

from roboctl._validation import ArrayLike, as_vector
from roboctl.capability import Capability
from roboctl.errors import SimulationDiverged
from roboctl.models.friction import JointFriction
from roboctl.models.robot_model import RobotModel
from roboctl.plants.plant import MAX_PLAUSIBLE_SPEED
from roboctl.plants.sensors import JointSensors
from roboctl.types import FloatArray, RobotState, SensorReading


class RigidBodyIntegrator(enum.Enum):
    """How :class:`RigidBodyPlant` integrates ``q̈ = ABA(q, q̇, τ)``."""

    RK4 = "rk4"
    """Classical fourth-order Runge–Kutta: accurate, for closed-form comparisons."""
    SEMI_IMPLICIT_EULER = "semi_implicit_euler"
    """Symplectic Euler (``v`` first, then ``q`` with the new ``v``): bounded energy error."""


class RigidBodyPlant:
    """The exact rigid-body dynamics of a :class:`RobotModel`: no contact, no joint stops.

    The plant to test a control law against the claim theory makes for it: on this plant, the
    controller's model is exact unless a perturbed copy is given to one side.

    Brakes (:class:`~roboctl.plants.plant.Brakes`) are ideal: engaged, every joint stops
    where it is (``q̇ = 0``, ``q`` held) whatever the torque; ``reset`` releases them.

    Args:
        model: The dynamics to simulate (use :meth:`RobotModel.perturbed` for model error).
        timestep: Integration step [s].
        integrator: RK4 (default) or semi-implicit Euler.
        friction: Joint friction law applied as ``-τ_f(q̇)``; ``None`` for none.
        sensors: Joint sensor model (ideal by default).
        apply_torque_limits: Clip torques to ``model.limits.torque_max``.
    """

    def __init__(
        self,
        model: RobotModel,
        *,
        timestep: float = 1e-3,
        integrator: RigidBodyIntegrator = RigidBodyIntegrator.RK4,
        friction: JointFriction | None = None,
        sensors: JointSensors | None = None,
        apply_torque_limits: bool = True,
    ) -> None:
        if not (np.isfinite(timestep) and timestep > 0):
            raise ValueError(f"timestep must be a positive number of seconds, got {timestep}")
        if friction is not None and friction.dof != model.dof:
            raise ValueError(
                f"friction law is for {friction.dof} joints, the robot has {model.dof}"
            )
        self._model = model.pinocchio_model
        self._data = self._model.createData()
        self._dof = model.dof
        self.name = model.name
        self._timestep = float(timestep)
        self.integrator = integrator
        self.friction = friction
        self.sensors = sensors or JointSensors()
        self._rng = self.sensors.generator()
        limit = model.limits.torque_max
        self.torque_max: FloatArray = limit if apply_torque_limits else np.full(self._dof, np.inf)
        self._t = 0.0
        self._steps = 0
        self._q = model.home.copy()
        self._v = np.zeros(self._dof)
        self._tau_applied = np.zeros(self._dof)
        self._brakes_engaged = False

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self._dof

    @property
    def timestep(self) -> float:
        """Integration step [s]."""
        return self._timestep

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self._t

    @property
    def provides(self) -> Capability:
        """``NONE``: the rigid-body plant has no contact and no force sensor."""
        return Capability.NONE

    def reset(self, q: ArrayLike, v: ArrayLike | None = None) -> SensorReading:
        """Reset to ``(q [rad], v [rad/s])`` at time 0 and re-seed the sensor noise."""
        self._q = as_vector("q", q, self._dof).copy()
        self._v = np.zeros(self._dof) if v is None else as_vector("v", v, self._dof).copy()
        self._t = 0.0
        self._steps = 0
        self._rng = self.sensors.generator()
        self._tau_applied = np.zeros(self._dof)
        self._brakes_engaged = False
        return self._read()

    @property
    def brakes_engaged(self) -> bool:
        """Whether the brakes lock the joints."""
        return self._brakes_engaged

    def engage_brakes(self) -> None:
        """Lock every joint where it is (an ideal brake: the motion stops at once)."""
        self._brakes_engaged = True
        self._v = np.zeros(self._dof)

    def release_brakes(self) -> None:
        """Unlock the joints."""
        self._brakes_engaged = False

    def step(self, tau: ArrayLike, substeps: int = 1) -> SensorReading:
        """Hold joint torques ``tau`` [N·m] (clipped to the limits) for ``substeps`` steps."""
        tau = as_vector("tau", tau, self._dof)
        tau = np.minimum(np.maximum(tau, -self.torque_max), self.torque_max)
        if self._brakes_engaged:  # locked: time passes, nothing moves
            self._steps += substeps
            self._t = self._steps * self._timestep
            self._tau_applied = tau
            return self._read()
        q, v = self._q, self._v
        for _ in range(substeps):
            if self.integrator is RigidBodyIntegrator.RK4:
                q, v = self._rk4(q, v, tau)
            else:
                v = v + self._timestep * self._acceleration(q, v, tau)
                q = q + self._timestep * v
            if not _plausible(v):
                raise SimulationDiverged(
                    "non-finite or runaway velocity", self._t, self._q, self._v
                )
            self._q, self._v = q, v
            self._steps += 1
            # Time from the step count: no drift from summing timesteps.
            self._t = self._steps * self._timestep
        self._tau_applied = tau
        return self._read()

    def tool_wrench(self) -> FloatArray:
        """Zero: nothing touches the rigid-body plant."""
        return np.zeros(6)

    def ground_truth(self) -> RobotState:
        """Exact state (tests and metrics only)."""
        # Each step makes new arrays, so handing these out is safe.
        return RobotState(t=self._t, q=self._q, v=self._v)

    @property
    def readings_are_exact(self) -> bool:
        """Whether the joint sensors are ideal (then a reading is the exact state)."""
        return self.sensors.is_ideal

    def _acceleration(self, q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
        if self.friction is not None:
            tau = tau - self.friction.torque(v)
        return np.array(pin.aba(self._model, self._data, q, v, tau))

    def _rk4(self, q: FloatArray, v: FloatArray, tau: FloatArray) -> tuple[FloatArray, FloatArray]:
        h = self._timestep
        a1 = self._acceleration(q, v, tau)
        v2 = v + 0.5 * h * a1
        a2 = self._acceleration(q + 0.5 * h * v, v2, tau)
        v3 = v + 0.5 * h * a2
        a3 = self._acceleration(q + 0.5 * h * v2, v3, tau)
        v4 = v + h * a3
        a4 = self._acceleration(q + h * v3, v4, tau)
        q_next = q + (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v_next = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        return q_next, v_next

    def _read(self) -> SensorReading:
        if self.sensors.is_ideal:
            q, v = self._q, self._v
        else:
            q, v = self.sensors.measure(self._q, self._v, self._rng)
        # Positional: a NamedTuple built from keywords costs twice as much.
        return SensorReading(self._t, q, v, self._tau_applied)

    def __repr__(self) -> str:
        return f"RigidBodyPlant({self.name!r}, dof={self._dof}, timestep={self._timestep})"


def _plausible(v: FloatArray) -> bool:
    """Whether every joint speed is below :data:`MAX_PLAUSIBLE_SPEED` (False for NaN), on the
    Python floats: less than half the cost of ``np.abs(v).max()`` on a 7-vector. The sum is NaN
    or inf whenever an entry is (or when entries are far beyond the bound anyway)."""
    values = v.tolist()
    return (
        math.isfinite(sum(values))
        and min(values) > -MAX_PLAUSIBLE_SPEED
        and max(values) < MAX_PLAUSIBLE_SPEED
    )
