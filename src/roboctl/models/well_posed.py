"""Checks that a robot model is well-posed: its forward dynamics have a unique solution.

Zero masses and singular link inertias are legal in URDF, MJCF, DH tables and Pinocchio, and
common in published tables (the PUMA 560's first link has no mass and an inertia about its
joint axis only). What must hold is that the joint-space inertia ``M(q)`` (armature included)
is positive definite, so that ``M q̈ = τ - b`` can be solved: a joint whose subtree carries no
inertia about its axis and no armature makes ``M`` singular, and every law and plant that
inverts ``M`` then fails, far from the file that caused it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from roboctl.errors import RobotDescriptionError
from roboctl.types import FloatArray

# M(q) is refused when its condition number exceeds 1e12: a solve of M q̈ = τ then keeps
# fewer than 4 of double precision's 16 digits, and a zero pivot (the usual cause, a massless
# leaf) reads as ~1e-17 of the largest eigenvalue, far below. A real small link — 1 g, 1e-8
# kg·m² about its axis on an arm whose M is ~10 kg·m² — sits at 1e-9 and passes.
_SINGULAR_RTOL = 1e-12
# Limits beyond this are "none" (Pinocchio writes ±DBL_MAX); sampled over ±π instead.
_NO_LIMIT = 1e300


def check_mass_matrix(model: pin.Model, name: str, *, samples: int = 8, seed: int = 0) -> None:
    """Raise unless ``M(q)`` is positive definite at ``q = 0`` and ``samples`` random ``q``.

    The random configurations lie within the joint limits (±π where a joint is unbounded) and
    are drawn from ``seed``, so the check is deterministic. About 0.2 ms for a 7-joint arm.

    ``det M(q)`` is analytic in ``q``, so it vanishes either everywhere (a joint whose subtree
    has no inertia about its axis: the file lacks mass, inertia or armature) or on a set of
    postures of measure zero, which random samples miss but ``q = 0`` may sit on (massless
    links whose joint axes line up there). The message says which: both are refused, since
    the forward dynamics have no solution where ``M`` is singular; armature cures either.

    Args:
        model: The Pinocchio model; ``M`` comes from ``pin.crba`` (armature included).
        name: The robot or file the model came from, for the message.
        samples: Random configurations checked besides ``q = 0``.
        seed: Seed of the random configurations.

    Raises:
        RobotDescriptionError: One line naming the joint (and its link) along which ``M`` is
            singular or indefinite, and how to fix it.
    """
    if model.nv == 0:
        return
    data = model.createData()
    configurations = [pin.neutral(model), *_random_configurations(model, samples, seed)]
    M = np.empty((len(configurations), model.nv, model.nv))
    for k, q in enumerate(configurations):
        M[k] = pin.crba(model, data, q)  # only the upper triangle is guaranteed: UPLO="U"
    if not np.isfinite(M).all():
        raise RobotDescriptionError(
            f"{name}: the joint-space inertia M(q) has non-finite entries; check the masses, "
            "inertias and armature of the robot's links for NaN or infinite values"
        )
    eigenvalues = np.linalg.eigvalsh(M, UPLO="U")  # ascending, one row per configuration
    smallest, largest = eigenvalues[:, 0], eigenvalues[:, -1]
    bad = np.flatnonzero(smallest <= _SINGULAR_RTOL * np.maximum(largest, 0.0))
    if bad.size == 0:
        return
    k = int(bad[0])
    _, vectors = np.linalg.eigh(M[k], UPLO="U")
    joint_id = _joint_along(model, vectors[:, 0])
    joint = model.names[joint_id]
    link = _child_link(model, joint_id)
    where = "q = 0" if k == 0 else f"q = {_compact(configurations[k])}"
    values = f"smallest eigenvalue {smallest[k]:.3g}, largest {largest[k]:.3g}"
    if smallest[k] < -_SINGULAR_RTOL * largest[k]:
        raise RobotDescriptionError(
            f"{name}: the joint-space inertia M(q) is not positive definite at {where} "
            f"({values}), along joint {joint!r}; check the inertia of link {link!r} and the "
            "links beyond it: each must be positive semi-definite"
        )
    if len(configurations) > 1:
        # det M(q) is analytic in q: singular at every sample means singular everywhere (the
        # file lacks inertia), at some only means a posture where inertia-free links line up.
        where += (
            f" and at all {samples} random postures tried"
            if bad.size == len(configurations)
            else f", though not at {len(configurations) - bad.size} of {samples} random postures"
        )
    raise RobotDescriptionError(
        f"{name}: the joint-space inertia M(q) is singular at {where} ({values}): motion mostly "
        f"of joint {joint!r} meets (almost) no inertia; give link {link!r} mass or inertia "
        f"about its joint axis, or add armature to joint {joint!r}"
    )


def _random_configurations(model: pin.Model, samples: int, seed: int) -> list[FloatArray]:
    """``samples`` configurations within the limits, ±π on unbounded coordinates."""
    neutral = pin.neutral(model)
    lower = model.lowerPositionLimit  # each attribute read copies the vector: read once
    upper = model.upperPositionLimit
    if model.nq == model.nv:  # every joint a vector space (revolute, prismatic): q = v
        low = lower - neutral
        high = upper - neutral
    else:  # limits apply to the vector-space joints; the others get ±π in each direction
        low = np.full(model.nv, -np.pi)
        high = np.full(model.nv, np.pi)
        for joint in model.joints[1:]:
            if joint.nq == joint.nv:
                q_slice = slice(joint.idx_q, joint.idx_q + joint.nq)
                v_slice = slice(joint.idx_v, joint.idx_v + joint.nv)
                low[v_slice] = lower[q_slice] - neutral[q_slice]
                high[v_slice] = upper[q_slice] - neutral[q_slice]
    # Pinocchio's "no limit" is ±DBL_MAX (and MuJoCo-style imports may give ±inf).
    unbounded = ~((np.abs(low) < _NO_LIMIT) & (np.abs(high) < _NO_LIMIT) & (low <= high))
    low[unbounded] = -np.pi
    high[unbounded] = np.pi
    v = np.random.default_rng(seed).uniform(low, high, (samples, model.nv))
    return [pin.integrate(model, neutral, v[k]) for k in range(samples)]


def _joint_along(model: pin.Model, vector: FloatArray) -> int:
    """The joint whose velocities carry most of ``vector``."""
    weights = [
        float(np.sum(vector[j.idx_v : j.idx_v + j.nv] ** 2)) if j.nv else -1.0
        for j in model.joints[1:]
    ]
    return 1 + int(np.argmax(weights))


def _child_link(model: pin.Model, joint_id: int) -> str:
    """The link the joint moves: its first body frame (the joint's own name if none)."""
    for frame in model.frames:
        if frame.parentJoint == joint_id and frame.type == pin.FrameType.BODY:
            return str(frame.name)
    return str(model.names[joint_id])


def _compact(q: FloatArray) -> str:
    return "[" + ", ".join(f"{x:.3g}" for x in q) + "]"
