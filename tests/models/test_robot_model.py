"""RobotModel: cached terms, perturbed copies, friction laws, and hypothesis properties."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from roboctl.models import (
    Payload,
    SigmoidFriction,
    ViscousCoulombFriction,
    load_robot,
    robot_description,
)
from roboctl.models.builtin import BUILTIN_ROBOTS, PANDA_FRICTION

from ..conftest import random_configuration


def test_cached_terms_equal_the_single_term_methods(robot_name, rng):
    model = load_robot(robot_name)
    q = random_configuration(model, rng)
    v = rng.uniform(-1, 1, model.dof)
    terms = model.at(q, v)
    np.testing.assert_allclose(terms.M, model.mass_matrix(q), atol=1e-13)
    np.testing.assert_allclose(terms.h, model.nonlinear_effects(q, v), atol=1e-12)
    np.testing.assert_allclose(terms.g, model.gravity(q), atol=1e-12)
    np.testing.assert_allclose(terms.C, model.coriolis_matrix(q, v), atol=1e-12)
    # Different Pinocchio code paths: equal up to round-off.
    np.testing.assert_allclose(
        terms.frame_jacobian_world(), model.frame_jacobian_world(q), atol=1e-14
    )
    np.testing.assert_allclose(
        terms.frame_pose().homogeneous, model.frame_pose(q).homogeneous, atol=1e-14
    )
    np.testing.assert_allclose(
        terms.solve_mass(terms.h), np.linalg.solve(terms.M, terms.h), atol=1e-10
    )


def test_cached_terms_never_go_stale_when_the_model_is_used_in_between(panda, rng):
    q1, q2 = panda.home, random_configuration(panda, rng)
    v = rng.uniform(-1, 1, 7)
    first = panda.at(q1, v)
    second = panda.at(q2, v)
    panda.gravity(q2)
    # first's lazy terms are evaluated after the workspace moved on to q2.
    np.testing.assert_allclose(first.g, panda.gravity(q1), atol=1e-12)
    np.testing.assert_allclose(
        first.frame_jacobian_world(), panda.frame_jacobian_world(q1), atol=1e-14
    )
    np.testing.assert_allclose(first.C, panda.coriolis_matrix(q1, v), atol=1e-12)
    np.testing.assert_allclose(second.g, panda.gravity(q2), atol=1e-12)


def test_cached_terms_are_computed_once(panda):
    terms = panda.at(panda.home, np.ones(7))
    assert terms.g is terms.g
    assert terms.C is terms.C
    assert terms.operational_space() is terms.operational_space()


def test_perturbed_copy_scales_gravity_and_leaves_the_original_alone(panda):
    q = panda.home
    g = panda.gravity(q)
    params = panda.dynamic_parameters()
    heavy = panda.perturbed(mass_scale=2.0)
    # Gravity is linear in the masses when the centres of mass stay put.
    np.testing.assert_allclose(heavy.gravity(q), 2.0 * g, atol=1e-10)
    np.testing.assert_array_equal(panda.dynamic_parameters(), params)
    np.testing.assert_array_equal(panda.gravity(q), g)


def test_payload_at_the_tool_adds_its_weight_through_the_jacobian(panda):
    # A point mass m at the tool origin adds τ = -J_linᵀ m g_world to the gravity torque.
    q = panda.home
    loaded = panda.perturbed(payload=Payload(mass=2.0))
    J_linear = panda.frame_jacobian_world(q)[:3]
    expected = panda.gravity(q) - J_linear.T @ (2.0 * np.array([0.0, 0.0, -9.81]))
    np.testing.assert_allclose(loaded.gravity(q), expected, atol=1e-10)


def test_drop_friction_forgets_the_friction_law():
    model = load_robot("panda", with_friction=True)
    assert model.friction is PANDA_FRICTION
    assert model.perturbed(drop_friction=True).friction is None
    assert model.perturbed().friction is PANDA_FRICTION


def test_gaz_friction_is_zero_at_rest_and_opposes_motion():
    f = PANDA_FRICTION
    np.testing.assert_allclose(f.torque(np.zeros(7)), 0.0, atol=1e-15)
    v = np.linspace(-2, 2, 7)
    v[3] = 0.5
    tau = f.torque(v)
    assert (np.sign(tau[v != 0]) == np.sign(v[v != 0])).all()
    # Saturation: for fast motion the law tends to φ1 minus its offset.
    fast = f.torque(np.full(7, 50.0))
    np.testing.assert_allclose(fast, f.phi1 - f.phi1 / (1 + np.exp(-f.phi2 * f.phi3)), rtol=1e-9)


def test_viscous_coulomb_friction():
    f = ViscousCoulombFriction(viscous=np.array([0.1, 0.2]), coulomb=np.array([0.5, 0.0]))
    np.testing.assert_allclose(f.torque(np.array([2.0, -1.0])), [0.7, -0.2])
    with pytest.raises(ValueError, match="non-negative"):
        ViscousCoulombFriction(viscous=np.array([-0.1]), coulomb=np.array([0.0]))
    with pytest.raises(ValueError, match="shape"):
        SigmoidFriction(phi1=np.ones(2), phi2=np.ones(3), phi3=np.ones(2))


def test_published_limits_are_attached(robot_name):
    model = load_robot(robot_name)
    limits = model.limits
    assert limits.dof == model.dof
    assert limits.contains_position(model.home)
    if robot_name == "panda":
        np.testing.assert_array_equal(limits.torque_max, [87, 87, 87, 87, 12, 12, 12])
        np.testing.assert_allclose(limits.velocity_max, [2.175] * 4 + [2.61] * 3)
        assert limits.position_max[3] == pytest.approx(-0.0698)


@settings(max_examples=40, deadline=None)
@given(
    name=st.sampled_from(sorted(BUILTIN_ROBOTS)),
    seed=st.integers(0, 2**32 - 1),
    speed=st.floats(0.0, 5.0),
)
def test_forward_and_inverse_dynamics_are_inverses_and_M_is_positive_definite(name, seed, speed):
    model = load_robot(name)
    rng = np.random.default_rng(seed)
    q = random_configuration(model, rng)
    v = speed * rng.uniform(-1, 1, model.dof)
    tau = rng.uniform(-10, 10, model.dof)
    a = model.forward_dynamics(q, v, tau)
    np.testing.assert_allclose(model.inverse_dynamics(q, v, a), tau, atol=1e-9)
    M = model.mass_matrix(q)
    np.testing.assert_array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0


def test_description_source_is_cited(robot_name):
    description = robot_description(robot_name)
    assert description.source
    assert "Source" in description.path.read_text()
