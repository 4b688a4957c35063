"""Joint friction models: the torque a joint loses to friction at a given velocity.

Sign convention: ``torque(v)`` is the friction torque [N·m] the motor must *supply* on top of
the rigid-body inverse dynamics, so ``tau_motor = M a + h + torque(v)``; the plant applies
``-torque(v)`` to the joints. It is zero at rest and has the sign of ``v``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from roboctl._validation import as_vector
from roboctl.types import FloatArray


@runtime_checkable
class JointFriction(Protocol):
    """A per-joint friction law ``τ_f(q̇)``."""

    @property
    def dof(self) -> int:
        """Number of joints the law describes."""
        ...

    def torque(self, v: FloatArray) -> FloatArray:
        """Friction torque [N·m] at joint velocities ``v`` [rad/s]."""
        ...


@dataclass(frozen=True)
class ViscousCoulombFriction:
    """Classical friction ``τ_f = f_v q̇ + f_c sign(q̇)``.

    Attributes:
        viscous: Viscous coefficients ``f_v`` [N·m·s/rad], shape (n,), non-negative.
        coulomb: Coulomb levels ``f_c`` [N·m], shape (n,), non-negative.
    """

    viscous: FloatArray
    coulomb: FloatArray

    def __post_init__(self) -> None:
        n = np.size(self.viscous)
        for name in ("viscous", "coulomb"):
            value = as_vector(name, getattr(self, name), n)
            if (value < 0).any():
                raise ValueError(f"{name} friction must be non-negative, got {value.tolist()}")
            object.__setattr__(self, name, value)

    @property
    def dof(self) -> int:
        """Number of joints."""
        return int(self.viscous.size)

    def torque(self, v: FloatArray) -> FloatArray:
        """Friction torque [N·m] at joint velocities ``v`` [rad/s]."""
        return self.viscous * v + self.coulomb * np.sign(v)


@dataclass(frozen=True)
class SigmoidFriction:
    """Smooth friction of Gaz et al. (RA-L 2019), identified on the Franka Emika Panda.

    ``τ_f = φ1 / (1 + exp(-φ2 (q̇ + φ3))) - φ1 / (1 + exp(-φ2 φ3))``

    The second term removes the offset, so ``τ_f(0) = 0``: the law has no stiction.

    Attributes:
        phi1: Saturation level [N·m], shape (n,).
        phi2: Steepness [s/rad], shape (n,).
        phi3: Velocity shift [rad/s], shape (n,).
    """

    phi1: FloatArray
    phi2: FloatArray
    phi3: FloatArray
    _half_phi1: FloatArray = field(init=False, repr=False, compare=False)
    _half_phi2: FloatArray = field(init=False, repr=False, compare=False)
    _half_shift: FloatArray = field(init=False, repr=False, compare=False)
    _tanh_at_rest: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = np.size(self.phi1)
        for name in ("phi1", "phi2", "phi3"):
            object.__setattr__(self, name, as_vector(name, getattr(self, name), n))
        # The hot path's constants: with 1 / (1 + e^-x) = (1 + tanh(x/2)) / 2,
        # τ_f = φ1/2 [tanh(φ2 (q̇ + φ3) / 2) − tanh(φ2 φ3 / 2)].
        object.__setattr__(self, "_half_phi1", 0.5 * self.phi1)
        object.__setattr__(self, "_half_phi2", 0.5 * self.phi2)
        object.__setattr__(self, "_half_shift", 0.5 * self.phi2 * self.phi3)
        object.__setattr__(self, "_tanh_at_rest", np.tanh(self._half_shift))

    @property
    def dof(self) -> int:
        """Number of joints."""
        return int(self.phi1.size)

    def torque(self, v: FloatArray) -> FloatArray:
        """Friction torque [N·m] at joint velocities ``v`` [rad/s]."""
        # The tanh form in five in-place NumPy calls (seven before): on a 7-vector each call
        # costs a fixed ≈ 0.4 µs of overhead and the arithmetic nothing, so the count of
        # calls is the cost. tanh also saturates without the overflow warning exp gives at
        # large |q̇|.
        result: FloatArray = self._half_phi2 * v
        result += self._half_shift
        np.tanh(result, out=result)
        result -= self._tanh_at_rest
        result *= self._half_phi1
        return result
