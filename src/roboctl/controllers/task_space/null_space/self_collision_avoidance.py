"""Self-collision avoidance: repulsion between link capsules that come close."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from roboctl.controllers.gains import _positive_number
from roboctl.controllers.task_space.null_space.capsule import Capsule, segment_closest_points
from roboctl.models.robot_model import DynamicsTerms, RobotModel
from roboctl.types import FloatArray, RobotState, TaskReference

# Distances are floored here [m] so the barrier stays finite if capsules do interpenetrate.
_SMALLEST_DISTANCE = 1e-3


class CapsuleDistances(NamedTuple):
    """Distances between the checked capsule pairs at one configuration.

    Attributes:
        distance: Surface-to-surface distance per pair [m], (k,); negative when they overlap.
        point_a: Closest point on the first capsule's axis [m], world frame, (k, 3).
        point_b: Closest point on the second capsule's axis [m], world frame, (k, 3).
        normal: Unit vector from ``point_b`` to ``point_a`` [-], world frame, (k, 3).
    """

    distance: FloatArray
    point_a: FloatArray
    point_b: FloatArray
    normal: FloatArray


class SelfCollisionAvoidance:
    """Pushes pairs of link capsules apart once their distance drops below ``activation``.

    For a pair at distance ``d < d₀`` (``d₀ = activation``) with closest axis points ``a``,
    ``b`` and unit normal ``n = (a − b)/|a − b|``, ``ḋ = nᵀ (J_a − J_b) q̇`` where ``J_a``,
    ``J_b`` are the translational Jacobians of the points (world frame, each moving with its
    link), so ``∂d/∂q = (J_a − J_b)ᵀ n``. The task applies the repulsive generalised force
    ``τ₀ = Σ f (J_a − J_b)ᵀ n`` with ``f = k (1/d − 1/d₀) − c (1 − d/d₀) min(ḋ, 0)``: a
    barrier that vanishes at ``d₀`` and grows without bound at contact, plus damping of the
    approach only. ``(J_a − J_b)ᵀ n`` is formed without the point Jacobians, as
    ``J_fᵀ [n; r × n]`` from each link frame's world-aligned Jacobian ``J_f`` and the
    point's offset ``r`` from that frame's origin.

    Distances are computed here (segment–segment closest points, vectorised over the pairs);
    ``coal``, Pinocchio's collision library, is the cross-check in the tests.

    Args:
        model: The robot model; every capsule's frame must be one of its frames.
        capsules: The link capsules (e.g. :data:`PANDA_CAPSULES`, an approximation).
        pairs: Index pairs into ``capsules`` to check; default every pair of capsules on
            links that are neither the same nor adjacent (parent joints two or more apart)
            and that are farther than ``activation`` apart at ``model.home`` (housings that
            touch in the nominal pose are the ones the geometry does not describe well).
        activation: ``d₀`` [m], positive.
        stiffness: ``k`` [N·m] of the barrier (``f = k/d`` [N] near contact), positive.
        damping: ``c`` [N·s/m] on the approach speed at contact, non-negative.
        max_force: Cap [N] on ``f`` per pair.
    """

    def __init__(
        self,
        model: RobotModel,
        capsules: Sequence[Capsule],
        *,
        pairs: Sequence[tuple[int, int]] | None = None,
        activation: float = 0.08,
        stiffness: float = 2.0,
        damping: float = 40.0,
        max_force: float = 300.0,
    ) -> None:
        if not capsules:
            raise ValueError("capsules is empty; pass at least two Capsule(frame, ...)")
        for capsule in capsules:
            model.frame_id(capsule.frame)
            _positive_number("radius", capsule.radius)
        self.capsules = tuple(capsules)
        self.activation = _positive_number("activation", activation)
        self.stiffness = _positive_number("stiffness", stiffness)
        self.damping = _positive_number("damping", damping, allow_zero=True)
        self.max_force = _positive_number("max_force", max_force)
        self._dof = model.dof
        self._frames = tuple(dict.fromkeys(c.frame for c in self.capsules))
        frame_index = {frame: i for i, frame in enumerate(self._frames)}
        self._capsule_frame = np.array([frame_index[c.frame] for c in self.capsules])
        self._start = np.array([c.start for c in self.capsules], dtype=float)
        self._end = np.array([c.end for c in self.capsules], dtype=float)
        self._radius = np.array([c.radius for c in self.capsules], dtype=float)
        self._ends_local = np.stack([self._start, self._end], axis=2)  # (k, 3, 2)
        self._zero_jacobian = np.zeros((6, model.dof))
        self._fixed = tuple(
            model.pinocchio_model.frames[model.frame_id(f)].parentJoint == 0 for f in self._frames
        )
        if pairs is None:
            pairs = self._default_pairs(model)
        self.pairs = tuple((int(i), int(j)) for i, j in pairs)
        count = len(self.capsules)
        for i, j in self.pairs:
            if not (0 <= i < count and 0 <= j < count and i != j):
                raise ValueError(
                    f"capsule pair ({i}, {j}) is not two different indices in 0..{count - 1}; "
                    "pairs index into capsules"
                )
        self._a = np.array([i for i, _ in self.pairs], dtype=int)
        self._b = np.array([j for _, j in self.pairs], dtype=int)

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self._dof

    def distances(self, terms: DynamicsTerms) -> CapsuleDistances:
        """Distances of the checked pairs at ``terms``' configuration."""
        poses = [terms.frame_pose(frame) for frame in self._frames]
        # Both end points of every capsule in one batched product: (k, 3, 3) @ (k, 3, 2).
        rotations = np.array([pose.rotation for pose in poses])[self._capsule_frame]
        origins = np.array([pose.translation for pose in poses])[self._capsule_frame]
        ends_world = rotations @ self._ends_local + origins[:, :, None]
        starts, ends = ends_world[:, :, 0], ends_world[:, :, 1]
        a, b = self._a, self._b
        point_a, point_b = segment_closest_points(starts[a], ends[a], starts[b], ends[b])
        offset = point_a - point_b
        axis_distance = np.sqrt(np.einsum("ij,ij->i", offset, offset))
        normal = offset / np.maximum(axis_distance, 1e-12)[:, None]
        distance = axis_distance - self._radius[a] - self._radius[b]
        return CapsuleDistances(distance, point_a, point_b, normal)

    def torque(self, terms: DynamicsTerms, state: RobotState, ref: TaskReference) -> FloatArray:
        """Repulsive torque [N·m] of the pairs closer than ``activation``; zero otherwise."""
        result = self.distances(terms)
        tau = np.zeros(self._dof)
        close = np.flatnonzero(result.distance < self.activation)
        if close.size == 0:
            return tau
        inverse_activation = 1.0 / self.activation
        for k in close:
            gradient = self._distance_gradient(
                terms,
                int(self._a[k]),
                int(self._b[k]),
                result.point_a[k],
                result.point_b[k],
                result.normal[k],
            )
            d = max(float(result.distance[k]), _SMALLEST_DISTANCE)
            approach = min(float(gradient @ state.v), 0.0)
            force = self.stiffness * (1.0 / d - inverse_activation)
            force -= self.damping * (1.0 - d * inverse_activation) * approach
            tau += min(force, self.max_force) * gradient
        return tau

    def _distance_gradient(
        self,
        terms: DynamicsTerms,
        a: int,
        b: int,
        point_a: FloatArray,
        point_b: FloatArray,
        normal: FloatArray,
    ) -> FloatArray:
        """``(J_a − J_b)ᵀ n`` (n,) [m/rad]: how the pair's distance changes per joint."""
        return self._point_gradient(terms, a, point_a, normal) - self._point_gradient(
            terms, b, point_b, normal
        )

    def _point_gradient(
        self, terms: DynamicsTerms, capsule: int, point: FloatArray, normal: FloatArray
    ) -> FloatArray:
        """``J_pᵀ n`` for a point moving with ``capsule``'s frame: ``J_fᵀ [n; r × n]``."""
        index = int(self._capsule_frame[capsule])
        if self._fixed[index]:
            zero: FloatArray = self._zero_jacobian[0]
            return zero
        frame = self._frames[index]
        r = point - terms.frame_pose(frame).translation
        J = terms.frame_jacobian_world(frame)
        moment = np.array(
            [
                r[1] * normal[2] - r[2] * normal[1],
                r[2] * normal[0] - r[0] * normal[2],
                r[0] * normal[1] - r[1] * normal[0],
            ]
        )
        gradient: FloatArray = J[:3].T @ normal + J[3:].T @ moment
        return gradient

    def _default_pairs(self, model: RobotModel) -> list[tuple[int, int]]:
        """Pairs on links two or more joints apart, not already within activation at home."""
        joints = [
            model.pinocchio_model.frames[model.frame_id(c.frame)].parentJoint for c in self.capsules
        ]
        candidates = [
            (i, j)
            for i in range(len(self.capsules))
            for j in range(i + 1, len(self.capsules))
            if abs(joints[i] - joints[j]) >= 2
        ]
        self._a = np.array([i for i, _ in candidates], dtype=int)
        self._b = np.array([j for _, j in candidates], dtype=int)
        at_home = self.distances(model.at(model.home)).distance
        return [pair for pair, d in zip(candidates, at_home, strict=True) if d > self.activation]
