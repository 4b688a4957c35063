"""Least-squares identification of the base inertial parameters (and friction) from run logs.

The inverse dynamics are linear in the inertial parameters, ``τ = Y(q, q̇, q̈) π + armature ⊙
q̈``, and through the base parameters (see :mod:`roboctl.learning.base_parameters`)
``τ − armature ⊙ q̈ = Y_b β [+ diag(q̇) f_v + diag(sign q̇) f_c]``. Stacking the rows of a
logged excitation gives an over-determined linear system solved by least squares.

What can be identified: ``β`` (b combinations of ``π``) and, optionally, per-joint viscous
``f_v`` and Coulomb ``f_c`` friction. What cannot: the individual entries of ``π`` (a body's
mass on its own, ...); :meth:`IdentifiedParameters.robot_model` fills them in as the
least-norm change of the nominal ``π`` that matches ``β̂``, which predicts the same torques at
every state. The armature is taken as known.

Accelerations (and, from encoders, velocities) are not measured: :class:`ZeroPhaseDifferentiator`
gets them offline from the logged positions by a zero-phase Butterworth filter
(``scipy.signal.filtfilt``) followed by central differences, and filters the torques with the
same filter ("parallel filtering", Gautier 1997) so that both sides of the regression see the
same bandwidth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import scipy.signal

from roboctl.errors import DimensionMismatch
from roboctl.learning.base_parameters import BaseParameters
from roboctl.models.friction import ViscousCoulombFriction
from roboctl.models.robot_model import RobotModel
from roboctl.runtime.run_log import RunLog
from roboctl.types import FloatArray

#: Frequency points of the noise-gain integrals (uniform on [0, π] rad/sample).
_NOISE_GAIN_POINTS = 1 << 14


@dataclass(frozen=True, kw_only=True)
class ZeroPhaseDifferentiator:
    """Offline velocities and accelerations from uniformly sampled positions.

    ``x_f = filtfilt(butter(order, cutoff), x)``; ``ẋ``, ``ẍ`` by second-order central
    differences (``numpy.gradient``) of ``x_f``. The filter runs forward and backward, so it
    has no phase lag and a magnitude response ``|H|²``; at a cutoff well above the
    excitation's highest harmonic (ten times leaves ``1 − |H|² < 1e-8`` for ``order = 4``) the
    motion passes unchanged while sensor noise above the cutoff is removed. The first and last
    ``edge_periods / cutoff`` seconds carry the filter's start-up transient and are dropped by
    :meth:`interior`.

    Attributes:
        cutoff: Cut-off frequency [Hz] of the Butterworth filter, below the Nyquist frequency.
        order: Butterworth order (of one pass).
        edge_periods: Samples within ``edge_periods / cutoff`` [s] of either end are unreliable.
    """

    cutoff: float
    order: int = 4
    edge_periods: float = 3.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cutoff) and self.cutoff > 0):
            raise ValueError(f"cutoff must be a positive frequency [Hz], got {self.cutoff}")
        if not (isinstance(self.order, int) and self.order >= 1):
            raise ValueError(f"order must be a positive integer, got {self.order!r}")
        if not (math.isfinite(self.edge_periods) and self.edge_periods >= 0):
            raise ValueError(f"edge_periods must be non-negative, got {self.edge_periods}")

    def _coefficients(self, sample_period: float) -> tuple[FloatArray, FloatArray]:
        nyquist = 0.5 / sample_period
        if not self.cutoff < nyquist:
            raise ValueError(
                f"cutoff {self.cutoff} Hz must be below the Nyquist frequency {nyquist:g} Hz "
                "of the samples; lower the cutoff or log faster"
            )
        b, a = scipy.signal.butter(self.order, self.cutoff / nyquist)
        return np.asarray(b, dtype=float), np.asarray(a, dtype=float)

    def filter(self, x: FloatArray, sample_period: float) -> FloatArray:
        """``x`` (N, …) filtered along time, zero phase."""
        b, a = self._coefficients(sample_period)
        return np.asarray(scipy.signal.filtfilt(b, a, x, axis=0), dtype=float)

    def differentiate(
        self, x: FloatArray, sample_period: float
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Filtered ``x`` and its first and second time derivatives, each (N, …).

        Args:
            x: Samples (N, …), uniform in time.
            sample_period: Time between samples [s].
        """
        smooth = self.filter(x, sample_period)
        rate = np.gradient(smooth, sample_period, axis=0)
        return smooth, rate, np.gradient(rate, sample_period, axis=0)

    def interior(self, samples: int, sample_period: float) -> slice:
        """The samples unaffected by the filter's start-up at either end."""
        edge = math.ceil(self.edge_periods / (self.cutoff * sample_period))
        if 2 * edge >= samples:
            raise ValueError(
                f"{samples} samples leave nothing once {edge} are dropped at each end; "
                "log longer or raise the cutoff"
            )
        return slice(edge, samples - edge)

    def noise_gains(self, sample_period: float) -> tuple[float, float, float]:
        """Standard deviations of the filtered position, velocity and acceleration [1, 1/s,
        1/s²] per unit standard deviation of white position noise.

        Exact for the linear pipeline away from the ends:
        ``σ_k² = σ² · (1/π) ∫₀^π |H(e^{jω})|⁴ |sin ω / T|^{2k} dω`` (``|H|²`` from the two
        passes, ``j sin ω / T`` the central difference's response).
        """
        b, a = self._coefficients(sample_period)
        w, h = scipy.signal.freqz(b, a, worN=_NOISE_GAIN_POINTS)
        power = np.abs(h) ** 4
        derivative = (np.sin(w) / sample_period) ** 2
        gains = [float(np.sqrt(np.mean(power * derivative**k))) for k in range(3)]
        return gains[0], gains[1], gains[2]


class JointMotionSamples(NamedTuple):
    """Stacked samples of a motion for identification (one row per instant).

    Attributes:
        q: Joint positions [rad], (N, n).
        v: Joint velocities [rad/s], (N, n).
        a: Joint accelerations [rad/s²], (N, n).
        tau: Joint torques [N·m], (N, n), the torques applied at those instants.
    """

    q: FloatArray
    v: FloatArray
    a: FloatArray
    tau: FloatArray

    @classmethod
    def from_measured_positions(
        cls, log: RunLog, differentiator: ZeroPhaseDifferentiator, *, stride: int = 1
    ) -> JointMotionSamples:
        """What a real robot gives: the encoder positions ``log.q_measured``, differentiated
        twice by ``differentiator``, and the applied torques, re-timed for the zero-order
        hold (the mean of consecutive ticks' torques) and filtered by the same filter.

        Args:
            log: A run log with uniform ticks.
            differentiator: The zero-phase filter and differentiator.
            stride: Keep every ``stride``-th interior sample (neighbouring samples of a
                filtered signal carry almost the same information).
        """
        period = _uniform_period(log.t)
        q, v, a = differentiator.differentiate(log.q_measured, period)
        # Tick k's torque is held over [t_k, t_k+1): a staircase lagging the torque it samples
        # by half a tick. The differentiated positions see that staircase's average around
        # t_k, the mean of the torques held before and after it; without this shift the
        # torque is off by ½ T τ̇, far above what encoder noise causes.
        held = np.array(log.tau_applied, dtype=float)
        held[1:] = 0.5 * (held[1:] + held[:-1])
        tau = differentiator.filter(held, period)
        keep = differentiator.interior(log.steps, period)
        rows = slice(keep.start, keep.stop, _positive_stride(stride))
        return cls(q[rows], v[rows], a[rows], tau[rows])

    @classmethod
    def from_true_state(
        cls,
        log: RunLog,
        plant_model: RobotModel,
        *,
        friction: ViscousCoulombFriction | None = None,
        stride: int = 1,
    ) -> JointMotionSamples:
        """Noise-free samples from a simulation: true ``(q, q̇)`` and the exact accelerations
        the plant integrated at each tick, ``ABA(q, q̇, τ_applied − τ_f(q̇))`` (simulations only:
        it needs the plant's own model).

        Args:
            log: A run log (tick ``k``: the state at the tick and the torque held after it).
            plant_model: The model the plant integrates.
            friction: The plant's friction law, if it has one.
            stride: Keep every ``stride``-th tick.
        """
        rows = slice(None, None, _positive_stride(stride))
        q, v, tau = log.q[rows], log.v[rows], log.tau_applied[rows]
        motor = tau if friction is None else tau - friction.torque(v)
        a = np.array([plant_model.forward_dynamics(*x) for x in zip(q, v, motor, strict=True)])
        return cls(q.copy(), v.copy(), a, tau.copy())


@dataclass(frozen=True)
class IdentifiedParameters:
    """Least-squares estimates of the base parameters (and friction) of a robot.

    Attributes:
        base: The base-parameter structure the estimate refers to.
        beta: Base parameters ``β̂`` (b,) [kg, kg·m, kg·m² combinations].
        viscous: Viscous friction ``f_v`` [N·m·s/rad] (n,); ``None`` when not identified.
        coulomb: Coulomb friction ``f_c`` [N·m] (n,); ``None`` when not identified.
        armature: The (known) rotor inertia [kg·m²] (n,) subtracted before the fit.
        residual_rms: Per-joint RMS of ``τ − τ̂`` on the data [N·m], (n,).
        condition_number: Of the column-normalised stacked regressor: how well the data
            excited the parameters (large means poorly).
        samples: Rows ``N`` of data used (each gives n equations).
    """

    base: BaseParameters
    beta: FloatArray
    viscous: FloatArray | None
    coulomb: FloatArray | None
    armature: FloatArray
    residual_rms: FloatArray
    condition_number: float
    samples: int

    def base_regressor(
        self, model: RobotModel, q: FloatArray, v: FloatArray, a: FloatArray
    ) -> FloatArray:
        """``Y_b(q, q̇, q̈)`` (n, b) at one state, from ``model``'s kinematics."""
        return self.base.reduce(model.torque_regressor(q, v, a))

    def predict_torque(
        self, model: RobotModel, q: FloatArray, v: FloatArray, a: FloatArray
    ) -> FloatArray:
        """``τ̂ = Y_b β̂ + armature ⊙ q̈ [+ f_v q̇ + f_c sign q̇]`` [N·m] at one state.

        Args:
            model: A model with the robot's kinematics (e.g. the nominal one).
            q: Joint positions [rad].
            v: Joint velocities [rad/s].
            a: Joint accelerations [rad/s²].
        """
        tau: FloatArray = self.base_regressor(model, q, v, a) @ self.beta + self.armature * a
        if self.viscous is not None and self.coulomb is not None:
            tau += self.viscous * v + self.coulomb * np.sign(v)
        return tau

    def full_parameters(self, nominal: RobotModel) -> FloatArray:
        """Inertial parameters ``π`` (10 n,) with base parameters ``β̂``, the least-norm change
        of ``nominal``'s (see :meth:`BaseParameters.full_parameters`)."""
        return self.base.full_parameters(self.beta, nominal.dynamic_parameters())

    def friction(self) -> ViscousCoulombFriction | None:
        """The identified friction law, coefficients clipped at zero (a negative estimate is
        noise around a zero coefficient); ``None`` when friction was not identified."""
        if self.viscous is None or self.coulomb is None:
            return None
        return ViscousCoulombFriction(
            viscous=np.maximum(self.viscous, 0.0), coulomb=np.maximum(self.coulomb, 0.0)
        )

    def robot_model(self, nominal: RobotModel, *, name: str | None = None) -> RobotModel:
        """A :class:`RobotModel` with ``nominal``'s kinematics, limits and armature and the
        identified dynamics: inverse dynamics equal :meth:`predict_torque` (without friction)
        at every state, so computed torque or MPC can use it directly. Its ``friction`` is
        the identified law when friction was identified, else the nominal's.

        Raises:
            ValueError: If the least-norm completion gives a body a non-positive mass (the
                base parameters are then far from the nominal; identify with better data).
        """
        pi = self.full_parameters(nominal)
        model = nominal.pinocchio_model.copy()
        for body in range(1, model.njoints):
            parameters = pi[10 * (body - 1) : 10 * body]
            if not parameters[0] > 0:
                raise ValueError(
                    f"the identified parameters give body {body} a mass of {parameters[0]:.3g} "
                    "kg; identify from a richer excitation or closer to the nominal model"
                )
            model.inertias[body] = pin.Inertia.FromDynamicParameters(parameters)
        friction = self.friction()
        return RobotModel(
            model,
            name=name or f"{nominal.name}-identified",
            limits=nominal.limits,
            friction=friction if friction is not None else nominal.friction,
            tool_frame=nominal.tool_frame,
            home=nominal.home,
            source=f"identified from {self.samples} samples",
        )


def identify(
    model: RobotModel,
    samples: JointMotionSamples,
    *,
    base: BaseParameters | None = None,
    friction: bool = False,
) -> IdentifiedParameters:
    """Least-squares base parameters (and friction) from stacked motion samples.

    Solves ``min ‖W θ − (τ − armature ⊙ q̈)‖₂`` with ``W = [Y_b, diag(q̇), diag(sign q̇)]``
    stacked over the samples, by ``numpy.linalg.lstsq`` on the column-normalised ``W``
    (columns differ in scale by orders of magnitude: masses against small inertias).

    Args:
        model: A model with the robot's kinematics and armature (the nominal one).
        samples: The motion and the applied torques.
        base: Base-parameter structure (computed from ``model`` when omitted).
        friction: Also identify viscous and Coulomb friction per joint.

    Raises:
        DimensionMismatch: If the sample arrays do not all have shape (N, n).
        ValueError: If the data cannot determine the parameters (rank-deficient: the motion
            was not exciting enough).
    """
    n = model.dof
    q, v, a, tau = (np.asarray(x, dtype=float) for x in samples)
    for name, x in zip(JointMotionSamples._fields, (q, v, a, tau), strict=True):
        if x.ndim != 2 or x.shape[1] != n or x.shape[0] != q.shape[0]:
            raise DimensionMismatch(f"samples.{name}", (q.shape[0], n), x.shape)
    base = base or BaseParameters(model)
    rows = q.shape[0]
    regressor = np.stack(
        [base.reduce(model.torque_regressor(*x)) for x in zip(q, v, a, strict=True)]
    )  # (N, n, b)
    blocks = [regressor]
    if friction:
        eye = np.eye(n)
        blocks += [v[:, :, None] * eye, np.sign(v)[:, :, None] * eye]
    W = np.concatenate(blocks, axis=2).reshape(rows * n, -1)
    armature = model.armature
    target = (tau - armature * a).reshape(-1)
    scale = np.linalg.norm(W, axis=0)
    if not (scale > 0).all():
        raise ValueError(
            "some parameters never affect the logged torques (a joint did not move); "
            "excite every joint"
        )
    normalised = W / scale
    theta, _, rank, singular = np.linalg.lstsq(normalised, target, rcond=None)
    if rank < W.shape[1]:
        raise ValueError(
            f"the data determine only {rank} of {W.shape[1]} parameters; use a persistently "
            "exciting motion (e.g. FourierTrajectory with more harmonics) or more samples"
        )
    theta = theta / scale
    residual = (W @ theta - target).reshape(rows, n)
    b = base.count
    return IdentifiedParameters(
        base=base,
        beta=theta[:b],
        viscous=theta[b : b + n] if friction else None,
        coulomb=theta[b + n :] if friction else None,
        armature=armature,
        residual_rms=np.sqrt(np.mean(residual**2, axis=0)),
        condition_number=float(singular[0] / singular[-1]),
        samples=rows,
    )


def _uniform_period(t: FloatArray) -> float:
    if t.size < 3:
        raise ValueError(f"need at least 3 samples to differentiate, got {t.size}")
    steps = np.diff(t)
    period = float(steps.mean())
    if not np.allclose(steps, period, rtol=1e-6, atol=0.0):
        raise ValueError("the log's ticks are not uniform in time; resample before identifying")
    return period


def _positive_stride(stride: int) -> int:
    if not (isinstance(stride, int) and stride >= 1):
        raise ValueError(f"stride must be a positive integer, got {stride!r}")
    return stride
