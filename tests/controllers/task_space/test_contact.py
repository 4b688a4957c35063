"""Impedance control makes and breaks contact with a table without a torque jump, and presses
with the force its stiffness commands."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from roboctl.controllers.task_space import CartesianImpedanceController, CartesianImpedanceGains
from roboctl.models import robot_description
from roboctl.plants import MujocoPlant, table
from roboctl.runtime import simulate
from roboctl.trajectories.cartesian import PoseSequenceTrajectory
from roboctl.trajectories.task_space import TaskSpaceTrajectory

SURFACE = 0.50  # [m] table height, 9 cm below the Panda's tool at home
RADIUS = 0.01  # [m] tool tip
DEPTH = 0.02  # [m] how far below the surface the reference goes
TABLE_STIFFNESS = 5e4  # [N/m], the default table


def contact_run(translational_stiffness: float):
    """Approach (1 s), press (0.5 s), retract (1 s), at 1 kHz on a 0.5 ms plant."""
    description = robot_description("panda")
    model = description.build_model()
    start = model.frame_pose(model.home)
    below = pin.SE3(start.rotation, start.translation.copy())
    below.translation[2] = SURFACE + RADIUS - DEPTH
    path = PoseSequenceTrajectory([start, below, below, start], [1.0, 0.5, 1.0])
    gains = CartesianImpedanceGains.critically_damped(
        model, translational_stiffness=translational_stiffness,
        rotational_stiffness=translational_stiffness / 20.0,
    )  # fmt: skip
    controller = CartesianImpedanceController(model, gains)
    plant = MujocoPlant(description, environment=[table(height=SURFACE)], tool_radius=RADIUS,
                        timestep=5e-4)  # fmt: skip
    log = simulate(plant, controller, TaskSpaceTrajectory(path, model.home), duration=3.0)
    tip_height = np.array([model.frame_pose(q).translation[2] for q in log.q]) - RADIUS
    return model, controller, log, tip_height


def test_contact_is_made_and_broken_without_a_torque_jump():
    model, controller, log, tip_height = contact_run(1000.0)
    touching = np.flatnonzero(tip_height < SURFACE)
    onset, loss = touching[0], touching[-1]
    assert 0.5 < log.t[onset] < 1.0
    assert 1.5 < log.t[loss] < 2.5
    # τ = Jᵀ (K e + D ė) + g is a smooth function of the state, which contact cannot make
    # jump (the contact force is finite, so q̇ is continuous). Per tick the torque can only
    # change as the tool moves: |Δτ| ≲ σ(J) (σ(K) |v| + σ(D) |a|) h, with v, a the tool's
    # velocity and acceleration (largest over the run, at the impact) — plus the small
    # change of J and g, covered by a factor 1.5.
    h = log.metadata["control_period"]
    tool_velocity = np.array([model.frame_jacobian_world(q)[:3] @ v
                              for q, v in zip(log.q, log.v, strict=True)])  # fmt: skip
    speed = np.linalg.norm(tool_velocity, axis=1).max()
    acceleration = (np.linalg.norm(np.diff(tool_velocity, axis=0), axis=1) / h).max()
    sigma_J = max(np.linalg.norm(model.frame_jacobian_world(q), 2) for q in log.q)
    sigma_K = np.linalg.norm(controller.gains.stiffness, 2)
    sigma_D = np.linalg.norm(controller.gains.damping, 2)
    bound = 1.5 * sigma_J * (sigma_K * speed + sigma_D * acceleration) * h
    torque_change = np.abs(np.diff(log.tau, axis=0)).max(axis=1)
    assert torque_change.max() < bound
    # At onset and loss specifically, the first tick in (or out of) contact changes the
    # torque no more than the bound allows anywhere (≈ 0.8 N·m here, against 87 N·m limits).
    for tick in (onset, loss):
        assert torque_change[tick - 1 : tick + 2].max() < bound
    # In absolute terms: under 2 % of the largest torque limit per tick (measured ≈ 0.8 N·m,
    # the impact at ≈ 0.15 m/s decelerated by the table's spring–damper).
    assert torque_change.max() < 0.02 * model.limits.torque_max.max()


def test_it_presses_with_the_force_its_stiffness_commands():
    # Tool spring K_z in series with the table's: the equilibrium penetration is
    # δ K_z / (K_z + K_table), the force K_table times it ≈ K_z δ (19.6 N for 1000 N/m, 2 cm).
    _, _, log, tip_height = contact_run(1000.0)
    pressing = (log.t > 1.3) & (log.t < 1.5)
    penetration = SURFACE - tip_height[pressing]
    expected = DEPTH * 1000.0 / (1000.0 + TABLE_STIFFNESS)
    # Friction-free plant, no sliding: only the ring-down (≈ e^-3 after 0.3 s at the contact
    # mode's ≈ 100 rad/s with the table's damping) and J's small change remain; 5 %.
    np.testing.assert_allclose(penetration, expected, rtol=0.05)


def test_a_stiff_position_loop_jumps_where_impedance_does_not():
    # The same run with a 20× stiffer (position-like) loop: the impact changes the torque by
    # tens of N·m per tick and it presses ≈ 12× harder, saturating the joints.
    _, _, soft_log, soft_tip = contact_run(1000.0)
    _, _, stiff_log, stiff_tip = contact_run(20000.0)
    soft = np.abs(np.diff(soft_log.tau, axis=0)).max()
    stiff = np.abs(np.diff(stiff_log.tau, axis=0)).max()
    assert stiff > 20.0 * soft
    assert (SURFACE - stiff_tip[1400]) > 10.0 * (SURFACE - soft_tip[1400])
