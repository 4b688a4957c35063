"""Base inertial parameters: the combinations of ``π`` that joint torques can reveal.

The torque regressor ``Y(q, q̇, q̈)`` (n, 10 n) of a serial arm has structurally dependent
columns: some parameters never affect the joint torques (the first body turns about a fixed
axis, so only its inertia about that axis matters), and others act only in fixed linear
combinations (a body's mass and the lever of the next one, regrouped along the chain). No
excitation, however rich, separates them. The *base parameters* ``β = K π`` (b,) are a minimal
set of combinations that can be identified, with ``Y π = Y_b β`` for every ``(q, q̇, q̈)``,
where ``Y_b`` is ``b`` chosen columns of ``Y``.

The structure is found numerically (Gautier, 1991): stack ``Y`` at random states, factor
``W P = Q [R₁ R₂]`` by QR with column pivoting, keep the ``b`` columns whose pivots
``|R_ii|`` exceed ``tolerance · |R_11|``, and regroup the rest with ``K_d = R₁⁻¹ R₂``:
``β = π_independent + K_d π_dependent``. The pivots fall from O(0.1) to O(1e-15) on every
built-in robot (rounding), so any tolerance between, e.g. the default 1e-8, gives the same
split.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from roboctl.errors import DimensionMismatch
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray

IndexArray = NDArray[np.intp]

#: Relative pivot below which a regressor column counts as a combination of the others.
DEFAULT_RANK_TOLERANCE = 1e-8
#: Random states stacked to reveal the structure: 10 n² rows for 10 n columns.
DEFAULT_SAMPLES_PER_JOINT = 10
#: Range of the random joint velocities [rad/s] and accelerations [rad/s²] of the samples.
_SAMPLE_VELOCITY = 2.0
_SAMPLE_ACCELERATION = 5.0


class BaseParameters:
    """The base-parameter structure of a model: which columns of ``Y`` to keep, and how the
    others regroup into them.

    Depends only on the kinematics (which joints, which axes), not on the inertial values,
    so one structure serves the nominal model and any perturbed copy of it.

    Args:
        model: The robot model whose regressor is analysed.
        samples: Random states ``(q, q̇, q̈)`` to stack (default ``10 n``); ``q`` uniform within
            the limits (±π where unlimited), ``q̇`` within ±2 rad/s, ``q̈`` within ±5 rad/s².
        seed: Seed of the random states.
        tolerance: Relative pivot ``|R_ii| / |R_11|`` below which a column is dependent.

    Attributes:
        independent: Indices (b,) into ``π`` of the kept columns, ascending; ``β_i`` is
            ``π[independent[i]]`` plus the regrouped dependent parameters.
        dependent: Indices (10 n − b,) of the other columns, ascending.
        K: Base map (b, 10 n): ``β = K π``.
        pivots: ``|R_ii| / |R_11|`` in pivot order, (10 n,): the gap that decided the rank.
    """

    def __init__(
        self,
        model: RobotModel,
        *,
        samples: int | None = None,
        seed: int = 0,
        tolerance: float = DEFAULT_RANK_TOLERANCE,
    ) -> None:
        n = model.dof
        count = DEFAULT_SAMPLES_PER_JOINT * n if samples is None else int(samples)
        if count < 1:
            raise ValueError(f"samples must be a positive number of states, got {samples}")
        if not (np.isfinite(tolerance) and 0 < tolerance < 1):
            raise ValueError(f"tolerance must be in (0, 1), got {tolerance}")
        rng = np.random.default_rng(seed)
        lo = np.maximum(model.limits.position_min, -np.pi)
        hi = np.minimum(model.limits.position_max, np.pi)
        W = np.vstack(
            [
                model.torque_regressor(
                    rng.uniform(lo, hi),
                    rng.uniform(-_SAMPLE_VELOCITY, _SAMPLE_VELOCITY, n),
                    rng.uniform(-_SAMPLE_ACCELERATION, _SAMPLE_ACCELERATION, n),
                )
                for _ in range(count)
            ]
        )
        _, R, order = scipy.linalg.qr(W, mode="economic", pivoting=True)
        diagonal = np.abs(np.diag(R))
        pivots = np.zeros(W.shape[1])
        pivots[: diagonal.size] = diagonal / diagonal[0]
        rank = int(np.count_nonzero(pivots > tolerance))
        # Dependent columns in terms of the independent ones: W_D = W_B R₁⁻¹ R₂.
        regrouping = scipy.linalg.solve_triangular(R[:rank, :rank], R[:rank, rank:])
        kept, others = order[:rank], order[rank:]
        K = np.zeros((rank, W.shape[1]))
        K[np.arange(rank), kept] = 1.0
        K[:, others] = regrouping
        ascending = np.argsort(kept)
        self.independent: IndexArray = kept[ascending]
        self.dependent: IndexArray = np.sort(others)
        self.K: FloatArray = K[ascending]
        self.pivots: FloatArray = pivots
        self.tolerance = float(tolerance)
        self.dof = n
        # Least-norm inverse of K, for full parameters consistent with a base estimate.
        self._K_pinv: FloatArray = np.asarray(np.linalg.pinv(self.K), dtype=np.float64)

    @property
    def count(self) -> int:
        """Number ``b`` of base parameters."""
        return int(self.independent.size)

    @property
    def full_count(self) -> int:
        """Number ``10 n`` of inertial parameters."""
        return int(self.K.shape[1])

    def reduce(self, Y: FloatArray) -> FloatArray:
        """The base regressor ``Y_b`` (…, b): the kept columns of ``Y`` (…, 10 n)."""
        if Y.shape[-1] != self.full_count:
            raise DimensionMismatch("regressor columns", (self.full_count,), (Y.shape[-1],))
        result: FloatArray = Y[..., self.independent]
        return result

    def of(self, pi: FloatArray) -> FloatArray:
        """Base parameters ``β = K π`` (b,) of the inertial parameters ``π`` (10 n,)."""
        pi = np.asarray(pi, dtype=float)
        if pi.shape != (self.full_count,):
            raise DimensionMismatch("pi", (self.full_count,), pi.shape)
        result: FloatArray = self.K @ pi
        return result

    def full_parameters(self, beta: FloatArray, nominal: FloatArray) -> FloatArray:
        """The inertial parameters closest to ``nominal`` (Euclidean) whose base parameters
        are ``beta``: ``π = π₀ + K⁺ (β − K π₀)``.

        Every such ``π`` gives the same joint torques at every state, so which one is chosen
        only matters for quantities the torques do not determine (e.g. a body's own mass).
        The result is not projected onto physically consistent inertias: a small correction
        of a consistent ``π₀`` stays consistent, a large one may not.

        Args:
            beta: Base parameters (b,).
            nominal: Prior inertial parameters ``π₀`` (10 n,), e.g. the nominal model's.
        """
        beta = np.asarray(beta, dtype=float)
        if beta.shape != (self.count,):
            raise DimensionMismatch("beta", (self.count,), beta.shape)
        nominal = np.asarray(nominal, dtype=float)
        result: FloatArray = nominal + self._K_pinv @ (beta - self.of(nominal))
        return result

    def __repr__(self) -> str:
        return f"BaseParameters(count={self.count}, of={self.full_count})"
