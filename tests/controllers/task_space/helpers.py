"""Shared pieces of the task-space tests: a conformance check with tool references, and the
runs every impedance test starts from."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from roboctl.controllers import Capability, Controller
from roboctl.controllers.task_space import MissingTaskReference
from roboctl.errors import DimensionMismatch
from roboctl.models import RobotModel
from roboctl.types import JointReference, RobotState, TaskReference

from ...conftest import random_configuration


def tool_error(model: RobotModel, q: np.ndarray, target: pin.SE3) -> np.ndarray:
    """``x − x_d = [p − p_d; log₃(R R_dᵀ)]`` (6,) [m, rad], world axes, at ``q``."""
    pose = model.frame_pose(q)
    return np.concatenate(
        [pose.translation - target.translation, pin.log3(pose.rotation @ target.rotation.T)]
    )


def random_task_reference(
    model: RobotModel, rng: np.random.Generator, t: float, q: np.ndarray
) -> TaskReference:
    """A random posture, a tool reference a few cm / a few degrees off the tool at ``q``, and a
    contact target (a random unit normal, pressing with 2–20 N plus a tangential part) for
    the laws that regulate a force; the others ignore it."""
    pose = model.frame_pose(q)
    target = pin.SE3(
        pin.exp3(rng.uniform(-0.1, 0.1, 3)) @ pose.rotation,
        pose.translation + rng.uniform(-0.05, 0.05, 3),
    )
    normal = rng.normal(size=3)
    normal /= np.linalg.norm(normal)
    wrench = np.concatenate([rng.uniform(2, 20) * normal + rng.uniform(-1, 1, 3),
                             rng.uniform(-1, 1, 3)])  # fmt: skip
    wrench[:3] += (2.0 - min(wrench[:3] @ normal, 2.0)) * normal  # at least 2 N of pressing
    return TaskReference(
        t=t,
        pose=target,
        twist=rng.uniform(-0.2, 0.2, 6),
        acceleration=rng.uniform(-1, 1, 6),
        posture=random_configuration(model, rng),
        wrench=wrench,
        normal=normal,
    )


def check_task_space_controller(
    controller: Controller, model: RobotModel, rng: np.random.Generator
) -> None:
    """tests/controllers/test_conformance.py's check_controller, with task references (and a
    wrench in the state for laws that require one): shapes, finite output, determinism,
    reset idempotence, declared requirements, MissingTaskReference for a joint reference,
    DimensionMismatch on a wrong-length state."""
    assert isinstance(controller, Controller)
    assert isinstance(controller.requires, Capability)
    assert Capability.TASK_REFERENCE in controller.requires
    assert Capability.JOINT_REFERENCE not in controller.requires
    assert controller.dof == model.dof
    needs_wrench = Capability.FT_SENSOR in controller.requires
    ticks = []
    for k in range(5):
        q = random_configuration(model, rng)
        wrench = rng.uniform(-5, 5, 6) if needs_wrench else None
        state = RobotState(t=k * 1e-3, q=q, v=rng.uniform(-1, 1, model.dof), wrench=wrench)
        ticks.append((state, random_task_reference(model, rng, k * 1e-3, q)))

    def run() -> tuple[list[np.ndarray], list[np.ndarray]]:
        controller.reset(ticks[0][0])
        handed_out = [controller.compute(s, r).tau for s, r in ticks]
        return [tau.copy() for tau in handed_out], handed_out

    first, handed_out = run()
    # The engine's log keeps the torque arrays a law hands out (it copies nothing per tick):
    # a law must never write into one it has returned.
    for tau_now, tau_then in zip(handed_out, first, strict=True):
        np.testing.assert_array_equal(tau_now, tau_then)
    controller.reset(ticks[0][0])  # reset twice: idempotent
    second, _ = run()
    for tau_a, tau_b in zip(first, second, strict=True):
        assert tau_a.shape == (model.dof,)
        assert np.isfinite(tau_a).all()
        np.testing.assert_array_equal(tau_a, tau_b)
    state, ref = ticks[0]
    joint = JointReference(ref.t, ref.posture, np.zeros(model.dof), np.zeros(model.dof))
    with pytest.raises(MissingTaskReference, match="got a JointReference") as info:
        controller.compute(state, joint)
    assert info.value.law == type(controller).__name__
    assert "\n" not in str(info.value)
    bad = np.zeros(model.dof + 1)
    with pytest.raises(DimensionMismatch):
        controller.reset(RobotState(t=0.0, q=bad, v=bad, wrench=np.zeros(6)))
