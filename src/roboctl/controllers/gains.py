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
