"""Robot models on Pinocchio: loaders, DH tables, built-in robots, friction and limits."""

from typing import TYPE_CHECKING

from roboctl._lazy import lazy_exports

if TYPE_CHECKING:
    from roboctl.models.builtin import BUILTIN_ROBOTS, load_robot, robot_description
    from roboctl.models.description import RobotDescription
    from roboctl.models.dh import DHConvention, DHFlange, DHLink, DHTable, DHTableError
    from roboctl.models.friction import JointFriction, SigmoidFriction, ViscousCoulombFriction
    from roboctl.models.limits import JointLimits
    from roboctl.models.robot_model import DynamicsTerms, OperationalSpaceTerms, Payload, RobotModel

__all__ = [
    "BUILTIN_ROBOTS",
    "DHConvention",
    "DHFlange",
    "DHLink",
    "DHTable",
    "DHTableError",
    "DynamicsTerms",
    "JointFriction",
    "JointLimits",
    "OperationalSpaceTerms",
    "Payload",
    "RobotDescription",
    "RobotModel",
    "SigmoidFriction",
    "ViscousCoulombFriction",
    "load_robot",
    "robot_description",
]

lazy_exports(__name__, __file__)
