"""Model predictive control by iLQR on a rigid-body model (optionally plus a learned residual).

Every ``replan_every`` ticks the controller solves, from the measured state ``x₀ = (q, q̇)``,

``min_U ½ Σ_{j<H} Δt [eⱼᵀ Q eⱼ + (uⱼ − u_ref,ⱼ)ᵀ R (uⱼ − u_ref,ⱼ)] + ½ e_Hᵀ P e_H``

over ``H`` knots ``Δt`` apart, subject to the model's dynamics discretised by semi-implicit
Euler, ``q̇ⱼ₊₁ = q̇ⱼ + Δt q̈(qⱼ, q̇ⱼ, uⱼ)``, ``qⱼ₊₁ = qⱼ + Δt q̇ⱼ₊₁`` with
``q̈ = ABA(q, q̇, u − r(q, q̇))`` (``r`` an optional residual torque, e.g. a learned
:class:`~roboctl.learning.residual_model.ResidualDynamicsModel`). ``e = x − x_ref``; the
reference over the horizon is the current sample extrapolated at constant acceleration (a
controller sees only the present reference) and ``u_ref = ID(q_ref, q̇_ref, q̈_ref) + r`` is the
torque that would hold it.

The solver is iLQR (Li & Todorov 2004; Tassa, Erez & Todorov 2012): linearise the dynamics
along the current guess (Pinocchio's analytical ABA derivatives), run the Riccati backward
pass, and roll out with a backtracking line search; each re-solve is warm-started from the
previous solution shifted in time. After the first solve, one iteration per re-solve is the
"real-time iteration" of Diehl et al. (2005): the solution is refined while the problem moves.
Between re-solves the controller applies the solver's time-varying affine policy
``u = uⱼ + Kⱼ (x − x̄(t))`` (``x̄`` interpolated between knots), so every tick reacts to the
measured state for the price of a matrix–vector product.

Weights (acceleration units, like computed torque's gains): ``R = M(q₀)⁻ᵀ M(q₀)⁻¹`` makes the
torque cost ``‖M⁻¹ Δu‖² ≈ ‖Δq̈‖²``, and per joint ``Q = diag(ω⁴, 2ω²(2ζ² − 1))``,
``P = [[ω² k_d, ω²], [ω², k_d]]`` with ``k_d = 2ζω``: for the double integrator ``q̈ = u``
that is the infinite-horizon LQR whose optimal law is ``u = −ω² e_q − 2ζω e_v`` and whose
cost-to-go is ``P``. On an exact model at rest the MPC therefore behaves like computed torque
with ``Kp = ω²``, ``Kd = 2ζω`` (up to the discretisation), with a terminal cost that makes the
horizon's length matter little. Torque limits are not constraints of the problem: the plant or
a safety wrapper enforces them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from roboctl._validation import check_state, positive_period
from roboctl.controllers.controller import Capability
from roboctl.controllers.gains import _positive_number
from roboctl.controllers.references import joint_reference
from roboctl.errors import InvalidGains
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray, JointReference, Reference, RobotState, TorqueCommand

#: Step sizes of the line search, largest first.
_LINE_SEARCH = (1.0, 0.5, 0.25, 0.125, 0.0625)
#: Relative cost decrease below which the first solve stops iterating.
_CONVERGED = 1e-10
#: Joint speed [rad/s] past which a trial rollout counts as diverged (and the step is refused).
_RUNAWAY_SPEED = 1e3


class ResidualTorque(Protocol):
    """A state-dependent torque the rigid-body model misses: ``τ = ID(q, q̇, q̈) + r(q, q̇)``."""

    def torque_and_jacobians(
        self, q: FloatArray, v: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``r`` [N·m] (n,), ``∂r/∂q`` (n, n) and ``∂r/∂q̇`` (n, n)."""
        ...


@dataclass(frozen=True, kw_only=True)
class MPCSettings:
    """Cost and solver settings of :class:`MPCController`.

    Attributes:
        natural_frequency: ``ω`` [rad/s] of the equivalent computed-torque loop (sets ``Q``).
        damping_ratio: ``ζ`` ≥ 1/√2 (below, the velocity weight would be negative).
        horizon: Number of knots ``H``.
        knot_period: Time ``Δt`` [s] between knots (the step of the MPC's discrete model).
        replan_every: Control ticks between re-solves (the affine policy runs in between).
        iterations: iLQR iterations per re-solve after the first (1: real-time iteration).
        first_iterations: Most iLQR iterations of the first solve after ``reset`` (it stops
            earlier once the cost stops decreasing).
    """

    natural_frequency: float = 20.0
    damping_ratio: float = 1.0
    horizon: int = 20
    knot_period: float = 0.01
    replan_every: int = 10
    iterations: int = 1
    first_iterations: int = 10

    def __post_init__(self) -> None:
        for name in ("natural_frequency", "knot_period"):
            object.__setattr__(self, name, _positive_number(name, getattr(self, name)))
        zeta = self.damping_ratio
        if not (isinstance(zeta, int | float) and math.isfinite(zeta) and zeta >= 2**-0.5):
            raise InvalidGains("damping_ratio", f"must be at least 1/√2 ≈ 0.7071, got {zeta!r}")
        object.__setattr__(self, "damping_ratio", float(zeta))
        for name in ("horizon", "replan_every", "iterations", "first_iterations"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value == int(value) and value >= 1):
                raise InvalidGains(name, f"must be a positive integer, got {value!r}")
            object.__setattr__(self, name, int(value))

    @classmethod
    def defaults(cls, model: RobotModel) -> MPCSettings:
        """``ω = 20`` rad/s, ``ζ = 1``, 20 knots of 10 ms (a 0.2 s horizon, four time
        constants), re-solved every 10 ticks (100 Hz at a 1 kHz control rate) with one
        iteration. On panda a re-solve takes ≈ 1.5–2 ms and a policy tick ≈ 5 µs, so the law
        averages ≈ 0.2–0.4 ms per 1 ms tick; the solve ticks themselves overrun 1 ms (see
        benchmarks/bench_model_based.py). The same for every robot: the weights are in
        acceleration units."""
        del model  # the cost is scaled by M(q) at run time
        return cls()


class MPCController:
    """Receding-horizon iLQR on a rigid-body model (see the module docstring).

    Args:
        model: The dynamics the controller predicts with (nominal, identified, ...).
        settings: Cost and solver settings.
        control_period: Time between ``compute`` calls [s].
        residual: Extra torque ``r(q, q̇)`` on top of the model's inverse dynamics.

    Raises:
        ValueError: If ``control_period`` is not positive, or the policy would run past the
            horizon between re-solves (``replan_every · control_period > H Δt``).
    """

    requires: Capability = Capability.MODEL | Capability.JOINT_REFERENCE

    def __init__(
        self,
        model: RobotModel,
        settings: MPCSettings,
        *,
        control_period: float,
        residual: ResidualTorque | None = None,
    ) -> None:
        control_period = positive_period(control_period)
        horizon_time = settings.horizon * settings.knot_period
        if settings.replan_every * control_period > horizon_time * (1 + 1e-9):
            raise ValueError(
                f"re-solving every {settings.replan_every} ticks of {control_period} s outlasts "
                f"the {horizon_time} s horizon; lower replan_every or lengthen the horizon"
            )
        self.model = model
        self.settings = settings
        self.control_period = float(control_period)
        self.residual = residual
        n = model.dof
        self._n = n
        self._pin_model = model.pinocchio_model
        self._data = self._pin_model.createData()
        omega, zeta = settings.natural_frequency, settings.damping_ratio
        kd = 2.0 * zeta * omega
        eye = np.eye(n)
        self._Q = np.diag(np.concatenate([np.full(n, omega**4), np.full(n, kd**2 - 2 * omega**2)]))
        self._P = np.block([[omega**2 * kd * eye, omega**2 * eye], [omega**2 * eye, kd * eye]])
        self._dt = settings.knot_period
        self._H = settings.horizon
        self._eye_x = np.eye(2 * n)
        self._clear()

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self._n

    def _clear(self) -> None:
        H, n = self._H, self._n
        self._U = np.zeros((H, n))
        self._X = np.zeros((H + 1, 2 * n))
        self._K = np.zeros((H, n, 2 * n))
        self._ticks_since_solve = -1  # no solution yet
        self._solved_once = False
        self.last_cost = math.nan
        self.last_iterations = 0

    def reset(self, state: RobotState) -> None:
        """Check the state fits the model and forget the previous solution."""
        check_state("MPCController", state, self.model.dof)
        self._clear()

    def compute(self, state: RobotState, ref: Reference) -> TorqueCommand:
        """Joint torques [N·m]: a re-solve every ``replan_every`` ticks, the solver's affine
        policy in between. MissingJointReference for anything but a JointReference."""
        ref = joint_reference(ref, "MPCController")
        x = np.concatenate([state.q, state.v])
        ticks = self._ticks_since_solve
        if ticks < 0 or ticks + 1 >= self.settings.replan_every:
            self._solve(x, ref, 0 if ticks < 0 else ticks + 1)
            self._ticks_since_solve = 0
            return TorqueCommand(self._U[0].copy())
        ticks += 1
        self._ticks_since_solve = ticks
        position = ticks * self.control_period / self._dt
        j = min(int(position), self._H - 1)
        fraction = min(position - j, 1.0)
        nominal = self._X[j] + fraction * (self._X[j + 1] - self._X[j])
        tau: FloatArray = self._U[j] + self._K[j] @ (x - nominal)
        return TorqueCommand(tau)

    # --------------------------------------------------------------------------- the solver

    def policy_gain(self) -> FloatArray:
        """The feedback gain ``K₀`` (n, 2n) [N·m/rad, N·m·s/rad] of the last solution at its
        first knot: ``u ≈ u₀ + K₀ (x − x₀)``."""
        gain: FloatArray = self._K[0].copy()
        return gain

    def _solve(self, x0: FloatArray, ref: JointReference, elapsed_ticks: int) -> None:
        x_ref, u_ref = self._horizon_reference(ref)
        n = self._n
        if self._solved_once:
            U = self._shifted(elapsed_ticks * self.control_period / self._dt)
            iterations = self.settings.iterations
        else:
            U = u_ref[: self._H].copy()
            iterations = self.settings.first_iterations
        # The torque weight: ‖M⁻¹ Δu‖², from the inverse inertia at the current state.
        pin.computeMinverse(self._pin_model, self._data, x0[:n])
        M_inv = np.triu(self._data.Minv)
        M_inv = M_inv + np.triu(M_inv, 1).T
        R = M_inv.T @ M_inv
        with np.errstate(over="ignore", invalid="ignore"):
            X = self._rollout(x0, U)
            cost = self._cost(X, U, x_ref, u_ref, R)
        if not math.isfinite(cost):  # the warm start ran away from this state: start afresh
            U = u_ref[: self._H].copy()
            X = self._rollout(x0, U)
            cost = self._cost(X, U, x_ref, u_ref, R)
        done = 0
        for _ in range(iterations):
            done += 1
            improved = self._iterate(X, U, x_ref, u_ref, R, cost)
            if improved is None:
                break
            X, U, new_cost = improved
            converged = cost - new_cost <= _CONVERGED * max(cost, 1e-300)
            cost = new_cost
            if converged:
                break
        self._X, self._U = X, U
        self._solved_once = True
        self.last_cost = cost
        self.last_iterations = done

    def _horizon_reference(self, ref: JointReference) -> tuple[FloatArray, FloatArray]:
        """``x_ref`` (H + 1, 2n) and ``u_ref`` (H + 1, n): the reference extrapolated at
        constant acceleration and the torques that would hold it."""
        times = self._dt * np.arange(self._H + 1)[:, None]
        q = ref.q + ref.v * times + 0.5 * ref.a * times**2
        v = ref.v + ref.a * times
        x_ref = np.hstack([q, v])
        model, data = self._pin_model, self._data
        u_ref = np.empty((self._H + 1, self._n))
        static = not (ref.v.any() or ref.a.any())
        for j in range(self._H + 1):
            if static and j > 0:
                u_ref[j] = u_ref[0]
                continue
            u_ref[j] = pin.rnea(model, data, q[j], v[j], ref.a)
            if self.residual is not None:
                u_ref[j] += self.residual.torque_and_jacobians(q[j], v[j])[0]
        return x_ref, u_ref

    def _shifted(self, shift: float) -> FloatArray:
        """The previous controls moved ``shift`` knots earlier (linear interpolation), the
        last one held."""
        H = self._H
        positions = np.minimum(np.arange(H) + shift, H - 1)
        lower = np.minimum(positions.astype(int), H - 1)
        upper = np.minimum(lower + 1, H - 1)
        fraction = (positions - lower)[:, None]
        result: FloatArray = self._U[lower] + fraction * (self._U[upper] - self._U[lower])
        return result

    def _acceleration(self, q: FloatArray, v: FloatArray, u: FloatArray) -> FloatArray:
        if self.residual is not None:
            u = u - self.residual.torque_and_jacobians(q, v)[0]
        result: FloatArray = pin.aba(self._pin_model, self._data, q, v, u)
        return result

    def _rollout(self, x0: FloatArray, U: FloatArray) -> FloatArray:
        n, dt = self._n, self._dt
        X = np.empty((self._H + 1, 2 * n))
        X[0] = x0
        q, v = x0[:n], x0[n:]
        for j in range(self._H):
            v = v + dt * self._acceleration(q, v, U[j])
            q = q + dt * v
            X[j + 1, :n] = q
            X[j + 1, n:] = v
        return X

    def _cost(
        self, X: FloatArray, U: FloatArray, x_ref: FloatArray, u_ref: FloatArray, R: FloatArray
    ) -> float:
        e = X - x_ref
        du = U - u_ref[: self._H]
        stage = np.einsum("ji,ik,jk->", e[:-1], self._Q, e[:-1]) + np.einsum(
            "ji,ik,jk->", du, R, du
        )
        terminal = e[-1] @ self._P @ e[-1]
        return float(0.5 * (self._dt * stage + terminal))

    def _linearisation(
        self, q: FloatArray, v: FloatArray, u: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """``A = ∂x⁺/∂x`` (2n, 2n) and ``B = ∂x⁺/∂u`` (2n, n) of the semi-implicit Euler step."""
        n, dt = self._n, self._dt
        if self.residual is not None:
            r, r_q, r_v = self.residual.torque_and_jacobians(q, v)
            u = u - r
        a_q, a_v, m_inv = pin.computeABADerivatives(self._pin_model, self._data, q, v, u)
        m_inv = np.array(m_inv)  # a view of Data otherwise
        if self.residual is not None:
            a_q = a_q - m_inv @ r_q
            a_v = a_v - m_inv @ r_v
        A = np.empty((2 * n, 2 * n))
        B = np.empty((2 * n, n))
        # v⁺ = v + Δt a;  q⁺ = q + Δt v⁺.
        A[n:, :n] = dt * a_q
        A[n:, n:] = dt * a_v
        A[n:, n:] += np.eye(n)
        A[:n, :n] = dt * A[n:, :n]
        A[:n, :n] += np.eye(n)
        A[:n, n:] = dt * A[n:, n:]
        B[n:] = dt * m_inv
        B[:n] = (dt * dt) * m_inv
        return A, B

    def _iterate(
        self,
        X: FloatArray,
        U: FloatArray,
        x_ref: FloatArray,
        u_ref: FloatArray,
        R: FloatArray,
        cost: float,
    ) -> tuple[FloatArray, FloatArray, float] | None:
        """One iLQR iteration from ``(X, U)``; ``None`` when no step lowers the cost."""
        n, H, dt = self._n, self._H, self._dt
        Q_dt, R_dt = dt * self._Q, dt * R
        Vx = self._P @ (X[H] - x_ref[H])
        Vxx = self._P.copy()
        k_ff = np.empty((H, n))
        K_fb = np.empty((H, n, 2 * n))
        for j in range(H - 1, -1, -1):
            A, B = self._linearisation(X[j, :n], X[j, n:], U[j])
            lx = Q_dt @ (X[j] - x_ref[j])
            lu = R_dt @ (U[j] - u_ref[j])
            Qx = lx + A.T @ Vx
            Qu = lu + B.T @ Vx
            VxxA = Vxx @ A
            VxxB = Vxx @ B
            Qxx = Q_dt + A.T @ VxxA
            Qux = B.T @ VxxA
            Quu = R_dt + B.T @ VxxB
            solution = np.linalg.solve(Quu, np.column_stack([Qu, Qux]))
            k = -solution[:, 0]
            K = -solution[:, 1:]
            k_ff[j] = k
            K_fb[j] = K
            # With an exact solve, Quu k = −Qu and Quu K = −Qux, so Tassa's update reduces to:
            Vx = Qx + Qux.T @ k
            Vxx = Qxx + Qux.T @ K
            Vxx = 0.5 * (Vxx + Vxx.T)
        for alpha in _LINE_SEARCH:
            X_new = np.empty_like(X)
            U_new = np.empty_like(U)
            X_new[0] = X[0]
            q, v = X[0, :n], X[0, n:]
            for j in range(H):
                u = U[j] + alpha * k_ff[j] + K_fb[j] @ (X_new[j] - X[j])
                U_new[j] = u
                v = v + dt * self._acceleration(q, v, u)
                q = q + dt * v
                X_new[j + 1, :n] = q
                X_new[j + 1, n:] = v
                if not np.abs(v).max() < _RUNAWAY_SPEED:  # False for NaN too
                    break
            else:
                new_cost = self._cost(X_new, U_new, x_ref, u_ref, R)
                if new_cost <= cost:
                    self._K = K_fb
                    return X_new, U_new, new_cost
        # No step helps: (X, U) is (locally) optimal; keep its gains.
        self._K = K_fb
        return None
