"""A bound on the torque error of a model whose link masses and inertias are uncertain."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from roboctl._validation import ArrayLike
from roboctl.controllers.gains import _bounded_number, _broadcast, _gain_vector
from roboctl.models.robot_model import RobotModel
from roboctl.types import FloatArray

#: Configurations the bound is taken over: home plus uniform samples within the position
#: limits (fixed seed, so the bound is reproducible). On the built-in arms the bound from 256
#: samples is within 10 % of the one from 2048.
CONFIGURATION_SAMPLES = 256
_SEED = 0


def model_error_bound(
    model: RobotModel,
    *,
    mass_uncertainty: float,
    speed: ArrayLike,
    acceleration: ArrayLike,
) -> FloatArray:
    """A bound [N·m] per joint on the torque error of ``model`` when every link's mass and
    rotational inertia are known only to within ``±mass_uncertainty`` (relative).

    The true robot is ``model`` with each link's mass ``m`` and rotational inertia ``I_c``
    about its centre of mass (which stays put, as in :meth:`RobotModel.perturbed`) scaled
    independently by factors in ``[1 − δ, 1 + δ]``; the armature is known. The bounded error
    is ``Δ = (M − M̂) q̈ + (C − Ĉ)(q, q̇) q̇ + (g − ĝ)`` for ``|q̇_j| ≤ speed_j`` and
    ``|q̈_j| ≤ acceleration_j``.

    How: the dynamics are linear in each link's inertial parameters, so
    ``τ = Σ_p τ_p`` over the ``2n`` parts ``p`` (each link's mass at its centre of mass, and
    its ``I_c``), and ``Δ = Σ_p ε_p τ_p`` with ``|ε_p| ≤ δ``. Each part's torque is
    ``τ_p = M_p(q) q̈ + B_p(q)[q̇, q̇] + g_p(q)`` (``B_p`` the symmetric Coriolis form), so

    ``|Δ_i| ≤ δ Σ_p (|g_p,i| + Σ_j |M_p,ij| acceleration_j + Σ_jl |B_p,ijl| speed_j speed_l)``

    uses the full inertia matrix (off-diagonal coupling included) and every sign pattern of
    ``q̇`` and ``q̈``. The right side is evaluated at :data:`CONFIGURATION_SAMPLES`
    configurations (home and uniform samples within the position limits; one turn
    ``[−π, π]`` for a joint without limits) and the largest value per joint is returned:
    exact at the samples, and between them a bound up to what the samples miss.

    Args:
        model: The nominal model the controller uses.
        mass_uncertainty: ``δ`` in (0, 1): the relative bound on every link's mass and
            rotational inertia (0.2: each may be up to 20 % off either way).
        speed: Bound on ``|q̇_j|`` [rad/s], a scalar or one per joint, non-negative.
        acceleration: Bound on ``|q̈_j|`` [rad/s²], a scalar or one per joint, non-negative.

    Raises:
        InvalidGains: Naming the argument that is out of range or of the wrong length.
    """
    delta = _bounded_number("mass_uncertainty", mass_uncertainty, above=0.0, below=1.0)
    dof = model.dof
    v = _broadcast("speed", _gain_vector("speed", speed, allow_zero=True), dof)
    a = _broadcast("acceleration", _gain_vector("acceleration", acceleration, allow_zero=True), dof)
    coefficients = _coefficients(model)
    per_sample = coefficients.gravity + coefficients.inertia @ a
    per_sample += np.einsum("sijl,j,l->si", coefficients.velocity, v, v)
    result: FloatArray = delta * per_sample.max(axis=0)
    return result


class _Coefficients(NamedTuple):
    """``Σ_p |·|`` of each term at every sampled configuration ``s``."""

    gravity: FloatArray  # (S, n): Σ_p |g_p,i| [N·m]
    inertia: FloatArray  # (S, n, n): Σ_p |M_p,ij| [kg·m²]
    velocity: FloatArray  # (S, n, n, n): Σ_p |B_p,ijl| [kg·m²]


#: The coefficients by model fingerprint (a few thousand regressor evaluations, ~0.1–0.5 s:
#: worth keeping across the fresh model objects every ``load_robot`` call returns).
_CACHE: dict[bytes, _Coefficients] = {}
_CACHE_SIZE = 32


def _coefficients(model: RobotModel) -> _Coefficients:
    key = _fingerprint(model)
    cached = _CACHE.get(key)
    if cached is None:
        pin_model = model.pinocchio_model
        data, parts = pin_model.createData(), _parts(pin_model)
        samples = [_at(pin_model, data, parts, q) for q in _configurations(model)]
        cached = _Coefficients(*(np.stack([sample[k] for sample in samples]) for k in range(3)))
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = cached
    return cached


def _fingerprint(model: RobotModel) -> bytes:
    """Everything the coefficients depend on: joint types and placements, inertias, gravity,
    the position limits and home (which set the samples)."""
    pin_model = model.pinocchio_model
    joints = range(1, pin_model.njoints)
    names = ",".join(pin_model.joints[j].shortname() for j in joints).encode()
    numbers = [pin_model.jointPlacements[j].homogeneous.ravel() for j in joints]
    numbers += [pin_model.inertias[j].toDynamicParameters() for j in joints]
    numbers += [pin_model.gravity.linear, model.limits.position_min, model.limits.position_max]
    numbers.append(model.home)
    return names + np.concatenate(numbers).tobytes()


def _configurations(model: RobotModel) -> list[FloatArray]:
    limits = model.limits
    low = np.where(np.isfinite(limits.position_min), limits.position_min, -np.pi)
    high = np.where(np.isfinite(limits.position_max), limits.position_max, np.pi)
    rng = np.random.default_rng(_SEED)
    return [model.home.copy()] + [rng.uniform(low, high) for _ in range(CONFIGURATION_SAMPLES - 1)]


def _parts(model: pin.Model) -> FloatArray:
    """(10 n, 2 n): column ``2k`` holds link ``k``'s mass part, column ``2k + 1`` its
    rotational part, as Pinocchio dynamic parameters; the columns sum to the model's ``π``."""
    n = model.njoints - 1
    parts = np.zeros((10 * n, 2 * n))
    for k in range(n):
        body = model.inertias[k + 1]
        rows = slice(10 * k, 10 * (k + 1))
        point_mass = pin.Inertia(body.mass, body.lever, np.zeros((3, 3)))
        parts[rows, 2 * k] = point_mass.toDynamicParameters()
        parts[rows, 2 * k + 1] = pin.Inertia(0.0, body.lever, body.inertia).toDynamicParameters()
    return parts


def _at(
    pin_model: pin.Model, data: pin.Data, parts: FloatArray, q: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The three coefficient arrays at one configuration, from joint-torque regressors."""
    n = pin_model.nv
    zero, unit = np.zeros(n), np.eye(n)
    pairs = [(j, k) for j in range(n) for k in range(j + 1, n)]
    # Every regressor first, then one product with the parts (a product per call costs
    # as much as the regressor): rows are g, then M's columns, then B(e_j, e_j), B(e_j + e_k).
    arguments = [(zero, zero)] + [(zero, unit[j]) for j in range(n)]
    arguments += [(unit[j], zero) for j in range(n)]
    arguments += [(unit[j] + unit[k], zero) for j, k in pairs]
    regressors = np.stack(
        [pin.computeJointTorqueRegressor(pin_model, data, q, v, a) for v, a in arguments]
    )
    torques = regressors @ parts  # (calls, i, p): each part's torque τ_p
    g = torques[0]
    inertia = torques[1 : n + 1] - g  # (j, i, p): column j of each M_p
    # B(x, x) = τ(q, x, 0) − g is quadratic in x; polarisation gives the off-diagonal terms.
    squares = torques[n + 1 : 2 * n + 1] - g
    velocity = np.empty((n, n, n, parts.shape[1]))  # (i, j, k, p)
    for j in range(n):
        velocity[:, j, j] = squares[j]
    for (j, k), total in zip(pairs, torques[2 * n + 1 :], strict=True):
        velocity[:, j, k] = velocity[:, k, j] = 0.5 * (total - g - squares[j] - squares[k])
    return (
        np.abs(g).sum(axis=-1),
        np.abs(inertia).sum(axis=-1).T,
        np.abs(velocity).sum(axis=-1),
    )
