"""Checks shared by the joint-trajectory tests (not a test module itself)."""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np
from hypothesis import event

from roboctl.errors import TrajectoryLimitViolation
from roboctl.models.limits import JointLimits
from roboctl.trajectories._limit_check import LIMIT_TOLERANCE
from roboctl.trajectories.trajectory import Trajectory

# Central differences with h = 1e-5 s: the truncation error is h²/6 |f'''| ≈ 2e-11 |f'''| and
# the rounding error ε |f| / h ≈ 2e-11 |f| for |f| ~ 1; both are far below the 1e-6 asked for
# the trajectories tested here (|f'''| ≲ 10³), and a wrong derivative is off by O(1).
FD_STEP = 1e-5
FD_TOLERANCE = 1e-6
# Boundary values are set by construction; only floating-point rounding separates them.
BOUNDARY_TOLERANCE = 1e-12


def sampled(trajectory: Trajectory, times: Iterable[float]) -> tuple[np.ndarray, ...]:
    """q, v, a stacked over ``times`` (rows: times)."""
    refs = [trajectory.sample(float(t)) for t in times]
    return tuple(np.array([getattr(r, name) for r in refs]) for name in ("q", "v", "a"))


def assert_derivatives_match_finite_differences(
    trajectory: Trajectory, times: Iterable[float]
) -> None:
    """v ≈ dq/dt and a ≈ dv/dt by central differences, at ``times`` (kept off any kink)."""
    h = FD_STEP
    for t in times:
        before, now, after = (
            trajectory.sample(t - h),
            trajectory.sample(t),
            trajectory.sample(t + h),
        )
        np.testing.assert_allclose(now.v, (after.q - before.q) / (2 * h), rtol=0, atol=FD_TOLERANCE)
        np.testing.assert_allclose(now.a, (after.v - before.v) / (2 * h), rtol=0, atol=FD_TOLERANCE)


def away_from(times: np.ndarray, kinks: Iterable[float], distance: float) -> np.ndarray:
    """The entries of ``times`` farther than ``distance`` from every kink."""
    kinks = np.asarray(list(kinks), dtype=float)
    if kinks.size == 0:
        return times
    return times[np.min(np.abs(times[:, None] - kinks[None, :]), axis=1) > distance]


def slack(bound: np.ndarray) -> np.ndarray:
    """The rounding slack the limit check grants (LIMIT_TOLERANCE, relative)."""
    return LIMIT_TOLERANCE * np.maximum(np.where(np.isfinite(bound), np.abs(bound), 0.0), 1.0)


def assert_within(limits: JointLimits, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
    """Every sampled row obeys ``limits`` up to the check's rounding slack."""
    low, high = limits.position_min, limits.position_max
    assert (q >= low - slack(low)).all(), "a sample is below a position limit"
    assert (q <= high + slack(high)).all(), "a sample is above a position limit"
    vmax, amax = limits.velocity_max, limits.acceleration_max
    assert (np.abs(v) <= vmax + slack(vmax)).all(), "a sample breaks a velocity limit"
    assert (np.abs(a) <= amax + slack(amax)).all(), "a sample breaks an acceleration limit"


def assert_refused_or_within_limits(
    build: Callable[[JointLimits | None], Trajectory],
    limits: JointLimits,
    times: np.ndarray,
) -> bool:
    """Either ``build(limits)`` refuses, with a witness that is real, or no sample of the
    trajectory at ``times`` breaks ``limits``. Returns whether it refused.

    The witness: the unchecked trajectory really takes the reported value at the reported
    time, and that value really lies beyond the reported limit — so the check neither lets a
    violation through nor invents one.
    """
    unchecked = build(None)
    refusal: TrajectoryLimitViolation | None = None
    try:
        build(limits)
    except TrajectoryLimitViolation as error:
        refusal = error
    if refusal is None:
        assert_within(limits, *sampled(unchecked, times))
        event("accepted")
        return False
    ref = unchecked.sample(refusal.t)
    actual = {"position": ref.q, "velocity": ref.v, "acceleration": ref.a}[refusal.quantity]
    j = refusal.joint
    value = actual[j]
    assert abs(value - refusal.value) <= 1e-9 * max(1.0, abs(refusal.value))
    if refusal.quantity == "position":
        assert refusal.limit in (limits.position_min[j], limits.position_max[j])
        assert not (limits.position_min[j] <= value <= limits.position_max[j])
    else:
        table = limits.velocity_max if refusal.quantity == "velocity" else limits.acceleration_max
        assert refusal.limit == table[j]
        assert abs(value) > refusal.limit
    event("refused")
    return True


def random_limits(
    rng: np.random.Generator, q_centre: np.ndarray, scale: float = 1.0
) -> JointLimits:
    """Limits around ``q_centre`` of random, sometimes binding, size (some infinite);
    ``scale`` multiplies every range."""
    n = q_centre.size
    half_range = scale * rng.uniform(0.2, 2.0, n)
    velocity = scale * rng.uniform(0.3, 3.0, n)
    acceleration = scale * rng.uniform(0.5, 10.0, n)
    velocity[rng.random(n) < 0.15] = np.inf
    acceleration[rng.random(n) < 0.15] = np.inf
    inf = np.full(n, np.inf)
    return JointLimits(
        position_min=q_centre - half_range * rng.uniform(0.5, 1.5, n),
        position_max=q_centre + half_range * rng.uniform(0.5, 1.5, n),
        velocity_max=velocity,
        torque_max=inf,
        acceleration_max=acceleration,
        jerk_max=inf,
        torque_rate_max=inf,
    )
