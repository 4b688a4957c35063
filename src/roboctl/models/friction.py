"""Joint friction models: the torque a joint loses to friction at a given velocity.

Sign convention: ``torque(v)`` is the friction torque [N·m] the motor must *supply* on top of
the rigid-body inverse dynamics, so ``tau_motor = M a + h + torque(v)``; the plant applies
``-torque(v)`` to the joints. It is zero at rest and has the sign of ``v``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from roboctl._validation import ArrayLike, as_vector
from roboctl.errors import DimensionMismatch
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
    _tanh_form: FloatArray = field(init=False, repr=False, compare=False)
    _shape: tuple[int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = np.size(self.phi1)
        for name in ("phi1", "phi2", "phi3"):
            object.__setattr__(self, name, as_vector(name, getattr(self, name), n))
        # The hot path's constants: with 1 / (1 + e^-x) = (1 + tanh(x/2)) / 2,
        # τ_f = φ1/2 [tanh(φ2 (q̇ + φ3) / 2) − tanh(φ2 φ3 / 2)]. tanh also saturates without
        # the overflow exp gives at large |q̇|.
        half_shift = 0.5 * self.phi2 * self.phi3
        # tanh at rest from the C library's tanh, the one the compiled kernel calls (NumPy's
        # own may differ in the last bit), so that τ_f(0) is exactly 0. Writable: Numba's
        # dispatcher types a read-only array on its slow path.
        at_rest = [math.tanh(x) for x in half_shift]
        constants = np.array([0.5 * self.phi1, 0.5 * self.phi2, half_shift, at_rest])
        object.__setattr__(self, "_tanh_form", constants)
        object.__setattr__(self, "_shape", (n,))

    @property
    def tanh_form(self) -> FloatArray:
        """The law's constants as rows ``[φ1/2, φ2/2, φ2 φ3/2, tanh(φ2 φ3/2)]`` (4, n),
        read-only: what :func:`sigmoid_term` takes, for laws that fuse the friction torque into
        their own compiled kernel."""
        view = self._tanh_form.view()
        view.setflags(write=False)
        return view

    @property
    def dof(self) -> int:
        """Number of joints."""
        return int(self.phi1.size)

    def torque(self, v: FloatArray) -> FloatArray:
        """Friction torque [N·m] at joint velocities ``v`` [rad/s], shape (n,) or any shape
        that broadcasts against it (e.g. (N, n) for N robots or samples); a new array."""
        # One compiled call for the (n,) of a tick: on a 7-vector each NumPy call costs a fixed
        # ≈ 0.4 µs of overhead and the arithmetic nothing, and the tanh form takes five.
        try:
            one_vector = v.shape == self._shape
        except AttributeError:  # a list or a number: the general path converts it
            one_vector = False
        if not one_vector:
            return self._broadcast_torque(v)
        result: FloatArray = _empty(self._shape)
        _sigmoid_torque(self._tanh_form, v, result)
        return result

    def _broadcast_torque(self, v: ArrayLike) -> FloatArray:
        """:meth:`torque` for any ``v`` that broadcasts against (n,), row by row."""
        values = np.asarray(v, dtype=float)
        try:
            shape = np.broadcast_shapes(values.shape, self._shape)
        except ValueError:
            raise DimensionMismatch("friction velocity v", self._shape, values.shape) from None
        rows = np.ascontiguousarray(np.broadcast_to(values, shape)).reshape(-1, self._shape[0])
        result: FloatArray = np.empty(rows.shape)
        _sigmoid_rows(self._tanh_form, rows, result)
        return result.reshape(shape)


def sigmoid_term(constants: FloatArray, v: float, i: int) -> float:
    """Joint ``i``'s sigmoid friction torque [N·m] at velocity ``v`` [rad/s], from the
    :attr:`SigmoidFriction.tanh_form` constants; plain Python, and the body of every compiled
    kernel that evaluates the law (compile it with ``roboctl._numba.kernel``)."""
    x = constants[1, i] * v + constants[2, i]
    term: float = (math.tanh(x) - constants[3, i]) * constants[0, i]
    return term


def _vector_loop(constants: FloatArray, v: FloatArray, out: FloatArray) -> None:
    """``out[i] = sigmoid_term(constants, v[i], i)`` for every joint (a kernel's source)."""
    for i in range(out.size):
        out[i] = _term(constants, v[i], i)


def _rows_loop(constants: FloatArray, v: FloatArray, out: FloatArray) -> None:
    """:func:`_vector_loop` for every row of (N, n) arrays (a kernel's source)."""
    for k in range(out.shape[0]):
        for i in range(out.shape[1]):
            out[k, i] = _term(constants, v[k, i], i)


def _compile() -> None:
    """Put the compiled kernels in place of the first-use stubs below.

    Numba is imported here, not with the module: every robot description imports this
    module, and the commands that only read descriptions should not pay Numba's import.
    """
    global _sigmoid_torque, _sigmoid_rows, _term
    from roboctl._numba import kernel

    _term = kernel(sigmoid_term)
    _sigmoid_torque = kernel(_vector_loop)
    _sigmoid_rows = kernel(_rows_loop)


def _first_vector(constants: FloatArray, v: FloatArray, out: FloatArray) -> None:
    _compile()
    _sigmoid_torque(constants, v, out)


def _first_rows(constants: FloatArray, v: FloatArray, out: FloatArray) -> None:
    _compile()
    _sigmoid_rows(constants, v, out)


_empty = np.empty  # a module global: one attribute lookup less per call on the hot path
#: The kernels, compiled on the first call of either.
_sigmoid_torque: Callable[[FloatArray, FloatArray, FloatArray], None] = _first_vector
_sigmoid_rows: Callable[[FloatArray, FloatArray, FloatArray], None] = _first_rows
_term: Callable[[FloatArray, float, int], float] = sigmoid_term
