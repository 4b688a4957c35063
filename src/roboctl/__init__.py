"""roboctl: manipulator control, from PID to learned policies, on Pinocchio and MuJoCo.

The ten-line tour::

    from roboctl import load_robot, robot_description, MujocoPlant, PDGains
    from roboctl import PDGravityController, QuinticTrajectory, simulate, summarize

    description = robot_description("panda")
    model = description.build_model()
    plant = MujocoPlant(description, friction=description.friction)
    controller = PDGravityController(model, PDGains.critically_damped(model))
    reference = QuinticTrajectory(model.home, model.home + 0.2, duration=2.0)
    log = simulate(plant, controller, reference, duration=3.0)
    print(summarize(log, model).to_dict())
"""

from typing import TYPE_CHECKING

from roboctl._lazy import lazy_exports

if TYPE_CHECKING:
    from roboctl.controllers import Capability, Controller, PDGains, PDGravityController
    from roboctl.errors import (
        DimensionMismatch,
        InvalidGains,
        NonFiniteValue,
        RoboctlError,
        RobotDescriptionError,
        SimulationDiverged,
        UnknownName,
    )
    from roboctl.experiments import Metrics, Setup, build_setup, summarize
    from roboctl.models import Payload, RobotDescription, RobotModel, load_robot, robot_description
    from roboctl.plants import JointSensors, MujocoPlant, Plant, RigidBodyPlant
    from roboctl.runtime import RunLog, simulate
    from roboctl.trajectories import QuinticTrajectory, Setpoint, Trajectory
    from roboctl.types import (
        JointReference,
        Reference,
        RobotState,
        SensorReading,
        TaskReference,
        TorqueCommand,
    )

__version__ = "0.1.0"

__all__ = [
    "Capability",
    "Controller",
    "DimensionMismatch",
    "InvalidGains",
    "JointReference",
    "JointSensors",
    "Metrics",
    "MujocoPlant",
    "NonFiniteValue",
    "PDGains",
    "PDGravityController",
    "Payload",
    "Plant",
    "QuinticTrajectory",
    "Reference",
    "RigidBodyPlant",
    "RoboctlError",
    "RobotDescription",
    "RobotDescriptionError",
    "RobotModel",
    "RobotState",
    "RunLog",
    "SensorReading",
    "Setpoint",
    "Setup",
    "SimulationDiverged",
    "TaskReference",
    "TorqueCommand",
    "Trajectory",
    "UnknownName",
    "build_setup",
    "load_robot",
    "robot_description",
    "simulate",
    "summarize",
]

lazy_exports(__name__, __file__)
