"""Validation of task-space gain matrices, shared by the impedance and admittance laws."""

from __future__ import annotations

import numpy as np

from roboctl.errors import InvalidGains
from roboctl.types import FloatArray

#: Relative asymmetry ``|A − Aᵀ| / |A|`` above which a gain matrix is rejected.
_SYMMETRY_TOLERANCE = 1e-9


def task_matrix(field: str, value: object, *, positive_definite: bool) -> FloatArray:
    """``value`` as a symmetric (6, 6) gain matrix, or InvalidGains naming ``field``.

    A scalar means that value on every axis, a (6,) vector the diagonal (linear axes first),
    a (6, 6) array the full matrix. The matrix must be symmetric and positive definite
    (``positive_definite``) or positive semi-definite.
    """
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidGains(
            field, f"must be a number, a (6,) or a (6, 6) array, got {value!r}"
        ) from None
    if array.ndim == 0:
        array = np.full(6, float(array))
    if array.shape == (6,):
        array = np.diag(array)
    if array.shape != (6, 6):
        raise InvalidGains(
            field, f"must be a scalar, a (6,) or a (6, 6) array, got shape {array.shape}"
        )
    if not np.isfinite(array).all():
        raise InvalidGains(field, f"must be finite, got {array.tolist()}")
    scale = max(float(np.abs(array).max()), 1e-300)
    if np.abs(array - array.T).max() > _SYMMETRY_TOLERANCE * scale:
        raise InvalidGains(field, "must be a symmetric matrix; pass (K + Kᵀ) / 2")
    array = 0.5 * (array + array.T)
    smallest = float(np.linalg.eigvalsh(array)[0])
    if positive_definite and not smallest > 0:
        raise InvalidGains(field, f"must be positive definite, smallest eigenvalue {smallest:.3g}")
    if not positive_definite and smallest < -_SYMMETRY_TOLERANCE * scale:
        raise InvalidGains(
            field, f"must be positive semi-definite, smallest eigenvalue {smallest:.3g}"
        )
    result: FloatArray = array
    return result


def critical_damping(stiffness: FloatArray, inertia: FloatArray, ratio: float) -> FloatArray:
    """``D = 2ζ Λ^½ (Λ^-½ K Λ^-½)^½ Λ^½``: the damping that gives every mode of
    ``Λ ë + D ė + K e = 0`` the damping ratio ``ζ`` (K and Λ symmetric, Λ positive
    semi-definite; for diagonal K and Λ it is ``2ζ √(K_ii Λ_ii)`` axis by axis)."""
    values, vectors = np.linalg.eigh(inertia)
    # A damped Λ of an arm with fewer than 6 joints is singular along the directions the tool
    # cannot move; a floor keeps the roots finite and gives those directions ≈ no damping.
    values = np.maximum(values, 1e-12 * max(float(values[-1]), 1e-300))
    root = (vectors * np.sqrt(values)) @ vectors.T
    inverse_root = (vectors / np.sqrt(values)) @ vectors.T
    normalised = inverse_root @ stiffness @ inverse_root
    n_values, n_vectors = np.linalg.eigh(0.5 * (normalised + normalised.T))
    frequencies = (n_vectors * np.sqrt(np.maximum(n_values, 0.0))) @ n_vectors.T
    damping: FloatArray = 2.0 * ratio * root @ frequencies @ root
    return 0.5 * (damping + damping.T)
