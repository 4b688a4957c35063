"""The iterative-learning update law: next trial's feedforward from this trial's error."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from roboctl._validation import ArrayLike
from roboctl.controllers.gains import PDGains, _gain_vector
from roboctl.errors import DimensionMismatch, InvalidGains
from roboctl.types import FloatArray


class LearningLaw(enum.Enum):
    """Which error terms the learning operator ``L`` uses."""

    P = "p"
    """``L e = Γp e(t + Δ)``."""
    PD = "pd"
    """``L e = Γp e(t + Δ) + Γd ė(t + Δ)``."""


class TrialRecord(Protocol):
    """What the update reads from one logged trial (a :class:`~roboctl.runtime.RunLog` is
    one); one row per control tick, sampled when the controller ran."""

    @property
    def t(self) -> FloatArray:
        """Tick times [s], (N,), evenly spaced."""
        ...

    @property
    def q_ref(self) -> FloatArray:
        """Reference joint positions [rad], (N, n)."""
        ...

    @property
    def v_ref(self) -> FloatArray:
        """Reference joint velocities [rad/s], (N, n)."""
        ...

    @property
    def q_measured(self) -> FloatArray:
        """Joint positions the controller saw [rad], (N, n)."""
        ...

    @property
    def v_measured(self) -> FloatArray:
        """Joint velocities the controller saw [rad/s], (N, n)."""
        ...


def _count(name: str, value: object, minimum: int) -> int:
    # bool is an int subclass; True ticks would be a typo, not a choice.
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise InvalidGains(name, f"must be an integer >= {minimum}, got {value!r}")
    return int(value)


@dataclass(frozen=True, kw_only=True)
class IterativeLearningUpdate:
    """``u_{k+1}(t) = Q[u_k(t) + L e_k(t + Δ)]``, with ``e = q_ref − q`` on the logged trial.

    The feedforward ``u`` [N·m] is added to a feedback law's torque (see
    :class:`~roboctl.controllers.joint.ilc.LearnedFeedforwardController`); after each trial of
    the same motion from the same start state, this law corrects it with the error that trial
    left. The error is the *measured* one (``q_measured``, ``v_measured``): learning uses what
    the sensors saw, as it would on hardware.

    Why the advance ``Δ``: the arm has relative degree two — torque sets the acceleration, and
    the position follows only after two integrations. With the torque held over each tick,
    ``u(t_j)`` does not affect ``q(t_j)`` at all, moves ``q(t_{j+1})`` by only ``≈ h² / 2M``,
    and keeps acting for as long as the closed loop takes to settle. Pairing ``u(t_j)`` with
    the same-tick error ``e(t_j)`` (``Δ = 0``) corrects it with an error it did not cause: in
    the lifted trial-to-trial map ``I − L P`` the diagonal of ``L P`` is zero, every
    eigenvalue is one, and nothing guarantees that the error shrinks. Seen per frequency, the
    feedback loop lags the torque by up to 180°, and learning only reduces the error where
    ``|1 − L(jω) P(jω)| < 1``, i.e. roughly where that lag stays under 90°. Reading the error
    ``Δ`` ticks ahead — possible because the whole previous trial is logged, so the law is
    non-causal in time though causal from trial to trial — adds ``ω Δ h`` of phase lead that
    cancels the loop's lag over the band that matters (``Δ h ≈`` the loop's time constant).
    The derivative term of the PD law adds up to 90° more lead. Above the band where the lag
    cannot be cancelled, the zero-phase low-pass ``Q`` (a Butterworth applied forwards and
    backwards, so it adds no lag of its own) stops learning, trading a small residual error
    for robustness to model error, noise and the ends of the trial.

    Over the last ``Δ`` ticks there is no error ``Δ`` ahead; the last logged error is held.

    Attributes:
        law: P or PD learning.
        gamma_p: Position learning gain per joint ``Γp`` [N·m/rad] (a scalar is used for
            every joint); positive for P, non-negative for PD.
        gamma_d: Velocity learning gain per joint ``Γd`` [N·m·s/rad]; zero for P (the
            default), positive for PD.
        advance_ticks: ``Δ``, how many control ticks ahead the error is read, ``>= 0``.
        cutoff_hz: Cutoff of the Q-filter [Hz], below the Nyquist frequency of the control
            rate; ``None`` makes ``Q`` the identity (no robustness filter).
        filter_order: Order of the Butterworth design (the forward-backward pass doubles the
            roll-off and squares the magnitude: -6 dB at the cutoff).
    """

    law: LearningLaw
    gamma_p: FloatArray
    gamma_d: FloatArray = field(default_factory=lambda: np.zeros(1))
    advance_ticks: int
    cutoff_hz: float | None
    filter_order: int = 2

    def __post_init__(self) -> None:
        law: object = self.law  # typed, but a scenario file or a caller may pass a string
        if not isinstance(law, LearningLaw):
            known = ", ".join(f"LearningLaw.{member.name}" for member in LearningLaw)
            raise InvalidGains("law", f"must be one of {known}, got {law!r}")
        gamma_p = _gain_vector("gamma_p", self.gamma_p, allow_zero=self.law is LearningLaw.PD)
        gamma_d = _gain_vector("gamma_d", self.gamma_d, allow_zero=True)
        if self.law is LearningLaw.P and (gamma_d != 0).any():
            raise InvalidGains(
                "gamma_d", "must be zero for a P-type law; use LearningLaw.PD to learn from ė"
            )
        if self.law is LearningLaw.PD and (gamma_d == 0).any():
            raise InvalidGains(
                "gamma_d", f"must be positive for a PD-type law, got {gamma_d.tolist()}"
            )
        if gamma_p.size != gamma_d.size and 1 not in (gamma_p.size, gamma_d.size):
            raise InvalidGains(
                "gamma_d", f"has {gamma_d.size} entries but gamma_p has {gamma_p.size}"
            )
        cutoff = self.cutoff_hz
        if cutoff is not None:
            if isinstance(cutoff, bool) or not (np.isfinite(cutoff) and cutoff > 0):
                raise InvalidGains(
                    "cutoff_hz", f"must be a positive frequency [Hz] or None, got {cutoff!r}"
                )
            object.__setattr__(self, "cutoff_hz", float(cutoff))
        object.__setattr__(self, "gamma_p", gamma_p)
        object.__setattr__(self, "gamma_d", gamma_d)
        object.__setattr__(self, "advance_ticks", _count("advance_ticks", self.advance_ticks, 0))
        object.__setattr__(self, "filter_order", _count("filter_order", self.filter_order, 1))

    @classmethod
    def matched_to_pd(
        cls,
        gains: PDGains,
        *,
        natural_frequency: float = 20.0,
        control_period: float = 1e-3,
        law: LearningLaw = LearningLaw.P,
        cutoff_hz: float | None = 10.0,
        filter_order: int = 2,
    ) -> IterativeLearningUpdate:
        """A learning law for a PD-type feedback loop tuned as
        :meth:`PDGains.critically_damped` (``Kp = ω² Mii``, ``Kd = 2 ω Mii``).

        ``Γp = Kp``: the loop's static compliance is ``1/Kp``, so a constant error (a gravity
        or payload mismatch) is learnt in one trial, and any ``0 < Γp < 2 Kp`` converges at
        low frequency. P-type reads the error ``Δ h = 1/ω`` ahead: the loop
        ``ω²/(s + ω)²`` lags by ``≈ 2 ω'/ω`` at frequency ``ω'``; an advance that cancels
        half of that lag keeps the phase within ±90° over the widest band (on a 1-DOF loop
        with a 20 % inertia error and a 10 Hz Q-filter, the lifted trial-to-trial map has
        2-norm 0.84, against 0.94 with half the advance and 1.14 with none). PD-type
        (``Γd = Kd``) gets its lead from the derivative: its ``1 − L P`` is the loop's
        sensitivity, below one at every frequency for damping ratios ≥ 1/√2, and ``Δ = 1``
        only undoes the tick of delay of the held torque.

        Args:
            gains: The feedback gains, per joint.
            natural_frequency: ``ω`` [rad/s] the gains were designed for.
            control_period: Controller period ``h`` [s].
            law: P or PD learning.
            cutoff_hz: Q-filter cutoff [Hz]; ``None`` for no filter. The default is about
                three times the loop bandwidth at the default ``ω``.
            filter_order: Butterworth order of the Q-filter.
        """
        for name, value in (
            ("natural_frequency", natural_frequency),
            ("control_period", control_period),
        ):
            if not (np.isfinite(value) and value > 0):
                raise InvalidGains(name, f"must be positive, got {value}")
        if law is LearningLaw.PD:
            return cls(
                law=law,
                gamma_p=gains.kp,
                gamma_d=gains.kd,
                advance_ticks=1,
                cutoff_hz=cutoff_hz,
                filter_order=filter_order,
            )
        advance = max(1, round(1.0 / (natural_frequency * control_period)))
        return cls(
            law=law,
            gamma_p=gains.kp,
            advance_ticks=advance,
            cutoff_hz=cutoff_hz,
            filter_order=filter_order,
        )

    def next_feedforward(self, feedforward: ArrayLike, log: TrialRecord) -> FloatArray:
        """``u_{k+1}`` [N·m], (N, n), from the feedforward ``u_k`` [N·m], (N, n), that was
        applied in the trial ``log`` recorded (one row per control tick).

        Raises:
            DimensionMismatch: If ``u_k``'s rows and the log's do not have the same joints.
            ValueError: If ``u_k`` does not have one row per logged tick.
            InvalidGains: If the gains do not fit the robot's joint count.
            ValueError: If the cutoff is not below the Nyquist frequency of the log's
                control rate, or the trial is too short to filter.
        """
        q_ref = np.asarray(log.q_ref, dtype=float)
        if q_ref.ndim != 2:
            raise ValueError(f"log.q_ref must be (ticks, joints), got shape {q_ref.shape}")
        ticks, dof = q_ref.shape
        u = np.asarray(feedforward, dtype=float)
        if u.shape != (ticks, dof):
            if u.ndim == 2 and u.shape[0] == ticks:
                raise DimensionMismatch("feedforward row", (dof,), u.shape[1:])
            raise ValueError(
                f"feedforward has shape {u.shape}, expected ({ticks}, {dof}): one row per "
                "logged tick, one column per joint; pass the table the trial ran with"
            )
        gamma_p = self._per_joint("gamma_p", dof)
        ahead = np.minimum(np.arange(ticks) + self.advance_ticks, ticks - 1)
        error = q_ref - np.asarray(log.q_measured, dtype=float)
        learned: FloatArray = u + gamma_p * error[ahead]
        if self.law is LearningLaw.PD:
            gamma_d = self._per_joint("gamma_d", dof)
            error_rate = np.asarray(log.v_ref, dtype=float) - np.asarray(log.v_measured, float)
            learned += gamma_d * error_rate[ahead]
        if self.cutoff_hz is None:
            return learned
        return self._q_filter(learned, np.asarray(log.t, dtype=float), self.cutoff_hz)

    def _per_joint(self, name: str, dof: int) -> FloatArray:
        gain: FloatArray = getattr(self, name)
        if gain.size not in (1, dof):
            raise InvalidGains(name, f"has {gain.size} entries for a robot with {dof} joints")
        return gain

    def _q_filter(self, u: FloatArray, t: FloatArray, cutoff_hz: float) -> FloatArray:
        ticks = u.shape[0]
        if ticks < 2:
            raise ValueError(f"a trial of {ticks} tick cannot be filtered; run a longer trial")
        sample_rate = (ticks - 1) / (t[-1] - t[0])
        if not cutoff_hz < sample_rate / 2:
            raise ValueError(
                f"Q-filter cutoff {cutoff_hz:g} Hz is not below the Nyquist frequency "
                f"{sample_rate / 2:g} Hz of the {sample_rate:g} Hz control rate; lower cutoff_hz"
            )
        from scipy import signal  # deferred: scipy.signal takes ~1 s to import

        b, a = signal.butter(self.filter_order, cutoff_hz, fs=sample_rate)
        # Gustafsson's initial conditions, not filtfilt's default edge padding: padding by odd
        # reflection makes the filter, as a map on the whole trial, amplify signals near the
        # ends (operator 2-norm 3.1 for a 10 Hz cutoff at 1 kHz over 600 ticks, against
        # 1.004 here), and a Q-filter must not be expansive for the learning to contract.
        needed = 3 * max(len(a), len(b))
        if ticks <= needed:
            raise ValueError(
                f"a trial of {ticks} ticks is too short for an order-{self.filter_order} "
                f"Q-filter (needs more than {needed}); run a longer trial or lower filter_order"
            )
        filtered: FloatArray = signal.filtfilt(b, a, u, axis=0, method="gust")
        return filtered
