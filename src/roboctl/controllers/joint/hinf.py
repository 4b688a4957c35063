"""H∞ joint-space control on a feedback-linearised arm (python-control + slycot synthesis)."""

from __future__ import annotations

import functools
import logging
import math
import time
import warnings
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.linalg import LinAlgError

from roboctl._validation import check_state
from roboctl.controllers.controller import Capability
from roboctl.controllers.gains import _bounded_number, _positive_number
from roboctl.controllers.references import joint_reference
from roboctl.errors import InvalidGains, RoboctlError
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, Reference, RobotState, TorqueCommand

logger = logging.getLogger(__name__)

#: The central controller is computed for γ = (1 + back-off) · γ_opt. At γ_opt itself the
#: X/Y Riccati solutions are singular: the "optimal" controller then has a pole near −10⁸ rad/s
#: and a closed-loop norm that can exceed the γ reported (by 2 % on some weights). Backing off
#: a few percent, as MATLAB's hinfsyn does, gives a well-conditioned controller whose
#: closed-loop norm is strictly below the γ reported.
_GAMMA_BACKOFFS = (0.05, 0.1, 0.25, 0.5)

#: The discrete loop must sample the PD inner loop well: ωb · T ≤ 0.1 keeps the zero-order
#: hold's phase lag at the inner crossover below ~6°.
_MAX_BANDWIDTH_PERIOD_PRODUCT = 0.1


@dataclass(frozen=True, kw_only=True)
class HInfinityDesign:
    """Loop-shaping specification for the per-joint H∞ loop (Skogestad & Postlethwaite's
    mixed-sensitivity weights, *Multivariable Feedback Control*, 2nd ed., §2.8 and §3.4).

    Each joint is feedback-linearised, ``ë = −u + d``, then stabilised by a critically damped PD
    inner loop ``u_pd = ωb² e + 2 ωb ė``; the H∞ controller ``K(s)`` acts on top of it,
    ``u = u_pd + K e``, and is designed for the PD-stabilised joint ``G(s) = 1/(s + ωb)²`` with

    * ``W1(s) = (s/M_S + ωb) / (s + ωb A_S)`` on the sensitivity ``S = 1/(1 + G K)`` —
      ``|S| ≤ γ A_S`` at low frequency, ``|S| ≤ γ M_S`` at high frequency;
    * ``W2 = 1 / effort_bound`` on ``K S`` — the H∞ action per radian of error;
    * ``W3(s) = (s + ωT/M_T) / (A_T s + ωT)`` on ``T = 1 − S`` — ``|T| ≤ γ A_T`` far above ωT.

    Because the PD uses the measured ``ė``, ``S`` is exactly the factor by which the H∞ part
    shrinks the PD loop's error response to a disturbance ``d``: ``e = G S d``.

    Attributes:
        bandwidth: ``ωb`` [rad/s]: the inner PD's natural frequency and W1's corner; the whole
            loop's gain crossover lands near 3 ωb with the default weights (see
            :attr:`HInfinitySynthesis.crossover_frequency`).
        sensitivity_peak: ``M_S`` (> 1): bound on ``|S|`` at high frequency.
        low_frequency_sensitivity: ``A_S`` (in (0, 1)): bound on ``|S|`` at low frequency
            (the static disturbance attenuation the H∞ part adds to the PD).
        effort_bound: Bound on ``|K S|`` [rad/s² per rad]: the H∞ part's gain at any frequency.
        rolloff_frequency: ``ωT`` [rad/s] (> ωb): above it ``|T|`` must fall.
        complementary_peak: ``M_T`` (> 1): bound on ``|T|`` below ωT.
        rolloff_floor: ``A_T`` (in (0, 1)): bound on ``|T|`` far above ωT.
    """

    bandwidth: float
    sensitivity_peak: float = 2.0
    low_frequency_sensitivity: float = 1e-3
    effort_bound: float
    rolloff_frequency: float
    complementary_peak: float = 2.0
    rolloff_floor: float = 0.1

    def __post_init__(self) -> None:
        checked = {
            "bandwidth": _positive_number("bandwidth", self.bandwidth),
            "sensitivity_peak": _bounded_number(
                "sensitivity_peak", self.sensitivity_peak, above=1.0
            ),
            "low_frequency_sensitivity": _bounded_number(
                "low_frequency_sensitivity", self.low_frequency_sensitivity, above=0.0, below=1.0
            ),
            "effort_bound": _positive_number("effort_bound", self.effort_bound),
            "complementary_peak": _bounded_number(
                "complementary_peak", self.complementary_peak, above=1.0
            ),
            "rolloff_floor": _bounded_number(
                "rolloff_floor", self.rolloff_floor, above=0.0, below=1.0
            ),
        }
        checked["rolloff_frequency"] = _bounded_number(
            "rolloff_frequency", self.rolloff_frequency, above=checked["bandwidth"]
        )
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    @classmethod
    def defaults(cls, model: RobotModel, *, bandwidth: float = 20.0) -> HInfinityDesign:
        """A design that scales with ``bandwidth`` ωb [rad/s]: ``|S| ≤ 10⁻³`` at low frequency,
        H∞ effort up to ``10 ωb²`` per radian, roll-off from ``5 ωb``.

        Feedback linearisation makes every joint the same double integrator, so the weights do
        not depend on the robot; ``model`` is taken for symmetry with the other gain factories
        (``PDGains.critically_damped``).

        Args:
            model: The robot model.
            bandwidth: ``ωb`` [rad/s]; 20 rad/s matches the registry's PD + gravity default.
        """
        wb = _positive_number("bandwidth", bandwidth)
        return cls(bandwidth=wb, effort_bound=10.0 * wb**2, rolloff_frequency=5.0 * wb)

    def synthesize(self) -> HInfinitySynthesis:
        """The H∞ controller for one joint (cached: equal designs share one synthesis).

        Raises:
            RoboctlError: If python-control or slycot cannot synthesise a controller.
        """
        return _synthesize(self)


class HInfinitySynthesis(NamedTuple):
    """The result of one per-joint H∞ synthesis (continuous time, SISO).

    Attributes:
        joint_plant: ``G(s) = 1/(s² + kd s + kp)`` from the H∞ command [rad/s²] to the joint
            position [rad], with the PD inner loop closed.
        weights: ``(W1, W2, W3)`` as python-control systems.
        augmented_plant: ``P`` from ``[w, u]`` to ``[W1 e, W2 u, W3 (w − e), e]`` (python-control's
            ``augw`` layout), ``w`` the exogenous input, ``u`` the H∞ command.
        controller: ``K(s)`` from the error ``e`` [rad] to ``u`` [rad/s²] (``u = K e``).
        gamma: The bound the controller was synthesised for: ``‖F_l(P, K)‖∞ < γ``.
        gamma_optimal: The optimal γ python-control's ``hinfsyn`` found (≤ ``gamma``).
        kp: Inner-loop stiffness ``ωb²`` [1/s²].
        kd: Inner-loop damping ``2 ωb`` [1/s].
        crossover_frequency: Gain crossover [rad/s] of the whole loop
            ``L = (kp + kd s + K(s)) / s²``.
        synthesis_time: Wall time of the synthesis [s].
    """

    joint_plant: Any
    weights: tuple[Any, Any, Any]
    augmented_plant: Any
    controller: Any
    gamma: float
    gamma_optimal: float
    kp: float
    kd: float
    crossover_frequency: float
    synthesis_time: float


def _weights(design: HInfinityDesign) -> tuple[Any, Any, Any]:
    import control  # deferred: python-control takes ~1.5 s to import

    wb, wt = design.bandwidth, design.rolloff_frequency
    w1 = control.ss(
        control.tf(
            [1.0 / design.sensitivity_peak, wb], [1.0, wb * design.low_frequency_sensitivity]
        )
    )
    w2 = control.ss([], [], [], [[1.0 / design.effort_bound]])
    w3 = control.ss(control.tf([1.0, wt / design.complementary_peak], [design.rolloff_floor, wt]))
    return w1, w2, w3


def _crossover(kp: float, kd: float, controller: Any, bandwidth: float) -> float:
    """Where ``|kp + kd jω + K(jω)| = ω²``, by bisection on a log scale."""

    def loop_gain(w: float) -> float:
        return abs(kp + 1j * kd * w + complex(controller(1j * w))) / (w * w)

    lo, hi = bandwidth * 1e-3, bandwidth * 1e3
    if not (loop_gain(lo) > 1.0 > loop_gain(hi)):
        return math.nan
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if loop_gain(mid) > 1.0 else (lo, mid)
    return math.sqrt(lo * hi)


@functools.lru_cache(maxsize=32)
def _synthesize(design: HInfinityDesign) -> HInfinitySynthesis:
    import control  # deferred: python-control takes ~1.5 s to import

    start = time.perf_counter()
    wb = design.bandwidth
    kp, kd = wb * wb, 2.0 * wb
    joint_plant = control.ss(control.tf([1.0], [1.0, kd, kp]))
    weights = _weights(design)
    try:
        with warnings.catch_warnings():
            # augw still builds P with connect(), deprecated in python-control 0.10.
            warnings.filterwarnings("ignore", message=r"connect\(\)", category=FutureWarning)
            plant = control.augw(joint_plant, *weights)
        _, _, gamma_optimal, _ = control.hinfsyn(plant, 1, 1)
        gamma_optimal = float(gamma_optimal)
        controller, gamma = _central_controller(plant, gamma_optimal)
    except (ValueError, ArithmeticError, LinAlgError, RuntimeError, control.ControlSlycot) as e:
        raise RoboctlError(
            f"H∞ synthesis failed for {design}: {type(e).__name__}: {str(e).splitlines()[0]}; "
            "relax the weights (larger effort_bound, sensitivity_peak or "
            "low_frequency_sensitivity)"
        ) from e
    crossover = _crossover(kp, kd, controller, wb)
    elapsed = time.perf_counter() - start
    return HInfinitySynthesis(
        joint_plant=joint_plant,
        weights=weights,
        augmented_plant=plant,
        controller=controller,
        gamma=gamma,
        gamma_optimal=gamma_optimal,
        kp=kp,
        kd=kd,
        crossover_frequency=crossover,
        synthesis_time=elapsed,
    )


def _central_controller(plant: Any, gamma_optimal: float) -> tuple[Any, float]:
    """The central controller for γ slightly above the optimum (slycot's SB10AD, job 4:
    python-control's ``hinfsyn`` always returns the ill-conditioned γ_opt controller)."""
    import control  # deferred: python-control takes ~1.5 s to import
    import slycot

    n, m, p = plant.nstates, plant.ninputs, plant.noutputs
    failure: Exception | None = None
    for backoff in _GAMMA_BACKOFFS:
        gamma = (1.0 + backoff) * gamma_optimal
        try:
            out = slycot.sb10ad(n, m, p, 1, 1, gamma, plant.A, plant.B, plant.C, plant.D, job=4)
        except slycot.exceptions.SlycotError as e:  # not admissible at this γ: back off more
            failure = e
            continue
        controller = control.ss(out[1], out[2], out[3], out[4])
        if np.all(np.real(controller.poles()) < 0.0) or controller.nstates == 0:
            return controller, gamma
        failure = ValueError(f"controller at γ={gamma:.4g} is unstable")
    raise ValueError(f"no admissible controller up to γ={gamma:.4g}: {failure}")


class HInfinityController:
    """Computed torque with a PD inner loop and a per-joint H∞ outer loop.

    ``τ = RNEA(q, q̇, q̈_ref + u)`` with ``u = kp e + kd ė + K(z) e``, ``e = q_ref − q`` [rad],
    ``ė = q̇_ref − q̇`` [rad/s], ``kp = ωb²``, ``kd = 2 ωb``: one RNEA call per tick. On an exact
    model each joint obeys ``ë = −u + d``, ``d`` the model error and disturbances [rad/s²].

    Why a PD inner loop rather than shifting the double integrator's poles to ``−ε``: H∞
    synthesis refuses poles on the imaginary axis, and on ``1/(s + ε)²`` a mixed-sensitivity
    controller cancels the plant's poles with zeros at ``≈ −ε`` — on the real arm that leaves
    closed-loop modes near ``−ε``, which an input disturbance (the model error ``d``) excites
    and which decay at the rate ε. The PD-stabilised joint ``1/(s + ωb)²`` has nothing slow to
    cancel, and since the PD uses the measured ``ė`` the loop realised is exactly the loop
    designed: ``e = G S d``, so on an exact model ``γ`` bounds the continuous-time loop
    itself, not an approximation of it (up to sampling: ZOH and Tustin at ``control_period``).

    All joints share one design (feedback linearisation makes them identical), synthesised
    once; ``K`` is discretised by Tustin at ``control_period`` and run as one stacked
    state-space update ``[x⁺; u] = [[A, B, 0], [C, D + kp, kd]] [x; e; ė]`` for every joint.
    The states are cleared by :meth:`reset`. Torque limits and friction are not compensated:
    friction is part of ``d``, and limits belong to a safety wrapper.

    Args:
        model: The model used for the inverse dynamics.
        design: The loop-shaping weights (see :class:`HInfinityDesign`).
        control_period: Controller period [s] ``K`` is discretised for.

    Raises:
        InvalidGains: If ``bandwidth · control_period`` exceeds 0.1 or the period is not
            positive.
        RoboctlError: If the synthesis fails.
    """

    requires: Capability = Capability.MODEL | Capability.JOINT_REFERENCE

    def __init__(
        self, model: RobotModel, design: HInfinityDesign, *, control_period: float
    ) -> None:
        period = _positive_number("control_period", control_period)
        if design.bandwidth * period > _MAX_BANDWIDTH_PERIOD_PRODUCT:
            raise InvalidGains(
                "bandwidth",
                f"{design.bandwidth:g} rad/s is too fast for a {period:g} s control period "
                f"(ωb·T = {design.bandwidth * period:.3g} > {_MAX_BANDWIDTH_PERIOD_PRODUCT}); "
                f"use at most {_MAX_BANDWIDTH_PERIOD_PRODUCT / period:g} rad/s or a shorter period",
            )
        self.model = model
        self.design = design
        self.control_period = period
        self.synthesis = design.synthesize()
        import control  # deferred: python-control takes ~1.5 s to import

        self.discrete_controller = control.c2d(self.synthesis.controller, period, method="tustin")
        dof, order = model.dof, self.discrete_controller.nstates
        self.controller_order: int = order
        Ad = np.asarray(self.discrete_controller.A, dtype=float)
        Bd = np.asarray(self.discrete_controller.B, dtype=float).reshape(order)
        Cd = np.asarray(self.discrete_controller.C, dtype=float).reshape(order)
        Dd = float(np.asarray(self.discrete_controller.D).item())
        # One matrix for all joints: the states of joint i occupy rows i·order ... (i+1)·order,
        # so the update and the output are a single matrix-vector product per tick.
        n_x = dof * order
        eye = np.eye(dof)
        self._step = np.zeros((n_x + dof, n_x + 2 * dof))
        self._step[:n_x, :n_x] = np.kron(eye, Ad)
        self._step[:n_x, n_x : n_x + dof] = np.kron(eye, Bd[:, None])
        self._step[n_x:, :n_x] = np.kron(eye, Cd[None, :])
        self._step[n_x:, n_x : n_x + dof] = (Dd + self.synthesis.kp) * eye
        self._step[n_x:, n_x + dof :] = self.synthesis.kd * eye
        self._n_x = n_x
        self._stacked = np.zeros(n_x + 2 * dof)  # [x; e; ė]
        self._pin_model = model.pinocchio_model
        self._pin_data = self._pin_model.createData()
        # γ ≥ 1 means the weights' bounds are exceeded by that factor: worth a warning.
        logger.log(
            logging.INFO if self.synthesis.gamma < 1.0 else logging.WARNING,
            "H∞ joint loop for %s: γ=%.4g (optimal %.4g), controller order %d, crossover "
            "%.4g rad/s, ωb=%.4g rad/s, Tustin at %g s, synthesis %.0f ms",
            model.name, self.synthesis.gamma, self.synthesis.gamma_optimal, order,
            self.synthesis.crossover_frequency, design.bandwidth, period,
            1e3 * self.synthesis.synthesis_time,
        )  # fmt: skip

    @property
    def step_matrix(self) -> FloatArray:
        """The discretised loop of every joint as one matrix [-]: ``[x⁺; u] = S [x; e; ė]``
        with the states of joint ``i`` in rows ``i·order … (i+1)·order`` (read-only; the
        batched law runs the same matrix)."""
        view = self._step.view()
        view.flags.writeable = False
        return view

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.model.dof

    @property
    def gamma(self) -> FloatArray:
        """Achieved H∞ bound per joint, ``‖F_l(P, K)‖∞ < γ`` (one shared design: all equal)."""
        return np.full(self.model.dof, self.synthesis.gamma)

    @property
    def controller_state(self) -> FloatArray:
        """The discrete H∞ states, (dof, order), one row per joint (a copy)."""
        return self._stacked[: self._n_x].reshape(self.model.dof, self.controller_order).copy()

    def reset(self, state: RobotState) -> None:
        """Check the state fits the model and clear the H∞ states."""
        check_state("HInfinityController", state, self.model.dof)
        self._stacked[:] = 0.0

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m]; advances the H∞ states by one control period.
        MissingJointReference for anything but a JointReference."""
        ref = joint_reference(ref, "HInfinityController")
        q, v, dof, n_x = state.q, state.v, self.model.dof, self._n_x
        stacked = self._stacked
        np.subtract(ref.q, q, out=stacked[n_x : n_x + dof])
        np.subtract(ref.v, v, out=stacked[n_x + dof :])
        result = self._step @ stacked
        stacked[:n_x] = result[:n_x]
        a = ref.a + result[n_x:]
        return TorqueCommand(np.array(pin.rnea(self._pin_model, self._pin_data, q, v, a)))
