"""Pinocchio against MuJoCo, and each term against its defining identity, on every robot.

100 random states per robot. Tolerances:
* 1e-8 relative between engines: both evaluate the same rigid-body algorithms in double
  precision from one file, so they agree to ~1e-14; 1e-8 leaves room for summation order.
* Ṁ − 2C skew to 1e-6: Ṁ comes from a central difference with step 1e-6 s, whose truncation
  error is O(ε²)·|∂³M| ≈ 1e-12 and whose round-off is O(1e-16/ε)·|M| ≈ 1e-10·|M|.
* Y π = RNEA to 1e-9: the regressor is linear algebra on the same kinematics.
* Jacobians against central differences of the pose with step 1e-6 rad: error ≈ 1e-10.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from roboctl.models import robot_description
from roboctl.plants import MujocoPlant

from ..conftest import random_configuration

STATES = 100


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-12))


def test_pinocchio_and_mujoco_agree_on_mass_matrix_and_bias(robot_name, rng):
    description = robot_description(robot_name)
    model = description.build_model()
    plant = MujocoPlant(description)
    for _ in range(STATES):
        q = random_configuration(model, rng)
        v = rng.uniform(-2.0, 2.0, model.dof)
        plant.set_state(q, v)
        assert _relative(plant.mass_matrix(), model.mass_matrix(q)) < 1e-8
        assert _relative(plant.bias_forces(), model.nonlinear_effects(q, v)) < 1e-8


def test_armature_enters_both_engines_the_same_way():
    # Panda's 0.1 kg·m² armature sits on the diagonal of M in both engines: removing it from
    # Pinocchio's copy must open a gap of exactly the armature.
    description = robot_description("panda")
    model = description.build_model()
    plant = MujocoPlant(description)
    q = model.home
    plant.set_state(q, np.zeros(model.dof))
    bare = model.pinocchio_model.copy()
    bare.armature = np.zeros(model.dof)
    M_bare = pin.crba(bare, bare.createData(), q)
    M_bare = np.triu(M_bare) + np.triu(M_bare, 1).T
    np.testing.assert_allclose(plant.mass_matrix() - M_bare, 0.1 * np.eye(7), atol=1e-12)


def test_mass_matrix_derivative_minus_twice_coriolis_is_skew(robot_name, rng):
    model = robot_description(robot_name).build_model()
    eps = 1e-6
    for _ in range(STATES):
        q = random_configuration(model, rng)
        v = rng.uniform(-2.0, 2.0, model.dof)
        M_dot = (model.mass_matrix(q + eps * v) - model.mass_matrix(q - eps * v)) / (2 * eps)
        C = model.coriolis_matrix(q, v)
        N = M_dot - 2 * C
        scale = max(np.abs(M_dot).max(), np.abs(C).max(), 1.0)
        assert np.abs(N + N.T).max() < 1e-6 * scale
        # And C is the Coriolis matrix of h: C v + g = h.
        h = model.nonlinear_effects(q, v)
        np.testing.assert_allclose(C @ v + model.gravity(q), h, atol=1e-10 * max(1, abs(h).max()))


def test_regressor_times_parameters_is_inverse_dynamics(robot_name, rng):
    model = robot_description(robot_name).build_model()
    pi = model.dynamic_parameters()
    assert pi.shape == (10 * model.dof,)
    for _ in range(STATES):
        q = random_configuration(model, rng)
        v = rng.uniform(-2.0, 2.0, model.dof)
        a = rng.uniform(-5.0, 5.0, model.dof)
        Y = model.torque_regressor(q, v, a)
        tau = model.inverse_dynamics(q, v, a)
        assert Y.shape == (model.dof, 10 * model.dof)
        np.testing.assert_allclose(
            Y @ pi + model.armature * a, tau, rtol=0, atol=1e-9 * max(1.0, abs(tau).max())
        )


def test_regressor_is_linear_in_the_parameters_of_a_perturbed_model(rng):
    # Y depends on kinematics only: the same Y reproduces a model with scaled masses.
    model = robot_description("panda").build_model()
    heavy = model.perturbed(mass_scale=1.3, inertia_scale=0.8)
    q, v, a = model.home, rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7)
    Y = model.torque_regressor(q, v, a)
    np.testing.assert_allclose(
        Y @ heavy.dynamic_parameters() + heavy.armature * a,
        heavy.inverse_dynamics(q, v, a),
        atol=1e-9 * 100,
    )


def _pose_difference_world(after: pin.SE3, before: pin.SE3) -> np.ndarray:
    """(Δp, Δθ) in world axes: Δθ = log(R_after R_beforeᵀ)."""
    return np.concatenate(
        [after.translation - before.translation, pin.log3(after.rotation @ before.rotation.T)]
    )


def test_frame_jacobian_matches_finite_differences_of_the_pose(robot_name, rng):
    model = robot_description(robot_name).build_model()
    eps = 1e-6
    for _ in range(STATES):
        q = random_configuration(model, rng)
        J = model.frame_jacobian_world(q)
        J_fd = np.empty_like(J)
        for i in range(model.dof):
            dq = np.zeros(model.dof)
            dq[i] = eps
            J_fd[:, i] = _pose_difference_world(
                model.frame_pose(q + dq), model.frame_pose(q - dq)
            ) / (2 * eps)
        np.testing.assert_allclose(J, J_fd, atol=1e-6)
        # The local Jacobian is the same velocity seen in the frame's own axes.
        R = model.frame_pose(q).rotation
        J_local = model.frame_jacobian_local(q)
        np.testing.assert_allclose(J_local[:3], R.T @ J[:3], atol=1e-12)
        np.testing.assert_allclose(J_local[3:], R.T @ J[3:], atol=1e-12)


def test_jacobian_derivative_times_velocity_matches_finite_differences(robot_name, rng):
    model = robot_description(robot_name).build_model()
    eps = 1e-6
    for _ in range(20):
        q = random_configuration(model, rng)
        v = rng.uniform(-2.0, 2.0, model.dof)
        terms = model.at(q, v)
        J_plus = model.frame_jacobian_world(q + eps * v)
        J_minus = model.frame_jacobian_world(q - eps * v)
        expected = (J_plus - J_minus) @ v / (2 * eps)
        np.testing.assert_allclose(terms.frame_bias_acceleration_world(), expected, atol=1e-6)


@pytest.mark.parametrize("robot", ["panda", "iiwa14", "ur5"])
def test_operational_space_force_produces_the_commanded_task_acceleration(robot, rng):
    # Khatib: τ = Jᵀ (Λ ẍ* + μ + p) gives J q̈ + J̇ q̇ = ẍ* away from singularities; the joint
    # acceleration comes from ABA, independently of how Λ, μ, p were computed.
    model = robot_description(robot).build_model()
    for _ in range(20):
        q = random_configuration(model, rng)
        v = rng.uniform(-1.0, 1.0, model.dof)
        terms = model.at(q, v)
        osc = terms.operational_space()
        if osc.damping > 0:
            continue  # near a singularity the damped Λ trades exactness for boundedness
        np.testing.assert_allclose(
            np.linalg.inv(osc.Lambda), osc.J @ np.linalg.solve(terms.M, osc.J.T), atol=1e-9
        )
        x_dd = rng.uniform(-1.0, 1.0, 6)
        tau = osc.J.T @ (osc.Lambda @ x_dd + osc.mu + osc.p)
        a = model.forward_dynamics(q, v, tau)
        achieved = osc.J @ a + terms.frame_bias_acceleration_world()
        np.testing.assert_allclose(achieved, x_dd, atol=1e-7)


def test_operational_space_inertia_stays_bounded_at_a_singularity():
    # UR5 with the wrist aligned (q5 = 0) loses a rotational direction.
    model = robot_description("ur5").build_model()
    q = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, 0.0, 0.0])
    osc = model.at(q).operational_space()
    assert osc.damping > 0
    assert np.isfinite(osc.Lambda).all()
    assert np.linalg.eigvalsh(osc.Lambda).max() < 1e4
