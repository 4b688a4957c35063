"""Shared pieces of the task-space tests: a conformance check with tool references, and the
runs every impedance test starts from."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from roboctl.controllers import Capability, Controller
from roboctl.errors import DimensionMismatch
from roboctl.models import RobotModel
from roboctl.types import CartesianReference, Reference, RobotState

from ...conftest import random_configuration


def tool_error(model: RobotModel, q: np.ndarray, target: pin.SE3) -> np.ndarray:
    """``x − x_d = [p − p_d; log₃(R R_dᵀ)]`` (6,) [m, rad], world axes, at ``q``."""
    pose = model.frame_pose(q)
    return np.concatenate(
        [pose.translation - target.translation, pin.log3(pose.rotation @ target.rotation.T)]
    )


def random_task_reference(
    model: RobotModel, rng: np.random.Generator, t: float, q: np.ndarray
) -> Reference:
    """A joint posture and a tool reference a few cm / a few degrees off the tool at ``q``."""
    pose = model.frame_pose(q)
    target = pin.SE3(
        pin.exp3(rng.uniform(-0.1, 0.1, 3)) @ pose.rotation,
        pose.translation + rng.uniform(-0.05, 0.05, 3),
    )
    task = CartesianReference(
        t=t, pose=target, twist=rng.uniform(-0.2, 0.2, 6), acceleration=rng.uniform(-1, 1, 6)
    )
    return Reference(
        t=t,
        q=random_configuration(model, rng),
        v=np.zeros(model.dof),
        a=np.zeros(model.dof),
        task=task,
    )


def check_task_space_controller(
    controller: Controller, model: RobotModel, rng: np.random.Generator
) -> None:
    """tests/controllers/test_conformance.py's check_controller, with tool references (and a
    wrench in the state for laws that require one): shapes, finite output, determinism,
    reset idempotence, declared requirements, DimensionMismatch on a wrong-length state."""
    assert isinstance(controller, Controller)
    assert isinstance(type(controller).requires, Capability)
    assert isinstance(controller.requires, Capability)
    assert controller.dof == model.dof
    needs_wrench = bool(controller.requires & Capability.FT_SENSOR)
    ticks = []
    for k in range(5):
        q = random_configuration(model, rng)
        wrench = rng.uniform(-5, 5, 6) if needs_wrench else None
        state = RobotState(t=k * 1e-3, q=q, v=rng.uniform(-1, 1, model.dof), wrench=wrench)
        ticks.append((state, random_task_reference(model, rng, k * 1e-3, q)))

    def run() -> list[np.ndarray]:
        controller.reset(ticks[0][0])
        return [controller.compute(s, r).tau.copy() for s, r in ticks]

    first = run()
    controller.reset(ticks[0][0])  # reset twice: idempotent
    second = run()
    for tau_a, tau_b in zip(first, second, strict=True):
        assert tau_a.shape == (model.dof,)
        assert np.isfinite(tau_a).all()
        np.testing.assert_array_equal(tau_a, tau_b)
    bad = np.zeros(model.dof + 1)
    with pytest.raises(DimensionMismatch):
        controller.reset(RobotState(t=0.0, q=bad, v=bad, wrench=np.zeros(6)))
