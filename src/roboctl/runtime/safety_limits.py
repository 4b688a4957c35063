"""SafetyLimits: the bounds and timeouts the safety layer enforces, per joint."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roboctl._validation import ArrayLike, positive_period
from roboctl.controllers.gains import gain_inertia
from roboctl.controllers.sampling import joint_caps
from roboctl.errors import DimensionMismatch
from roboctl.models.robot_model import RobotModel
from roboctl.plants.force_sensor import RATED_FORCE, RATED_MOMENT, ForceTorqueSensor
from roboctl.types import FloatArray

#: Wall torque [N·m] at the hard limit for joints whose torque is unlimited.
_FALLBACK_WALL_TORQUE = 100.0
#: Width [rad] of the repulsive band inside each position limit where the file gives none.
_DEFAULT_MARGIN = 0.05
#: Hold damping [N·m·s/rad] for joints without published torque or velocity limits.
_FALLBACK_DAMPING = 1.0
#: Hold damping as a fraction of ``torque_max / velocity_max``: a joint at its top speed is
#: braked by a fifth of its torque, so the hold decelerates without saturating.
_DAMPING_FRACTION = 0.2

_VECTORS = (
    "torque_max",
    "torque_rate_max",
    "position_min",
    "position_max",
    "position_margin",
    "position_stiffness",
    "velocity_max",
    "hold_damping",
)


@dataclass(frozen=True, kw_only=True)
class SafetyLimits:
    """Bounds the safety layer enforces; build one with :meth:`from_model`.

    Joint positions: between a hard limit and ``position_margin`` inside it lies a band where
    a virtual wall pushes the joint back (``τ_wall = k·penetration``, plus ``hold_damping``
    on outward velocity), added to the command before saturation; reaching the hard limit
    trips. ``inf`` disables a bound (``torque_rate_max = inf``: no rate limiting).

    Attributes:
        torque_max: Saturation |τ| [N·m], (n,).
        torque_rate_max: |dτ/dt| [N·m/s], (n,); per tick ``torque_rate_max · control_period``.
        position_min: Hard lower position limits [rad], (n,): reaching one trips.
        position_max: Hard upper position limits [rad], (n,).
        position_margin: Width of the repulsive band inside each hard limit [rad], (n,).
        position_stiffness: Wall stiffness in the band [N·m/rad], (n,).
        velocity_max: |q̇| beyond which the layer trips [rad/s], (n,).
        hold_damping: ``D`` of the safe hold ``τ = g(q) − D q̇`` [N·m·s/rad], (n,).
        force_max: Bound on the measured tool force's norm [N] (wrench linear part); the
            default wrist sensor's rated range (``inf``: off).
        moment_max: Bound on the measured tool moment's norm [N·m] (wrench angular part);
            the default sensor's rated range.
        stale_sensor_ticks: Ticks without a new reading (same or older timestamp) that trip
            the sensor watchdog.
        hold_ticks: Ticks spent in the safe hold before stopping (brakes engaged).
        blind_hold_ticks: Most ticks of safe hold without a trustworthy reading (frozen or
            non-finite sensors: the hold dead-reckons, open loop) before stopping.
        brake_speed: Predicted joint speed [rad/s] below which a blind hold stops at once
            (the brakes take the rest).
        compute_deadline: Wall time [s] the wrapped controller's ``compute`` may take;
            ``inf`` (default) does not time it.
        overrun_ticks: Consecutive overruns of ``compute_deadline`` that trip.
    """

    torque_max: FloatArray
    torque_rate_max: FloatArray
    position_min: FloatArray
    position_max: FloatArray
    position_margin: FloatArray
    position_stiffness: FloatArray
    velocity_max: FloatArray
    hold_damping: FloatArray
    force_max: float = RATED_FORCE
    moment_max: float = RATED_MOMENT
    stale_sensor_ticks: int = 5
    hold_ticks: int = 1000
    blind_hold_ticks: int = 300
    brake_speed: float = 0.05
    compute_deadline: float = math.inf
    overrun_ticks: int = 3

    def __post_init__(self) -> None:
        n = np.size(self.torque_max)
        for name in _VECTORS:
            value = np.array(getattr(self, name), dtype=float).reshape(-1)
            if value.shape == (1,):
                value = np.full(n, value[0])
            if value.shape != (n,):
                raise DimensionMismatch(f"safety limit {name}", (n,), value.shape)
            if np.isnan(value).any():
                raise ValueError(f"safety limit {name} contains NaN: {value.tolist()}")
            lower = name in ("position_min", "position_max")
            if not lower and (value < 0).any():
                raise ValueError(f"safety limit {name} must be non-negative, got {value.tolist()}")
            value.flags.writeable = False
            object.__setattr__(self, name, value)
        for name in ("torque_max", "torque_rate_max", "velocity_max"):
            if (getattr(self, name) == 0).any():
                raise ValueError(f"safety limit {name} must be positive; use inf to disable it")
        if not (self.position_max - self.position_min > 2 * self.position_margin).all():
            raise ValueError(
                "position_margin must leave room between the limits: need position_max − "
                f"position_min > 2·margin, got range {(self.position_max - self.position_min)}"
                f" and margin {self.position_margin.tolist()}"
            )
        for name in ("force_max", "moment_max", "compute_deadline", "brake_speed"):
            bound = float(getattr(self, name))
            if not bound > 0:
                raise ValueError(f"safety limit {name} must be positive (inf: off), got {bound}")
            object.__setattr__(self, name, bound)
        for name in ("stale_sensor_ticks", "hold_ticks", "blind_hold_ticks", "overrun_ticks"):
            count = getattr(self, name)
            if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
                raise ValueError(f"safety limit {name} must be a positive integer, got {count!r}")
            object.__setattr__(self, name, int(count))

    @property
    def dof(self) -> int:
        """Number of joints."""
        return int(self.torque_max.size)

    @classmethod
    def from_model(
        cls,
        model: RobotModel,
        *,
        position_margin: ArrayLike | None = None,
        force_sensor: ForceTorqueSensor | None = None,
        force_max: float | None = None,
        moment_max: float | None = None,
        stale_sensor_ticks: int = 5,
        hold_ticks: int = 1000,
        blind_hold_ticks: int = 300,
        brake_speed: float = 0.05,
        compute_deadline: float = math.inf,
        overrun_ticks: int = 3,
        control_period: float = 1e-3,
    ) -> SafetyLimits:
        """The model's published limits (``model.limits``), with derived defaults.

        Torque, torque rate (Franka's 1000 N·m/s on the Panda), position and velocity limits
        are the model's. The wall stiffness makes the wall ask for the joint's full torque at
        the hard limit (``torque_max / margin``; 100 N·m where the torque is unlimited); the
        hold damping is ``0.2 · torque_max / velocity_max`` (1 N·m·s/rad where either is
        unpublished). Both are capped by what the loop sampled at ``control_period`` can hold
        on this arm (:func:`~roboctl.controllers.sampling.joint_caps`): on a light wrist the
        torque-based values would shake the arm apart. The tool wrench bounds are the
        force sensor's rated range: an F/T reading beyond it is an overload (a collision, a
        spike), never a contact to regulate.

        Args:
            model: The robot.
            position_margin: Repulsive band inside each position limit [rad]; by default the
                band up to the model's soft limits (a URDF's ``<safety_controller>``) where it
                has them, else 0.05 rad.
            force_sensor: The wrist sensor whose rated range bounds the tool wrench; the
                default sensor's (:data:`~roboctl.plants.force_sensor.RATED_FORCE`, ``…MOMENT``)
                when ``None``.
            force_max: Tool force bound [N]; the sensor's ``rated_force`` by default.
            moment_max: Tool moment bound [N·m]; the sensor's ``rated_moment`` by default.
            stale_sensor_ticks: Ticks without a new reading that trip.
            hold_ticks: Ticks of safe hold before stopping.
            blind_hold_ticks: Most ticks of blind (dead-reckoned) hold before stopping.
            brake_speed: Predicted speed [rad/s] below which a blind hold stops.
            compute_deadline: Compute-time budget of the wrapped controller [s].
            overrun_ticks: Consecutive overruns that trip.
            control_period: Period [s] the safety layer runs at, which bounds how stiff the
                wall and the hold may be.
        """
        period = positive_period(control_period)
        limits = model.limits
        n = model.dof
        if position_margin is None:
            margin = np.full(n, _DEFAULT_MARGIN)
            if limits.soft_position_min is not None and limits.soft_position_max is not None:
                # One band per joint: the narrower of the two the file gives.
                soft = np.minimum(
                    limits.soft_position_min - limits.position_min,
                    limits.position_max - limits.soft_position_max,
                )
                # A joint without a soft limit has it at the hard one: the default band.
                margin = np.where(np.isfinite(soft) & (soft > 0), soft, margin)
        else:
            margin = np.broadcast_to(np.asarray(position_margin, dtype=float), (n,)).copy()
        finite_torque = np.isfinite(limits.torque_max)
        wall_torque = np.where(finite_torque, limits.torque_max, _FALLBACK_WALL_TORQUE)
        bounded = np.isfinite(limits.position_min) & np.isfinite(limits.position_max)
        stiffness = np.zeros(n)
        with np.errstate(divide="ignore"):
            stiffness[bounded] = wall_torque[bounded] / margin[bounded]
        stiffness[~np.isfinite(stiffness)] = 0.0  # a zero margin: trip only, no wall
        with np.errstate(invalid="ignore"):  # inf / inf where neither is published
            ratio = limits.torque_max / limits.velocity_max
        damping = np.where(np.isfinite(ratio), _DAMPING_FRACTION * ratio, _FALLBACK_DAMPING)
        caps = joint_caps(gain_inertia(model), period)
        stiffness = np.minimum(stiffness, caps.stiffness)
        damping = np.minimum(damping, caps.damping)
        rated_force = RATED_FORCE if force_sensor is None else force_sensor.rated_force
        rated_moment = RATED_MOMENT if force_sensor is None else force_sensor.rated_moment
        return cls(
            torque_max=limits.torque_max,
            torque_rate_max=limits.torque_rate_max,
            position_min=limits.position_min,
            position_max=limits.position_max,
            position_margin=np.where(bounded, margin, 0.0),
            position_stiffness=stiffness,
            velocity_max=limits.velocity_max,
            hold_damping=damping,
            force_max=rated_force if force_max is None else force_max,
            moment_max=rated_moment if moment_max is None else moment_max,
            stale_sensor_ticks=stale_sensor_ticks,
            hold_ticks=hold_ticks,
            blind_hold_ticks=blind_hold_ticks,
            brake_speed=brake_speed,
            compute_deadline=compute_deadline,
            overrun_ticks=overrun_ticks,
        )
