"""check_controller over every registered controller (as Gymnasium's check_env)."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.capability import Capability
from roboctl.controllers import Controller
from roboctl.errors import DimensionMismatch, UnknownName
from roboctl.experiments.registry import CONTROLLERS, build_controller
from roboctl.models import load_robot
from roboctl.types import JointReference, Reference, RobotState

from ..conftest import ROBOTS, random_configuration


def check_controller(
    controller: Controller, model, rng: np.random.Generator, *, task_space: bool = False
) -> None:
    """Shapes, finite output, determinism, reset idempotence, declared requirements.

    ``task_space`` says which reference the law is fed — joint references, or tool references
    (with a measured wrench for a law that requires one) — and which one it must declare
    it requires."""
    from .task_space.helpers import random_task_reference

    assert isinstance(controller, Controller)
    requires = controller.requires
    assert isinstance(requires, Capability)
    wanted, other = Capability.JOINT_REFERENCE, Capability.TASK_REFERENCE
    if task_space:
        wanted, other = other, wanted
    assert wanted in requires
    assert other not in requires
    assert controller.dof == model.dof
    needs_wrench = Capability.FT_SENSOR in requires
    states: list[tuple[RobotState, Reference]] = []
    for k in range(5):
        t, q = k * 1e-3, random_configuration(model, rng)
        wrench = rng.uniform(-5, 5, 6) if needs_wrench else None
        state = RobotState(t=t, q=q, v=rng.uniform(-1, 1, model.dof), wrench=wrench)
        reference: Reference
        if task_space:
            reference = random_task_reference(model, rng, t, q)
        else:
            reference = JointReference(
                t=t,
                q=random_configuration(model, rng),
                v=rng.uniform(-1, 1, model.dof),
                a=rng.uniform(-1, 1, model.dof),
            )
        states.append((state, reference))

    def run() -> tuple[list[np.ndarray], list[np.ndarray]]:
        controller.reset(states[0][0])
        handed_out = [controller.compute(s, r).tau for s, r in states]
        return [tau.copy() for tau in handed_out], handed_out

    first, handed_out = run()
    # The engine's log keeps the torque arrays a law hands out (it copies nothing per tick):
    # a law must never write into one it has returned.
    for tau_now, tau_then in zip(handed_out, first, strict=True):
        np.testing.assert_array_equal(tau_now, tau_then)
    controller.reset(states[0][0])  # reset twice: idempotent
    second, _ = run()
    for tau_a, tau_b in zip(first, second, strict=True):
        assert tau_a.shape == (model.dof,)
        assert np.isfinite(tau_a).all()
        np.testing.assert_array_equal(tau_a, tau_b)
    bad = np.zeros(model.dof + 1)
    wrench = np.zeros(6) if needs_wrench else None
    with pytest.raises(DimensionMismatch):
        controller.reset(RobotState(t=0.0, q=bad, v=bad, wrench=wrench))


# `policy` needs a trained policy file: tests/learning/test_policy_controller.py runs the
# same check on one.
@pytest.mark.parametrize("name", sorted(set(CONTROLLERS) - {"policy"}))
@pytest.mark.parametrize("robot", ROBOTS)
def test_registered_controller_conforms(name, robot, rng):
    from .task_space.helpers import check_task_space_controller

    model = load_robot(robot)
    controller = build_controller(name, model).controller
    if CONTROLLERS[name].task_space:
        # Same checks, with tool references (and a wrench for laws that need one), plus
        # MissingTaskReference for a joint reference.
        check_task_space_controller(controller, model, rng)
    else:
        check_controller(controller, model, rng)


def test_unknown_controller_lists_the_known_ones():
    known = ", ".join(sorted(CONTROLLERS))
    with pytest.raises(UnknownName, match=f"unknown controller 'pdi'; known: {known}$"):
        build_controller("pdi", load_robot("planar2"))
