"""CircleTrajectory: the tool origin stays on the circle; orientation fixed or tangent."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from roboctl.trajectories.cartesian import (
    CartesianTrajectory,
    CircleOrientation,
    CircleTrajectory,
    QuinticScaling,
    TrapezoidalScaling,
)

from .helpers import assert_derivatives_match, random_rotation, smooth_times


def make_circles(seed: int = 11) -> list[CircleTrajectory]:
    rng = np.random.default_rng(seed)
    circles = []
    for orientation in CircleOrientation:
        for sweep, scaling in (
            (1.5 * np.pi, QuinticScaling(2.0)),
            (-np.pi, TrapezoidalScaling(1.5)),
        ):
            circles.append(
                CircleTrajectory(
                    center=rng.uniform(-0.5, 0.5, 3),
                    axis=rng.normal(size=3),
                    radius=0.15,
                    start_angle=0.4,
                    sweep_angle=sweep,
                    scaling=scaling,
                    rotation=random_rotation(rng),
                    orientation=orientation,
                    t_start=0.1,
                )
            )
    return circles


CIRCLES = make_circles()


def ids(circle: CircleTrajectory) -> str:
    return f"{circle.orientation.name}-sweep{circle.sweep_angle:.2f}"


def angle(circle: CircleTrajectory, t: float) -> float:
    return circle.start_angle + circle.scaling.evaluate(t - circle.t_start)[0] * circle.sweep_angle


def kinks(circle: CircleTrajectory) -> tuple[float, ...]:
    if isinstance(circle.scaling, TrapezoidalScaling):
        b = circle.scaling.blend_time
        return (circle.t_start + b, circle.duration - b)
    return ()


@pytest.mark.parametrize("circle", CIRCLES, ids=ids)
def test_position_stays_on_the_circle(circle):
    for t in np.linspace(circle.t_start - 0.1, circle.duration + 0.1, 2001):
        offset = circle.sample(t).pose.translation - circle.center
        # 1e-9 m is the bar; cos/sin and the sums round to ~1e-16 m.
        assert abs(np.linalg.norm(offset) - circle.radius) < 1e-9
        assert abs(offset @ circle.axis) < 1e-9


def test_closed_form_in_the_xy_plane():
    """Axis z, zero angle along x: p = c + r (cos θ, sin θ, 0) with θ = θ₀ + s Δθ."""
    center = np.array([0.3, -0.1, 0.5])
    circle = CircleTrajectory(center, [0, 0, 2.0], 0.2, np.pi / 6, -2 * np.pi, QuinticScaling(1.0))
    for t in np.linspace(0.0, 1.0, 101):
        theta = angle(circle, t)
        expected = center + 0.2 * np.array([np.cos(theta), np.sin(theta), 0.0])
        np.testing.assert_allclose(circle.sample(t).pose.translation, expected, atol=1e-15)
    # A full turn ends where it started.
    np.testing.assert_allclose(
        circle.sample(1.0).pose.translation, circle.sample(0.0).pose.translation, atol=1e-15
    )


def test_reference_direction_sets_the_zero_angle():
    circle = CircleTrajectory(
        np.zeros(3), [1, 0, 0], 0.5, 0.0, 1.0, QuinticScaling(1.0), reference_direction=[1, 0, 1]
    )
    # [1, 0, 1] projected onto the plane x = 0 is +z.
    np.testing.assert_allclose(circle.sample(0.0).pose.translation, [0, 0, 0.5], atol=1e-15)
    # Counter-clockwise about +x turns +z towards −y.
    np.testing.assert_allclose(circle.point(np.pi / 2), [0, -0.5, 0], atol=1e-15)


@pytest.mark.parametrize("circle", CIRCLES, ids=ids)
def test_orientation_law(circle):
    R_start = circle.rotation
    for t in np.linspace(circle.t_start, circle.duration, 201):
        reference = circle.sample(t)
        R = reference.pose.rotation
        if circle.orientation is CircleOrientation.FIXED:
            np.testing.assert_array_equal(R, R_start)
            np.testing.assert_array_equal(reference.twist[3:], np.zeros(3))
        else:
            turned = angle(circle, t) - circle.start_angle
            np.testing.assert_allclose(R @ R_start.T, pin.exp3(turned * circle.axis), atol=1e-12)
            # Seen from the tool, the path's tangent direction never changes.
            tangent = reference.twist[:3] / max(np.linalg.norm(reference.twist[:3]), 1e-300)
            if np.linalg.norm(reference.twist[:3]) > 1e-6:
                start_tangent = np.cross(
                    circle.axis, circle.point(circle.start_angle) - circle.center
                )
                start_tangent *= np.sign(circle.sweep_angle) / np.linalg.norm(start_tangent)
                np.testing.assert_allclose(R.T @ tangent, R_start.T @ start_tangent, atol=1e-9)


@pytest.mark.parametrize("circle", CIRCLES, ids=ids)
def test_twist_and_acceleration_match_finite_differences(circle):
    times = circle.t_start + smooth_times(circle.scaling.duration)
    times = np.array([t for t in times if all(abs(t - k) > 1e-4 for k in kinks(circle))])
    assert_derivatives_match(circle, times)


@pytest.mark.parametrize("circle", CIRCLES, ids=ids)
def test_boundaries_are_exact_and_at_rest(circle):
    for t, theta in (
        (circle.t_start, circle.start_angle),
        (circle.duration, circle.start_angle + circle.sweep_angle),
    ):
        reference = circle.sample(t)
        np.testing.assert_allclose(reference.pose.translation, circle.point(theta), atol=1e-15)
        np.testing.assert_array_equal(reference.twist, np.zeros(6))
        np.testing.assert_array_equal(reference.acceleration, np.zeros(6))
    np.testing.assert_array_equal(circle.sample(circle.t_start - 1).pose.rotation, circle.rotation)


def test_is_a_cartesian_trajectory():
    assert isinstance(CIRCLES[0], CartesianTrajectory)
    assert CIRCLES[0].duration == pytest.approx(2.1)


def test_bad_arguments():
    scaling = QuinticScaling(1.0)
    with pytest.raises(ValueError, match="axis must be a non-zero"):
        CircleTrajectory(np.zeros(3), np.zeros(3), 0.1, 0.0, 1.0, scaling)
    with pytest.raises(ValueError, match="radius must be a positive"):
        CircleTrajectory(np.zeros(3), [0, 0, 1], 0.0, 0.0, 1.0, scaling)
    with pytest.raises(ValueError, match="reference_direction is parallel to axis"):
        CircleTrajectory(
            np.zeros(3), [0, 0, 1], 0.1, 0.0, 1.0, scaling, reference_direction=[0, 0, 3]
        )
    with pytest.raises(ValueError, match=r"center has shape \(2,\), expected \(3,\)"):
        CircleTrajectory(np.zeros(2), [0, 0, 1], 0.1, 0.0, 1.0, scaling)
    with pytest.raises(ValueError, match="rotation is not a rotation matrix"):
        CircleTrajectory(np.zeros(3), [0, 0, 1], 0.1, 0.0, 1.0, scaling, rotation=2 * np.eye(3))
    with pytest.raises(ValueError, match="orientation must be a CircleOrientation"):
        CircleTrajectory(np.zeros(3), [0, 0, 1], 0.1, 0.0, 1.0, scaling, orientation="tangent")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="sweep_angle must be a finite"):
        CircleTrajectory(np.zeros(3), [0, 0, 1], 0.1, 0.0, np.nan, scaling)
