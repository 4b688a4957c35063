"""Gain sets shared by joint-space laws."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roboctl._validation import ArrayLike
from roboctl.errors import InvalidGains
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray


def _gain_vector(field: str, value: ArrayLike, *, allow_zero: bool) -> FloatArray:
    array = np.atleast_1d(np.asarray(value, dtype=float))
    if array.ndim != 1 or array.size == 0:
        raise InvalidGains(field, f"must be a scalar or a 1-D array, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise InvalidGains(field, f"must be finite, got {array.tolist()}")
    if (array < 0).any() or (not allow_zero and (array == 0).any()):
        sign = "non-negative" if allow_zero else "positive"
        raise InvalidGains(field, f"must be {sign}, got {array.tolist()}")
    return array


@dataclass(frozen=True, kw_only=True)
class PDGains:
    """Diagonal proportional and derivative gains.

    Attributes:
        kp: Stiffness per joint [N·m/rad], positive (a scalar is used for every joint).
        kd: Damping per joint [N·m·s/rad], non-negative.
    """

    kp: FloatArray
    kd: FloatArray

    def __post_init__(self) -> None:
        kp = _gain_vector("kp", self.kp, allow_zero=False)
        kd = _gain_vector("kd", self.kd, allow_zero=True)
        if kp.size != kd.size and 1 not in (kp.size, kd.size):
            raise InvalidGains("kd", f"has {kd.size} entries but kp has {kp.size}")
        object.__setattr__(self, "kp", kp)
        object.__setattr__(self, "kd", kd)

    def for_dof(self, dof: int) -> PDGains:
        """The gains broadcast to ``dof`` joints; InvalidGains if they do not fit."""
        for name in ("kp", "kd"):
            size = getattr(self, name).size
            if size not in (1, dof):
                raise InvalidGains(name, f"has {size} entries for a robot with {dof} joints")
        return PDGains(
            kp=np.broadcast_to(self.kp, dof).copy(), kd=np.broadcast_to(self.kd, dof).copy()
        )

    @classmethod
    def critically_damped(
        cls,
        model: RobotModel,
        *,
        natural_frequency: float = 20.0,
        damping_ratio: float = 1.0,
        q: ArrayLike | None = None,
    ) -> PDGains:
        """Gains that give each joint, taken alone, the second-order response
        ``ë + 2ζω ė + ω² e = 0``: ``Kp = ω² Mii``, ``Kd = 2 ζ ω Mii`` with ``Mii`` the diagonal
        of the mass matrix at ``q`` (default: the model's home pose).

        Args:
            model: The robot model.
            natural_frequency: ``ω`` [rad/s].
            damping_ratio: ``ζ`` (1 is critical damping).
            q: Configuration [rad] whose inertia sets the scale.
        """
        if not (np.isfinite(natural_frequency) and natural_frequency > 0):
            raise InvalidGains("natural_frequency", f"must be positive, got {natural_frequency}")
        if not (np.isfinite(damping_ratio) and damping_ratio >= 0):
            raise InvalidGains("damping_ratio", f"must be non-negative, got {damping_ratio}")
        inertia = np.diag(model.mass_matrix(model.home if q is None else q))
        return cls(
            kp=natural_frequency**2 * inertia,
            kd=2.0 * damping_ratio * natural_frequency * inertia,
        )


# ------------------------------------------------------------------ helpers for gain sets
# Shared by the gain dataclasses that live next to their laws (pid.py, computed_torque.py,
# sliding_mode.py): every gain set validates, broadcasts and scales the same way.


def _matching_sizes(vectors: dict[str, FloatArray]) -> None:
    """InvalidGains unless every vector has one entry or the same number ``n`` of entries."""
    sizes = {name: vector.size for name, vector in vectors.items() if vector.size != 1}
    if len(set(sizes.values())) > 1:
        first, *others = sizes.items()
        name, size = next((n, s) for n, s in others if s != first[1])
        raise InvalidGains(name, f"has {size} entries but {first[0]} has {first[1]}")


def _broadcast_fields(gains: object, names: tuple[str, ...], dof: int) -> dict[str, FloatArray]:
    """The vector fields ``names`` of ``gains`` repeated to ``dof`` joints, ready to rebuild
    the gain set; InvalidGains naming the first field whose length is neither 1 nor ``dof``."""
    result: dict[str, FloatArray] = {}
    for name in names:
        value: FloatArray = getattr(gains, name)
        if value.size not in (1, dof):
            raise InvalidGains(name, f"has {value.size} entries for a robot with {dof} joints")
        result[name] = np.broadcast_to(value, dof).copy()
    return result


def _positive_number(field: str, value: float, *, allow_zero: bool = False) -> float:
    """``value`` as a float, or InvalidGains unless it is finite and positive (or zero)."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidGains(field, f"must be a number, got {value!r}") from None
    if not (np.isfinite(number) and (number > 0 or (allow_zero and number == 0))):
        sign = "non-negative" if allow_zero else "positive"
        raise InvalidGains(field, f"must be a finite {sign} number, got {value}")
    return number


def _inertia_diagonal(model: RobotModel, q: ArrayLike | None = None) -> FloatArray:
    """``diag M(q)`` [kg·m²] at ``q`` (default: the home pose): the per-joint inertia that
    scales torque gains, as in :meth:`PDGains.critically_damped`."""
    return np.diag(model.mass_matrix(model.home if q is None else q)).copy()
