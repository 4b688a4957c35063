"""Collision capsules fixed to robot links, approximate ones for the Panda, and the closest
points between two sets of segments (the core of capsule–capsule distances)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from roboctl.types import FloatArray


class Capsule(NamedTuple):
    """A capsule (a segment swept by a sphere) rigidly attached to a frame of the robot.

    Attributes:
        frame: Name of the model frame the capsule moves with (``"universe"`` for the world).
        start: First end point of the axis [m], in ``frame``'s coordinates.
        end: Second end point of the axis [m], in ``frame``'s coordinates.
        radius: Radius [m], positive.
    """

    frame: str
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    radius: float


# Approximations of the real Panda link geometry (Franka's meshes are not in roboctl's model),
# written from the modified-DH kinematics: each capsule follows the link's housing from one
# joint towards the next, in the link's own frame (the DH frame ``link<i>``), with radii close
# to the housings' (≈ 6–9 cm). They are conservative enough to keep links apart, not a
# substitute for mesh collision checking.
PANDA_CAPSULES: tuple[Capsule, ...] = (
    # Base (link0, fixed): the column under joint 1, up to the shoulder housing.
    Capsule("universe", (0.0, 0.0, 0.03), (0.0, 0.0, 0.15), 0.09),
    # Shoulder column, rotating with joint 1 (frame at z = 0.333 m).
    Capsule("link1", (0.0, 0.0, -0.18), (0.0, 0.0, -0.06), 0.07),
    # Upper arm: from joint 2 along −y₂ towards joint 3 (0.316 m away).
    Capsule("link2", (0.0, 0.0, 0.0), (0.0, -0.24, 0.0), 0.065),
    # Elbow housing before joint 4: along −z₃ down the upper arm, out to the 0.0825 m offset.
    Capsule("link3", (0.0, 0.0, -0.08), (0.0825, 0.0, 0.0), 0.06),
    # Elbow housing after joint 4, towards the forearm (joint 5 is at (−0.0825, 0.384, 0)).
    Capsule("link4", (0.0, 0.0, 0.0), (-0.0825, 0.10, 0.0), 0.06),
    # Forearm: along −z₅ from the wrist centre back towards the elbow.
    Capsule("link5", (0.0, 0.0, -0.25), (0.0, 0.0, -0.03), 0.055),
    # Wrist housing: from the wrist centre out to joint 7 (0.088 m along x₆).
    Capsule("link6", (0.0, 0.0, -0.02), (0.088, 0.0, 0.0), 0.055),
    # Flange: along z₇ to the tool flange (0.107 m).
    Capsule("link7", (0.0, 0.0, 0.0), (0.0, 0.0, 0.107), 0.05),
)


def segment_closest_points(
    a0: FloatArray, a1: FloatArray, b0: FloatArray, b1: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Closest points between segments ``[a0, a1]`` and ``[b0, b1]``, for k pairs at once.

    Ericson, *Real-Time Collision Detection* (2005), §5.1.9, vectorised: the parameters are
    clamped to [0, 1] in the order that keeps the result exact for parallel and degenerate
    (point) segments.

    Args:
        a0: First end points of the first segments [m], shape (k, 3).
        a1: Second end points of the first segments [m], shape (k, 3).
        b0: First end points of the second segments [m], shape (k, 3).
        b1: Second end points of the second segments [m], shape (k, 3).

    Returns:
        The closest points on the first and on the second segments [m], each (k, 3).
    """
    d1 = a1 - a0
    d2 = b1 - b0
    r = a0 - b0
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    b = np.einsum("ij,ij->i", d1, d2)
    c = np.einsum("ij,ij->i", d1, r)
    f = np.einsum("ij,ij->i", d2, r)
    tiny = 1e-12
    a_safe = np.maximum(a, tiny)
    e_safe = np.maximum(e, tiny)
    denominator = a * e - b * b  # ≥ 0 (Cauchy–Schwarz); zero for parallel segments
    parallel = denominator <= tiny * np.maximum(a * e, tiny)
    # General case: the closest points of the two lines, s clamped to the first segment
    # (any s is right for parallel segments: take 0), then t for that s.
    s = np.where(parallel, 0.0, (b * f - c * e) / np.where(parallel, 1.0, denominator))
    s = _unit_interval(s)
    t = (b * s + f) / e_safe
    # t off the second segment: clamp it and take the s closest to that end point.
    s = np.where(t < 0.0, _unit_interval(-c / a_safe), s)
    s = np.where(t > 1.0, _unit_interval((b - c) / a_safe), s)
    t = _unit_interval(t)
    # Degenerate segments (points): the second a point -> t = 0; the first -> s = 0.
    point_b = e <= tiny
    t = np.where(point_b, 0.0, t)
    s = np.where(point_b & (a > tiny), _unit_interval(-c / a_safe), s)
    point_a = a <= tiny
    s = np.where(point_a, 0.0, s)
    t = np.where(point_a & ~point_b, _unit_interval(f / e_safe), t)
    return a0 + s[:, None] * d1, b0 + t[:, None] * d2


def _unit_interval(x: FloatArray) -> FloatArray:
    """``x`` clamped to [0, 1] (minimum/maximum: faster than np.clip on small arrays)."""
    return np.minimum(np.maximum(x, 0.0), 1.0)
