"""The compiled task-space kernels (controllers/task_space/_kernels.py) against their NumPy and
Pinocchio counterparts, on the cases the per-law equivalence tests
(test_fast_equivalence.py) do not reach: ``log₃`` near the identity and near a half turn,
``Λ``'s damped branch down to an exact singularity, the inertia read from its upper triangle
only, operational-space control with null-space tasks besides the posture, the hybrid
law's force-loop memory over many ticks, the admittance shaper's step, and copies of the
laws (their workspace views).

Tolerances: every kernel does the same arithmetic as its counterpart in another order, so the
two agree to a few hundred ε (2.2e-16) of the result's size times the problem's condition
number (``θ / sin θ`` for ``log₃``, which amplifies rounding of ``R`` near a half turn; ``κ``
of the matrix a solve inverts; for ``Λ``'s damped inverse, how steeply it follows the
eigenvalues). A formula change moves results by ≥ 1e-6 of their size.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pinocchio as pin
import pytest

from roboctl.controllers.task_space import _kernels as kernels
from roboctl.controllers.task_space.admittance_shaper import AdmittanceGains, AdmittanceShaper
from roboctl.controllers.task_space.hybrid_force_position import (
    HybridForcePositionController,
    HybridGains,
)
from roboctl.controllers.task_space.null_space import JointLimitAvoidance, PostureTask
from roboctl.controllers.task_space.operational_space import (
    OperationalSpaceController,
    OperationalSpaceGains,
)
from roboctl.controllers.task_space.task_axes import TaskAxes
from roboctl.errors import RoboctlError
from roboctl.experiments.registry import build_controller
from roboctl.models import RobotModel, robot_description
from roboctl.models.robot_model import damped_inverse
from roboctl.types import FloatArray, RobotState, TaskReference

from .test_fast_equivalence import assert_same, old_operational_space, task_cases

EPS = float(np.finfo(float).eps)
#: Rounding steps a kernel may differ by from its counterpart, in units of ε·size·condition.
ROUNDING = 300.0


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return robot_description("panda").build_model()


def test_log3_matches_pinocchio_on_every_branch() -> None:
    # Generic angles, the series branch near the identity (θ < ε^⅓ ≈ 6e-6), the identity
    # itself, and the half-turn branch (cos θ < −1 + ε^⅓) up to θ = π exactly.
    rng = np.random.default_rng(0)
    out = np.empty(3)
    angles = np.concatenate([
        rng.uniform(0.0, np.pi, 300), 1e-9 * rng.uniform(size=50), 1e-5 * rng.uniform(size=50),
        [0.0, np.pi], np.pi - 1e-6 * rng.uniform(size=50), np.pi - 1e-3 * rng.uniform(size=50),
    ])  # fmt: skip
    for angle in angles:
        axis = rng.normal(size=3)
        R = pin.exp3(angle / np.linalg.norm(axis) * axis)
        kernels.log3(R, out)
        expected = pin.log3(R)
        np.testing.assert_allclose(out, expected, rtol=0, atol=log3_tolerance(expected))


def log3_tolerance(log: FloatArray) -> float:
    """The agreement to ask of two ``log₃`` of the same rotation: ``θ / sin θ`` amplifies the
    rounding of R's antisymmetric part (FMA or not, libm's acos), up to the half-turn branch
    (cos θ < −1 + ε^⅓), which takes over before the factor passes ≈ 1e3."""
    theta = float(np.linalg.norm(log))
    return ROUNDING * EPS * max(1.0, theta / max(np.sin(theta), 1e-3))


def test_pose_error_is_position_then_log3() -> None:
    rng = np.random.default_rng(1)
    for _ in range(100):
        desired = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
        pose = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
        out = np.full(6, np.nan)
        kernels.pose_error(desired.homogeneous, pose.homogeneous, True, out)
        expected = np.concatenate([desired.translation - pose.translation,
                                   pin.log3(desired.rotation @ pose.rotation.T)])  # fmt: skip
        np.testing.assert_array_equal(out[:3], expected[:3])  # the same subtraction
        np.testing.assert_allclose(out[3:], expected[3:], rtol=0, atol=log3_tolerance(expected[3:]))
        position_only = np.full(6, np.nan)
        kernels.pose_error(desired.homogeneous, pose.homogeneous, False, position_only)
        np.testing.assert_array_equal(position_only[:3], out[:3])
        assert np.isnan(position_only[3:]).all()  # the rotational rows are not touched


def random_spd(rng: np.random.Generator, m: int, eigenvalues: FloatArray) -> FloatArray:
    vectors, _ = np.linalg.qr(rng.normal(size=(m, m)))
    result: FloatArray = (vectors * eigenvalues) @ vectors.T
    return 0.5 * (result + result.T)


@pytest.mark.parametrize("m", [3, 6])
def test_symmetric_eigen_matches_lapack(m: int) -> None:
    # Distinct, repeated (a double and a triple eigenvalue: any basis of the eigenspace is
    # right, so compare the reconstruction and the spectrum) and rank-deficient spectra.
    rng = np.random.default_rng(5)
    spectra = [rng.uniform(0.05, 10.0, m), np.array([1.0, 1.0, 2.0, 2.0, 2.0, 7.0])[:m],
               np.concatenate([[0.0], rng.uniform(0.05, 10.0, m - 1)]), np.zeros(m)]  # fmt: skip
    for eigenvalues in spectra:
        A = random_spd(rng, m, eigenvalues)
        values, vectors = np.zeros(m), np.zeros((2 * m, m))
        kernels.symmetric_eigen(A, m, values, vectors)
        V = vectors[:m]
        scale = max(1.0, float(np.abs(eigenvalues).max()))
        np.testing.assert_allclose(np.sort(values), np.linalg.eigvalsh(A), rtol=0,
                                   atol=ROUNDING * EPS * scale)  # fmt: skip
        np.testing.assert_allclose(V.T @ V, np.eye(m), rtol=0, atol=ROUNDING * EPS)
        np.testing.assert_allclose((V * values) @ V.T, A, rtol=0, atol=ROUNDING * EPS * scale)


def damped_sensitivity(values: FloatArray, threshold: float, max_damping: float) -> float:
    """How fast ``Λ x`` moves with the eigenvalues ``s`` of ``Λ⁻¹`` [per 1/kg, per unit x]:
    ``max |f′(s)|`` for ``f(s) = s / (s² + λ²)`` (``1/s²`` undamped), plus ``∂f/∂λ²`` times
    ``dλ²/dσ = 2 λ²_max σ / σ_t²``: below the threshold the damping itself follows the
    smallest eigenvalue ``σ``, steeply."""
    smallest = max(float(values.min()), 0.0)
    damped = smallest < threshold
    lam2 = max_damping * (1.0 - (smallest / threshold) ** 2) if damped else 0.0
    df_ds = np.abs((lam2 - values**2) / (values**2 + lam2) ** 2)
    df_dlam2 = np.abs(values / (values**2 + lam2) ** 2)
    dlam2_dsigma = 2.0 * max_damping * smallest / threshold**2 if damped else 0.0
    return float(df_ds.max() + df_dlam2.max() * dlam2_dsigma)


@pytest.mark.parametrize("m", [3, 6])
def test_lambda_solve_is_the_damped_inverse(m: int) -> None:
    # Smallest eigenvalues above the threshold (Cholesky branch), below it (damped), and 0
    # (an exact singularity, where Λ is 1/(2λ)-bounded instead of infinite).
    rng = np.random.default_rng(2)
    threshold, max_damping = 1e-2, 1e-2
    scratch, work = np.zeros((2 * m + 1, m)), np.zeros(12)
    for smallest in (5.0, 0.5, 2e-2, 1e-2 + 1e-9, 9e-3, 1e-3, 1e-6, 0.0):
        eigenvalues = np.concatenate([[smallest], rng.uniform(0.05, 10.0, m - 1)])
        Lambda_inv = np.zeros((6, 6))
        Lambda_inv[:m, :m] = random_spd(rng, m, eigenvalues)
        rhs = rng.normal(size=m)
        work[:m] = rhs
        kernels.lambda_solve(Lambda_inv, m, threshold, max_damping, scratch, work)
        inverse, vectors, _ = damped_inverse(Lambda_inv[:m, :m], threshold, max_damping)
        expected = vectors @ (inverse * (vectors.T @ rhs))
        # Eigenvalues move by ≈ ε ‖Λ⁻¹‖ under rounding; the result by that times the
        # sensitivity of the damped inverse (see damped_sensitivity).
        sensitivity = damped_sensitivity(eigenvalues, threshold, max_damping)
        scale = float(eigenvalues.max()) * sensitivity * float(np.abs(rhs).max()) * m
        np.testing.assert_allclose(work[:m], expected, rtol=0, atol=ROUNDING * EPS * scale)


def test_mass_projections_read_the_upper_triangle_only(model: RobotModel) -> None:
    # Pinocchio's CRBA fills only the upper triangle: garbage below must not change the
    # result. Λ⁻¹ = J M⁻¹ Jᵀ and J M⁻¹ τ against NumPy's inverse of the full M.
    rng = np.random.default_rng(3)
    pm = model.pinocchio_model
    data = pm.createData()
    n = model.dof
    work = kernels.workspace(n)
    L, Z, scratch, image = work[-n:, :n], np.zeros((6, n)), np.zeros(n), np.zeros(6)
    for _ in range(50):
        q = pin.randomConfiguration(pm)
        M = pin.crba(pm, data, q).copy()
        full_M = np.triu(M) + np.triu(M, 1).T
        lower = np.tril_indices(n, -1)
        M[lower] = np.nan
        J = rng.normal(size=(6, n))
        tau = rng.normal(size=n)
        J_M_inv = J @ np.linalg.inv(full_M)
        # Both sides invert M: rounding grows with its condition number.
        atol = ROUNDING * EPS * float(np.linalg.cond(full_M)) * float(np.abs(J_M_inv).max())
        for k in (3, 6):
            Lambda_inv = np.zeros((6, 6))
            kernels.mass_projections(M, J, k, L, Z, Lambda_inv)
            expected = J_M_inv[:k] @ J[:k].T
            norm_J = float(np.abs(J).max()) * n
            np.testing.assert_allclose(Lambda_inv[:k, :k], expected, rtol=0, atol=atol * norm_J)
            kernels.task_image(L, Z, k, tau, scratch, image)
            expected_image = J_M_inv[:k] @ tau
            norm_tau = float(np.abs(tau).max()) * n
            np.testing.assert_allclose(image[:k], expected_image, rtol=0, atol=atol * norm_tau)


@pytest.mark.parametrize("order", ["posture first", "posture last", "no posture"])
def test_operational_space_with_other_null_space_tasks(model: RobotModel, order: str) -> None:
    # A leading PostureTask is folded into the kernel and the other tasks' torques are summed
    # outside it: every arrangement must give the previous computation's torque.
    tasks = {
        "posture first": (PostureTask(model), JointLimitAvoidance(model)),
        "posture last": (JointLimitAvoidance(model), PostureTask(model)),
        "no posture": (JointLimitAvoidance(model),),
    }[order]
    controller = OperationalSpaceController(
        model, OperationalSpaceGains.defaults(model), null_space_tasks=tasks
    )
    for state, task in task_cases(model, 12)[:300]:
        old, size = old_operational_space(controller, state, task)
        assert_same(controller.compute(state, task).tau, old, size)


def previous_hybrid_ticks(
    controller: HybridForcePositionController, ticks: list[tuple[RobotState, TaskReference]]
) -> list[FloatArray]:
    """The force loop as the law computed it before its kernel, over several ticks: a Python
    float integral and filter, then the first-tick formula of test_fast_equivalence."""
    model, g, axes = controller.model, controller.gains, controller.axes
    pm = model.pinocchio_model
    data = pm.createData()
    tool = model.frame_id(model.tool_frame)
    period = controller.control_period
    filter_gain = period / (period + g.force_filter_time)
    integral, filtered = 0.0, None
    torques = []
    for state, task in ticks:
        assert task.normal is not None
        assert task.wrench is not None
        assert state.wrench is not None
        n = task.normal / np.linalg.norm(task.normal)
        target_force = float(task.wrench[:3] @ n)
        q, v = state.q, state.v
        J = pin.computeFrameJacobian(pm, data, q, tool, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        J = J[axes.rows]
        pose = data.oMf[tool]
        twist = J @ v
        if filtered is None:
            filtered = np.array(state.wrench[:3], dtype=float)
        filtered = filtered + filter_gain * (state.wrench[:3] - filtered)
        force_error = target_force - float(filtered @ n)
        unsaturated = g.force_proportional * force_error + integral
        limit = g.approach_force + target_force
        u = min(max(unsaturated, -limit), limit)
        if u == unsaturated or (unsaturated > limit) != (force_error > 0):
            integral += period * g.force_integral * force_error
            integral = min(max(integral, -limit), limit)
        normal_force = -(u + g.force_damping * float(twist[:3] @ n)) * n
        position_error = task.pose.translation - pose.translation
        velocity_error = task.twist[:3] - twist[:3]
        tangential = (
            g.translational_stiffness * position_error
            + g.translational_damping * velocity_error
            - filtered
        )
        force = (np.eye(3) - np.outer(n, n)) @ tangential + normal_force
        wrench = force
        if axes.has_orientation:
            moment = (g.rotational_stiffness * pin.log3(task.pose.rotation @ pose.rotation.T)
                      - g.rotational_damping * twist[3:])  # fmt: skip
            wrench = np.concatenate([force, moment])
        posture = g.null_space_stiffness * (task.posture - q) - g.null_space_damping * v
        JJt = J @ J.T + 1e-4 * np.eye(axes.count)
        tau = J.T @ wrench + pin.computeGeneralizedGravity(pm, data, q)
        tau += posture - J.T @ np.linalg.solve(JJt, J @ posture)
        torques.append(tau)
    return torques


@pytest.mark.parametrize("axes", list(TaskAxes))
def test_hybrid_force_loop_memory_over_many_ticks(model: RobotModel, axes: TaskAxes) -> None:
    # One contact target held while the measured force sweeps from free space (0 N, the loop
    # saturates and the integral winds up to its clamp) through the target to twice it (the
    # integral unwinds), so both anti-windup branches and the filter's memory are exercised.
    controller = HybridForcePositionController(
        model, HybridGains.defaults(model), control_period=1e-3, axes=axes
    )
    rng = np.random.default_rng(4)
    state, task = task_cases(model, 13)[0]
    assert task.normal is not None
    assert task.target_force is not None
    normal = task.normal / np.linalg.norm(task.normal)
    ticks = []
    for measured in np.concatenate([np.zeros(100), np.linspace(0, 2 * task.target_force, 200)]):
        wrench = np.concatenate([measured * normal + rng.normal(0, 0.1, 3), rng.normal(0, 0.1, 3)])
        ticks.append((state._replace(wrench=wrench), task))
    controller.reset(state)
    torques = [controller.compute(s, t).tau for s, t in ticks]
    for tau, old in zip(torques, previous_hybrid_ticks(controller, ticks), strict=True):
        # The posture projection's J Jᵀ + λ² I is the solve here (κ ≤ ‖J‖²/λ² ≈ 1e4).
        assert_same(tau, old, 1e4)


def test_a_refused_hybrid_target_leaves_the_force_loop_untouched(model: RobotModel) -> None:
    controller = HybridForcePositionController(
        model, HybridGains.defaults(model), control_period=1e-3
    )
    state, task = task_cases(model, 14)[0]
    assert task.wrench is not None
    controller.reset(state)
    controller.compute(state, task)
    integral = controller.force_integral
    pulling = task._replace(wrench=-task.wrench)
    with pytest.raises(RoboctlError, match="must be ≥ 0 N"):
        controller.compute(state, pulling)
    assert controller.force_integral == integral
    fresh = HybridForcePositionController(model, HybridGains.defaults(model), control_period=1e-3)
    fresh.reset(state)
    fresh.compute(state, task)
    np.testing.assert_array_equal(controller.compute(state, task).tau,
                                  fresh.compute(state, task).tau)  # fmt: skip


@pytest.mark.parametrize("name", ["cartesian_impedance", "osc", "hybrid", "impedance"])
def test_a_copied_law_computes_what_the_original_does(model: RobotModel, name: str) -> None:
    # The laws keep views into their Pinocchio workspace; a deep copy or a pickle round trip
    # must rebind them to the copy's workspace, not freeze them at the copied values.
    controller = build_controller(name, model).controller
    (first, first_ref), (second, second_ref) = task_cases(model, 15)[:2]
    controller.reset(first)
    controller.compute(first, first_ref)
    copies = [copy.deepcopy(controller), pickle.loads(pickle.dumps(controller))]
    expected = controller.compute(second, second_ref).tau
    for duplicate in copies:
        np.testing.assert_array_equal(duplicate.compute(second, second_ref).tau, expected)


def previous_admittance_updates(
    shaper: AdmittanceShaper, steps: list[tuple[TaskReference, FloatArray]]
) -> list[TaskReference]:
    """The shaper's update as it was before its kernels (NumPy products, np.cross), from the
    same discretised matrices, over several steps after the first (clock-starting) call."""
    k = shaper.axes.count
    A_d, B_d, M_inv = shaper._A_d, shaper._B_d, shaper._M_inv
    M_inv_K, M_inv_D = shaper._M_inv_K, shaper._M_inv_D
    z = np.zeros(2 * k)
    out = []
    for reference, wrench in steps:
        force = wrench[:k]
        z = A_d @ z + B_d @ force
        e, e_dot = z[:k], z[k:]
        e_ddot = M_inv @ force - M_inv_K @ e - M_inv_D @ e_dot
        twist = np.array(reference.twist, dtype=float)
        acceleration = np.array(reference.acceleration, dtype=float)
        twist[:3] += e_dot[:3]
        acceleration[:3] += e_ddot[:3]
        rotation = reference.pose.rotation
        if k == 6:
            E, J_left = pin.exp3(e[3:]), pin.Jexp3(e[3:]).T
            rotation = E @ rotation
            omega_d, spin = E @ reference.twist[3:], J_left @ e_dot[3:]
            twist[3:] = omega_d + spin
            acceleration[3:] = (E @ reference.acceleration[3:] + J_left @ e_ddot[3:]
                                + np.cross(spin, omega_d))  # fmt: skip
        pose = pin.SE3(rotation, reference.pose.translation + e[:3])
        out.append(reference._replace(pose=pose, twist=twist, acceleration=acceleration))
    return out


@pytest.mark.parametrize("axes", list(TaskAxes))
def test_admittance_shaper_steps_as_before(model: RobotModel, axes: TaskAxes) -> None:
    # Random references and wrenches large enough (≤ 50 N, 5 N·m) to swing the deviation by
    # centimetres and tenths of a radian, so every term of the step matters.
    shaper = AdmittanceShaper(AdmittanceGains.defaults(model), 1e-3, axes=axes)
    rng = np.random.default_rng(16)
    cases = task_cases(model, 16)[:300]
    steps = [(task, np.concatenate([rng.uniform(-50, 50, 3), rng.uniform(-5, 5, 3)]))
             for _, task in cases]  # fmt: skip
    shaper.reset()
    shaper.update(steps[0][0], steps[0][1])  # starts the clock
    new = [shaper.update(reference, wrench) for reference, wrench in steps]
    for got, old in zip(new, previous_admittance_updates(shaper, steps), strict=True):
        # The state is a linear recursion with |eigenvalues| < 1: rounding does not grow.
        for field in ("twist", "acceleration"):
            expected = getattr(old, field)
            atol = ROUNDING * EPS * max(1.0, float(np.abs(expected).max()))
            np.testing.assert_allclose(getattr(got, field), expected, rtol=0, atol=atol)
        np.testing.assert_allclose(got.pose.homogeneous, old.pose.homogeneous, rtol=0,
                                   atol=ROUNDING * EPS)  # fmt: skip
