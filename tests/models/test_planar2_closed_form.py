"""planar2 against Slotine & Li's closed-form dynamics (Applied Nonlinear Control, Ex. 9.2)."""

from __future__ import annotations

import numpy as np

from roboctl.models import load_robot

M1, L1, ME, DELTA_E = 1.0, 1.0, 2.0, np.deg2rad(30.0)
I1, LC1, IE, LCE = 0.12, 0.5, 0.25, 0.6
A1 = I1 + M1 * LC1**2 + IE + ME * LCE**2 + ME * L1**2
A2 = IE + ME * LCE**2
A3 = ME * L1 * LCE * np.cos(DELTA_E)
A4 = ME * L1 * LCE * np.sin(DELTA_E)


def closed_form_H(q: np.ndarray) -> np.ndarray:
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    h11 = A1 + 2 * A3 * c2 + 2 * A4 * s2
    h12 = A2 + A3 * c2 + A4 * s2
    return np.array([[h11, h12], [h12, A2]])


def closed_form_C(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    h = A3 * np.sin(q[1]) - A4 * np.cos(q[1])
    return np.array([[-h * v[1], -h * (v[0] + v[1])], [h * v[0], 0.0]])


def test_mass_and_coriolis_matrices_equal_the_closed_form(rng):
    model = load_robot("planar2")
    for _ in range(100):
        q = rng.uniform(-np.pi, np.pi, 2)
        v = rng.uniform(-3.0, 3.0, 2)
        np.testing.assert_allclose(model.mass_matrix(q), closed_form_H(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            model.coriolis_matrix(q, v), closed_form_C(q, v), rtol=0, atol=1e-12
        )


def test_the_arm_is_horizontal():
    model = load_robot("planar2")
    np.testing.assert_array_equal(model.gravity(np.array([0.3, -1.2])), np.zeros(2))
