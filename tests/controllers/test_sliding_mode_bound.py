"""Sliding mode with its DEFAULT gains keeps the law's own claim, ``|e_i| ≤ φ_i / λ_i``, on
robots whose every link is 20 % heavier than the controller's model: the error
``SlidingModeGains.defaults`` declares it covers (``mass_uncertainty=0.2``).

Both plants: the exact rigid-body dynamics of the heavier robot, and MuJoCo simulating it
(``mass_scale`` scales every body's mass and rotational inertia, centres of mass fixed, as
``RobotModel.perturbed`` does)."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from roboctl.controllers.joint.model_error_bound import model_error_bound
from roboctl.controllers.joint.sliding_mode import SlidingModeController, SlidingModeGains
from roboctl.models import load_robot, robot_description
from roboctl.plants import MujocoPlant, RigidBodyPlant
from roboctl.runtime import simulate
from roboctl.trajectories import QuinticTrajectory

HEAVIER = 1.2  # every link's mass and inertia, on the plant only
PERIOD = 1e-3  # [s]
# A rest-to-rest quintic of D = 0.6 rad per joint (alternating signs) over T = 1.35 s peaks
# at 1.875 D/T = 0.83 rad/s and 5.77 D/T² = 1.90 rad/s²: as fast as the default envelope
# (1 rad/s, 2 rad/s² on both robots) allows, so the inertial error is as large as covered.
MOVE, MOVE_TIME, DURATION = 0.6, 1.35, 1.5  # [rad], [s], [s]
CASES = [(robot, plant) for robot in ("planar2", "panda") for plant in ("rigid", "mujoco")]


def reference(model) -> QuinticTrajectory:
    signs = np.resize([1.0, -1.0], model.dof)
    return QuinticTrajectory(model.home, model.home + MOVE * signs, MOVE_TIME)


@cache
def run(robot: str, plant_kind: str, switching_gain_scale: float = 1.0):
    model = load_robot(robot)
    gains = SlidingModeGains.defaults(model)
    if switching_gain_scale != 1.0:  # a weaker switching term, the same layer
        gains = SlidingModeGains(
            bandwidth=gains.bandwidth,
            boundary_layer=gains.boundary_layer,
            switching_gain=switching_gain_scale * gains.switching_gain,
        )
    if plant_kind == "rigid":
        plant = RigidBodyPlant(model.perturbed(mass_scale=HEAVIER, inertia_scale=HEAVIER))
    else:
        plant = MujocoPlant(robot_description(robot), mass_scale=HEAVIER, friction=None)
    log = simulate(plant, SlidingModeController(model, gains), reference(model),
                   duration=DURATION, control_period=PERIOD)  # fmt: skip
    # The run starts on the reference at rest, so s(0) = 0: no reaching phase, and the claim
    # holds from t = 0.
    s = (log.v_ref - log.v) + gains.bandwidth * log.joint_error  # on the true state
    return log, s, gains


def hold_allowance(log, gains) -> np.ndarray:
    """How far [rad/s] the 1 kHz loop may let ``|s_i|`` exceed ``φ_i``.

    Per joint, inside the layer ``M ṡ = Δ − (K/φ) s`` with the torque held over each period
    ``h``. For an integrator under a held input the sampled map is exact,
    ``s⁺ = (1 − 5λh) s + (h/M) Δ̄`` (``K/φ = 5λM``), and ``5λh = 0.1 < 1``: the samples obey
    the continuous bound ``|s| ≤ φ |Δ̄| / K`` (the hold adds no overshoot). What the hold does
    change is ``Δ̄``: the model torque, computed at the start of a tick and held, misses its
    continuous value by at most one tick's change of the command, which adds
    ``φ · max|τ_(k+1) − τ_k| / K`` to ``|s|``.
    """
    step = np.abs(np.diff(log.tau, axis=0)).max(axis=0)
    allowance: np.ndarray = gains.boundary_layer * step / gains.switching_gain
    return allowance


def integrator_allowance(log, gains, plant_kind: str) -> np.ndarray:
    """How far [rad] the plant's integrator may let ``|e_i|`` exceed ``sup|s_i| / λ_i``.

    ``|e| ≤ sup|s| / λ`` integrates ``ė + λ e = s``, i.e. needs ``q̇`` to be the derivative of
    ``q``. RK4 samples the exact solution (local error ~(ω h)⁵). MuJoCo's semi-implicit
    Euler advances ``q`` by ``h`` times the end-of-step velocity, which runs ahead of the
    step's mean velocity by ``h q̈ / 2``: a drift of ``h |q̈| / 2`` [rad/s] in ``ė``, which the
    ``λ e`` term holds to ``h |q̈| / (2λ)``, with ``|q̈| ≈ |q̈_ref|`` while tracking.
    """
    if plant_kind == "rigid":
        return np.zeros(log.q.shape[1])
    drift: np.ndarray = PERIOD * np.abs(log.a_ref).max(axis=0) / (2.0 * gains.bandwidth)
    return drift


@pytest.mark.parametrize(("robot", "plant_kind"), CASES)
def test_default_gains_keep_the_boundary_layer_bound_on_a_heavier_robot(robot, plant_kind):
    log, s, gains = run(robot, plant_kind)
    phi, lam = gains.boundary_layer, gains.bandwidth
    hold = hold_allowance(log, gains)
    drift = integrator_allowance(log, gains, plant_kind)
    # Both allowances are small next to the claim: 1 kHz is fast for a 10 ms layer.
    assert (hold < 0.1 * phi).all()
    assert (drift < 0.2 * phi / lam).all()
    # The surface never leaves the layer (so the reaching phase is empty) ...
    assert (np.abs(s) <= phi + hold).all(), np.abs(s).max(axis=0) / phi
    # ... and ė + λ e = s from e(0) = 0 gives |e| ≤ sup|s| / λ ≤ φ / λ: the law's claim.
    error = np.abs(log.joint_error)
    assert (error <= (phi + hold) / lam + drift).all(), error.max(axis=0) * lam / phi
    # Not vacuous: the 20 % error loads the layer; on some joint s reaches a fifth of φ.
    assert (np.abs(s).max(axis=0) / phi).max() > 0.2


def test_the_bound_is_the_switching_terms_doing():
    # The same run with K ten times smaller and the same layer: the surface leaves it and
    # the error leaves φ/λ, so the checks above can fail.
    log, s, gains = run("panda", "rigid", 0.1)
    assert (np.abs(s) > gains.boundary_layer).any()
    assert (np.abs(log.joint_error) > gains.boundary_layer / gains.bandwidth).any()


@pytest.mark.parametrize("robot", ["planar2", "panda"])
def test_switching_gain_exceeds_the_model_error_met_along_the_run(robot):
    # The premise of the claim, on the exact-model plant where the true dynamics are known:
    # Δ = (M − M̂) q̈_r + (C − Ĉ) q̇ + (g − ĝ) at the law's q̈_r = q̈_ref + λ ė. The bound
    # model_error_bound gives over the run's own speeds and accelerations covers it, and K
    # exceeds both.
    log, _, gains = run(robot, "rigid")
    model = load_robot(robot)
    true = model.perturbed(mass_scale=HEAVIER, inertia_scale=HEAVIER)
    a_r = log.a_ref + gains.bandwidth * (log.v_ref - log.v)
    samples = zip(log.q[::10], log.v[::10], a_r[::10], strict=True)
    delta = np.array(
        [true.inverse_dynamics(q, v, a) - model.inverse_dynamics(q, v, a) for q, v, a in samples]
    )
    worst = np.abs(delta).max(axis=0)
    bound = model_error_bound(model, mass_uncertainty=HEAVIER - 1.0,
                              speed=np.abs(log.v).max(axis=0),
                              acceleration=np.abs(a_r).max(axis=0))  # fmt: skip
    # The samples of the run lie between the bound's sampled configurations: 1 % slack.
    assert (worst <= 1.01 * bound).all(), (worst, bound)
    assert (worst < gains.switching_gain).all()
    assert (worst > 0.2 * gains.switching_gain).any()  # and the error is a real share of K
