"""Gain sets shared by joint-space laws, and the checks every gain set uses."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roboctl._validation import ArrayLike
from roboctl.errors import InvalidGains
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray

_PD_FIELDS = ("kp", "kd")


@dataclass(frozen=True, kw_only=True)
class PDGains:
    """Diagonal proportional and derivative gains (a scalar is used for every joint).

    The units are the law's: torque units for a law that applies them directly
    (:class:`~roboctl.controllers.joint.pd_gravity.PDGravityController`: build them with
    :meth:`critically_damped`), acceleration units for a law that multiplies them by
    ``M(q)`` (:class:`~roboctl.controllers.joint.computed_torque.ComputedTorqueController`:
    build them with :meth:`from_natural_frequency`).

    Attributes:
        kp: ``Kp`` per joint, positive: [N·m/rad] as torques, [1/s²] as accelerations.
        kd: ``Kd`` per joint, non-negative: [N·m·s/rad] as torques, [1/s] as accelerations.
    """

    kp: FloatArray
    kd: FloatArray

    def __post_init__(self) -> None:
        kp = _gain_vector("kp", self.kp, allow_zero=False)
        kd = _gain_vector("kd", self.kd, allow_zero=True)
        _matching_sizes({"kp": kp, "kd": kd})
        object.__setattr__(self, "kp", kp)
        object.__setattr__(self, "kd", kd)

    def for_dof(self, dof: int) -> PDGains:
        """The gains broadcast to ``dof`` joints; InvalidGains if they do not fit."""
        return PDGains(**_broadcast_fields(self, _PD_FIELDS, dof))

    @classmethod
    def critically_damped(
        cls,
        model: RobotModel,
        *,
        natural_frequency: float = 20.0,
        damping_ratio: float = 1.0,
        q: ArrayLike | None = None,
    ) -> PDGains:
        """Torque-unit gains that give each joint, taken alone, the second-order response
        ``ë + 2ζω ė + ω² e = 0``: ``Kp = ω² Mii`` [N·m/rad], ``Kd = 2 ζ ω Mii``
        [N·m·s/rad] with ``Mii`` the diagonal of the mass matrix at ``q`` (default: the
        model's home pose), lowered where a light coupled mode would move far faster
        (:func:`gain_inertia`).

        Args:
            model: The robot model.
            natural_frequency: ``ω`` [rad/s], positive.
            damping_ratio: ``ζ``, non-negative (1 is critical damping).
            q: Configuration [rad] whose inertia sets the scale.
        """
        omega = _positive_number("natural_frequency", natural_frequency)
        zeta = _positive_number("damping_ratio", damping_ratio, allow_zero=True)
        inertia = gain_inertia(model, q)
        return cls(kp=omega**2 * inertia, kd=2.0 * zeta * omega * inertia)

    @classmethod
    def from_natural_frequency(
        cls, natural_frequency: float, damping_ratio: float = 1.0
    ) -> PDGains:
        """Acceleration-unit gains ``Kp = ω²`` [1/s²], ``Kd = 2ζω`` [1/s], one scalar for
        every joint: under computed torque on an exact model each joint's error obeys
        ``ë + 2ζω ė + ω² e = 0``.

        Args:
            natural_frequency: ``ω`` [rad/s], positive.
            damping_ratio: ``ζ``, non-negative (1 is critical damping).
        """
        omega = _positive_number("natural_frequency", natural_frequency)
        zeta = _positive_number("damping_ratio", damping_ratio, allow_zero=True)
        return cls(kp=np.array([omega**2]), kd=np.array([2.0 * zeta * omega]))


# ------------------------------------------------------------------ helpers for gain sets
# Shared by every gain set, here and next to the laws (pid.py, sliding_mode.py, adaptive.py,
# hinf.py, ...): they all validate, broadcast and scale the same way.


def _gain_vector(field: str, value: ArrayLike, *, allow_zero: bool) -> FloatArray:
    """``value`` as a 1-D float vector, or InvalidGains unless it is finite and positive
    (or non-negative with ``allow_zero``)."""
    array = np.atleast_1d(np.asarray(value, dtype=float))
    if array.ndim != 1 or array.size == 0:
        raise InvalidGains(field, f"must be a scalar or a 1-D array, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise InvalidGains(field, f"must be finite, got {array.tolist()}")
    if (array < 0).any() or (not allow_zero and (array == 0).any()):
        sign = "non-negative" if allow_zero else "positive"
        raise InvalidGains(field, f"must be {sign}, got {array.tolist()}")
    return array


def _matching_sizes(vectors: dict[str, FloatArray]) -> None:
    """InvalidGains unless every vector has one entry or the same number ``n`` of entries."""
    sizes = {name: vector.size for name, vector in vectors.items() if vector.size != 1}
    if len(set(sizes.values())) > 1:
        first, *others = sizes.items()
        name, size = next((n, s) for n, s in others if s != first[1])
        raise InvalidGains(name, f"has {size} entries but {first[0]} has {first[1]}")


def _broadcast(field: str, vector: FloatArray, dof: int) -> FloatArray:
    """``vector`` (1 or ``dof`` entries) repeated to ``dof`` joints, or InvalidGains."""
    if vector.size not in (1, dof):
        raise InvalidGains(field, f"has {vector.size} entries for a robot with {dof} joints")
    return np.broadcast_to(vector, dof).copy()


def _broadcast_fields(gains: object, names: tuple[str, ...], dof: int) -> dict[str, FloatArray]:
    """The vector fields ``names`` of ``gains`` repeated to ``dof`` joints, ready to rebuild
    the gain set; InvalidGains naming the first field whose length is neither 1 nor ``dof``."""
    return {name: _broadcast(name, getattr(gains, name), dof) for name in names}


def _bounded_number(
    field: str, value: float, *, above: float, below: float = math.inf, inclusive: bool = False
) -> float:
    """``value`` as a float, or InvalidGains unless it is finite and ``above < value <
    below`` (``above ≤ value`` with ``inclusive``)."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidGains(field, f"must be a number, got {value!r}") from None
    low_ok = number >= above if inclusive else number > above
    if not (math.isfinite(number) and low_ok and number < below):
        if above == 0 and below == math.inf:
            wanted = "a finite non-negative number" if inclusive else "a finite positive number"
        elif below == math.inf:
            wanted = f"finite and {'≥' if inclusive else '>'} {above:g}"
        else:
            wanted = f"finite and in {'[' if inclusive else '('}{above:g}, {below:g})"
        raise InvalidGains(field, f"must be {wanted}, got {value!r}")
    return number


def _positive_number(field: str, value: float, *, allow_zero: bool = False) -> float:
    """``value`` as a float, or InvalidGains unless it is finite and positive (or zero)."""
    return _bounded_number(field, value, above=0.0, inclusive=allow_zero)


#: How much faster than one joint alone any coupled mode of the arm may move under gains
#: scaled by :func:`gain_inertia`. On the built-in arms the diagonal of ``M`` stays within
#: it (the panda's fastest mode is 2.2×, the iiwa's 13.6×). At the default ``ω = 20`` rad/s
#: a PD's fastest pole is then at most ``2ζω·16 = 640`` rad/s, 0.64 of the 1 kHz sampling
#: limit's 2 (explicit update: ``dt·λ(M⁻¹Kd) < 2``).
MODE_SPEED_UP_MAX = 16.0


def gain_inertia(model: RobotModel, q: ArrayLike | None = None) -> FloatArray:
    """The per-joint inertia [kg·m² or kg] that scales torque gains at ``q`` (default: home):
    ``diag M(q)``, lowered on the joints of any coupled mode that would move more than
    :data:`MODE_SPEED_UP_MAX` times faster than one joint alone.

    Gains ``K = k·D`` with a diagonal ``D`` act on the arm's modes, the generalised
    eigenvectors of ``(D, M)``: mode ``j`` sees ``k·λⱼ`` (:func:`mode_speed_ups`). With
    ``D = diag M`` one joint alone sees ``k``, but two joints in line that turn against each
    other move almost nothing (the xArm7 at its home, joints 1 and 3 in line: ``λ = 101``),
    so that mode is driven a hundred times faster and a loop sampled at 1 kHz goes unstable.
    The scale is then ``Dᵢ = min(Mᵢᵢ, c / (M⁻¹)ᵢᵢ)``, with ``1/(M⁻¹)ᵢᵢ`` the inertia joint
    ``i`` shows when the others move freely, and ``c`` the largest that keeps every
    ``λⱼ ≤`` :data:`MODE_SPEED_UP_MAX` (by bisection: ``λ`` grows with ``c``, and
    ``c = MODE_SPEED_UP_MAX / n`` always holds it, since ``M^-½ D M^-½`` is then positive
    with a trace of at most ``c·n``).
    Joints outside the light mode keep ``Mᵢᵢ``.
    """
    mass = model.mass_matrix(model.home if q is None else q)
    diagonal: FloatArray = np.diag(mass).copy()
    inverse_factor = _inverse_factor(mass)  # one factorisation for every trial below
    if _fastest(inverse_factor, diagonal) <= MODE_SPEED_UP_MAX:
        return diagonal
    # 1 / (M⁻¹)ᵢᵢ, with M⁻¹ = L⁻ᵀ L⁻¹: the column sums of squares of L⁻¹.
    effective = 1.0 / np.einsum("ij,ij->j", inverse_factor, inverse_factor)
    low = MODE_SPEED_UP_MAX / mass.shape[0]  # always within the bound (see above)
    high = float(np.max(diagonal / effective))  # the plain diagonal, beyond it
    for _ in range(60):  # to 1e-18 of the range: far below the inertias' own precision
        middle = 0.5 * (low + high)
        scale = np.minimum(diagonal, middle * effective)
        if _fastest(inverse_factor, scale) <= MODE_SPEED_UP_MAX:
            low = middle
        else:
            high = middle
    lowered: FloatArray = np.minimum(diagonal, low * effective)
    return lowered


def mode_speed_ups(mass: FloatArray, scale: FloatArray) -> FloatArray:
    """``λ(M⁻¹D)`` [-], ascending: how much faster (or slower) than one joint alone each mode of
    an arm with mass matrix ``M`` moves under gains scaled by the diagonal ``D = scale``
    (see :func:`gain_inertia`)."""
    return _speed_ups(_inverse_factor(mass), scale)


def _inverse_factor(mass: FloatArray) -> FloatArray:
    """``L⁻¹`` with ``M = L Lᵀ``: then ``λ(M⁻¹D) = λ(L⁻¹ D L⁻ᵀ)``, a symmetric eigenproblem."""
    factor: FloatArray = np.linalg.inv(np.linalg.cholesky(mass))
    return factor


def _speed_ups(inverse_factor: FloatArray, scale: FloatArray) -> FloatArray:
    symmetric = (inverse_factor * scale) @ inverse_factor.T
    return np.asarray(np.linalg.eigvalsh(symmetric), dtype=float)


def _fastest(inverse_factor: FloatArray, scale: FloatArray) -> float:
    return float(_speed_ups(inverse_factor, scale)[-1])
