"""F/T conditioning: bias, tool weight and noise removed, contact wrench kept."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from roboctl.estimators import ForceTorqueConditioner

MASS, COM = 0.8, np.array([0.0, 0.01, 0.06])
BIAS = np.array([1.5, -0.7, 3.0, 0.05, -0.02, 0.01])


def raw_reading(rotation, contact, rng=None, noise=0.0):
    """What a wrist sensor reads: contact + tool weight (sensor frame) + bias + noise."""
    weight = MASS * rotation.T @ np.array([0.0, 0.0, -9.81])
    reading = contact + np.concatenate([weight, np.cross(COM, weight)]) + BIAS
    if rng is not None:
        reading = reading + rng.normal(0.0, noise, 6)
    return reading


def test_tool_weight_and_bias_are_removed_in_any_orientation(rng):
    conditioner = ForceTorqueConditioner(tool_mass=MASS, tool_com=COM)
    conditioner.tare(raw_reading(np.eye(3), np.zeros(6)), np.eye(3))
    np.testing.assert_allclose(conditioner.bias, BIAS, atol=1e-12)
    contact = np.array([4.0, -2.0, 10.0, 0.3, 0.1, -0.2])
    for _ in range(20):
        R = pin.exp3(rng.uniform(-np.pi, np.pi, 3))
        np.testing.assert_allclose(
            conditioner.condition(raw_reading(R, contact), R), contact, atol=1e-12
        )


def test_low_pass_cuts_noise_and_keeps_a_steady_contact(rng):
    conditioner = ForceTorqueConditioner(tool_mass=MASS, tool_com=COM, cutoff_hz=10.0)
    conditioner.tare(raw_reading(np.eye(3), np.zeros(6)), np.eye(3))
    contact = np.array([0.0, 0.0, 20.0, 0.0, 0.0, 0.0])
    out = np.array(
        [conditioner.condition(raw_reading(np.eye(3), contact, rng, 0.5), np.eye(3))
         for _ in range(3000)]
    )  # fmt: skip
    settled = out[500:]
    np.testing.assert_allclose(settled.mean(axis=0), contact, atol=0.05)
    # A 2nd-order Butterworth has a noise-equivalent bandwidth of 1.11 f_c: at 1 kHz it keeps
    # √(11.1 / 500) ≈ 0.15 of white noise's standard deviation; 0.3 leaves a 2× margin.
    assert settled.std(axis=0).max() < 0.3 * 0.5
