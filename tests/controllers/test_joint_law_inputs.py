"""Every joint-space law checks its inputs the same way: a state of the wrong size is a
DimensionMismatch naming the law (one shared check), and a tool reference where a joint
reference belongs is a MissingJointReference naming the law."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from roboctl.controllers.gains import PDGains
from roboctl.controllers.joint.adaptive import AdaptiveController, AdaptiveGains
from roboctl.controllers.joint.computed_torque import ComputedTorqueController
from roboctl.controllers.joint.hinf import HInfinityController, HInfinityDesign
from roboctl.controllers.joint.joint_impedance import (
    JointImpedanceController,
    JointImpedanceGains,
)
from roboctl.controllers.joint.mpc import MPCController, MPCSettings
from roboctl.controllers.joint.pd_gravity import PDGravityController
from roboctl.controllers.joint.pid import PIDController, PIDGains
from roboctl.controllers.joint.sliding_mode import SlidingModeController, SlidingModeGains
from roboctl.controllers.references import MissingJointReference
from roboctl.errors import DimensionMismatch
from roboctl.models import load_robot
from roboctl.types import JointReference, RobotState, TaskReference

PERIOD = 1e-3  # [s]
LAWS = {
    "PDGravityController": lambda m: PDGravityController(m, PDGains.critically_damped(m)),
    "ComputedTorqueController": lambda m: ComputedTorqueController(
        m, ComputedTorqueController.default_gains(m)
    ),
    "PIDController": lambda m: PIDController(m, PIDGains.defaults(m), control_period=PERIOD),
    "JointImpedanceController": lambda m: JointImpedanceController(
        m, JointImpedanceGains.defaults(m)
    ),
    "SlidingModeController": lambda m: SlidingModeController(m, SlidingModeGains.defaults(m)),
    "AdaptiveController": lambda m: AdaptiveController(
        m, AdaptiveGains.defaults(m), control_period=PERIOD
    ),
    "HInfinityController": lambda m: HInfinityController(
        m, HInfinityDesign.defaults(m), control_period=PERIOD
    ),
    "MPCController": lambda m: MPCController(m, MPCSettings.defaults(m), control_period=PERIOD),
}


@pytest.mark.parametrize("name", LAWS)
def test_a_state_of_the_wrong_size_names_the_law(name):
    model = load_robot("planar2")
    law = LAWS[name](model)
    law.reset(RobotState(0.0, model.home, np.zeros(2)))  # the right size passes
    with pytest.raises(DimensionMismatch, match=rf"^{name} state\.q has shape \(3,\)"):
        law.reset(RobotState(0.0, np.zeros(3), np.zeros(2)))
    with pytest.raises(DimensionMismatch, match=rf"^{name} state\.v has shape \(1,\)"):
        law.reset(RobotState(0.0, model.home, np.zeros(1)))


@pytest.mark.parametrize("name", LAWS)
def test_a_tool_reference_is_refused_by_name(name):
    model = load_robot("planar2")
    law = LAWS[name](model)
    state = RobotState(0.0, model.home, np.zeros(2))
    law.reset(state)
    law.compute(state, JointReference(0.0, model.home, np.zeros(2), np.zeros(2)))
    tool = TaskReference(0.0, pin.SE3.Identity(), np.zeros(6), np.zeros(6), model.home)
    with pytest.raises(MissingJointReference, match=rf"^{name} needs a joint reference") as info:
        law.compute(state, tool)
    assert (info.value.law, info.value.got) == (name, "TaskReference")
    assert "\n" not in str(info.value)
