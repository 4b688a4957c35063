"""check_controller over every registered controller (as Gymnasium's check_env)."""

from __future__ import annotations

import numpy as np
import pytest

from roboctl.controllers import CONTROLLERS, Capability, Controller, build_controller
from roboctl.errors import DimensionMismatch, UnknownName
from roboctl.models import load_robot
from roboctl.types import Reference, RobotState

from ..conftest import ROBOTS, random_configuration


def check_controller(controller: Controller, model, rng: np.random.Generator) -> None:
    """Shapes, finite output, determinism, reset idempotence, declared requirements."""
    assert isinstance(controller, Controller)
    assert isinstance(type(controller).requires, Capability)
    assert controller.dof == model.dof
    states = []
    for k in range(5):
        q = random_configuration(model, rng)
        states.append(
            (
                RobotState(t=k * 1e-3, q=q, v=rng.uniform(-1, 1, model.dof)),
                Reference(
                    t=k * 1e-3,
                    q=random_configuration(model, rng),
                    v=rng.uniform(-1, 1, model.dof),
                    a=rng.uniform(-1, 1, model.dof),
                ),
            )
        )

    def run() -> list[np.ndarray]:
        controller.reset(states[0][0])
        return [controller.compute(s, r).tau.copy() for s, r in states]

    first = run()
    controller.reset(states[0][0])  # reset twice: idempotent
    second = run()
    for tau_a, tau_b in zip(first, second, strict=True):
        assert tau_a.shape == (model.dof,)
        assert np.isfinite(tau_a).all()
        np.testing.assert_array_equal(tau_a, tau_b)
    with pytest.raises(DimensionMismatch):
        controller.reset(RobotState(t=0.0, q=np.zeros(model.dof + 1), v=np.zeros(model.dof + 1)))


# `policy` needs a trained policy file: tests/learning/test_policy_controller.py runs the
# same check on one.
@pytest.mark.parametrize("name", sorted(set(CONTROLLERS) - {"policy"}))
@pytest.mark.parametrize("robot", ROBOTS)
def test_registered_controller_conforms(name, robot, rng):
    from .task_space.helpers import check_task_space_controller

    model = load_robot(robot)
    controller = build_controller(name, model)
    if CONTROLLERS[name].task_space:
        # Same checks, with tool references (and a wrench for laws that need one).
        check_task_space_controller(controller, model, rng)
    else:
        check_controller(controller, model, rng)


def test_unknown_controller_lists_the_known_ones():
    known = ", ".join(sorted(CONTROLLERS))
    with pytest.raises(UnknownName, match=f"unknown controller 'pdi'; known: {known}$"):
        build_controller("pdi", load_robot("planar2"))
