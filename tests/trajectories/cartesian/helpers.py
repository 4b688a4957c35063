"""Finite-difference checks shared by the Cartesian trajectory tests."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from roboctl.trajectories.cartesian import CartesianTrajectory

# Central differences with h = 1e-5 s on motions of ~1 s over ~1 m / ~1 rad: truncation error
# h² |x'''| / 6 ≲ 1e-9 and round-off ε |x| / h ≈ 1e-11, so 1e-7 has two orders of margin.
STEP = 1e-5
FD_TOLERANCE = 1e-7


def random_rotation(rng: np.random.Generator, angle: float | None = None) -> np.ndarray:
    """A rotation about a random axis, by ``angle`` [rad] (random in [0, π) if ``None``)."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return pin.exp3(axis * (rng.uniform(0, np.pi) if angle is None else angle))


def random_pose(rng: np.random.Generator, angle: float | None = None) -> pin.SE3:
    """A pose with a random translation in a 1 m cube and a random rotation."""
    return pin.SE3(random_rotation(rng, angle), rng.uniform(-0.5, 0.5, 3))


def finite_difference_twist(trajectory: CartesianTrajectory, t: float) -> np.ndarray:
    """World-aligned twist [m/s, rad/s] from the poses at ``t ± h``, via the log map."""
    before, after = trajectory.sample(t - STEP).pose, trajectory.sample(t + STEP).pose
    linear = (after.translation - before.translation) / (2 * STEP)
    angular = pin.log3(after.rotation @ before.rotation.T) / (2 * STEP)
    return np.concatenate([linear, angular])


def finite_difference_acceleration(trajectory: CartesianTrajectory, t: float) -> np.ndarray:
    """Classical acceleration [m/s², rad/s²] from the twists at ``t ± h``."""
    before, after = trajectory.sample(t - STEP).twist, trajectory.sample(t + STEP).twist
    return (after - before) / (2 * STEP)


def assert_derivatives_match(trajectory: CartesianTrajectory, times: np.ndarray) -> None:
    """The twist and acceleration at ``times`` equal finite differences of the pose/twist."""
    for t in times:
        reference = trajectory.sample(t)
        np.testing.assert_allclose(
            reference.twist, finite_difference_twist(trajectory, t), atol=FD_TOLERANCE
        )
        np.testing.assert_allclose(
            reference.acceleration,
            finite_difference_acceleration(trajectory, t),
            atol=10 * FD_TOLERANCE,  # one more difference: jerk ≲ 1e2 m/s³ ⇒ h²·jerk'/6 ≲ 1e-8
        )


def smooth_times(duration: float, kinks: tuple[float, ...] = (), count: int = 41) -> np.ndarray:
    """Times inside (0, duration) at least 10 h away from the scaling's acceleration kinks,
    where finite differences of the acceleration are not meant to agree."""
    times = np.linspace(0.01 * duration, 0.99 * duration, count)
    for kink in kinks:
        times = times[np.abs(times - kink) > 10 * STEP]
    return times
