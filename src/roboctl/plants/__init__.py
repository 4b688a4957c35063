"""Plants: the robot as it really is (MuJoCo) or as the exact rigid-body model says."""

from typing import TYPE_CHECKING

from roboctl._lazy import lazy_exports

if TYPE_CHECKING:
    from roboctl.plants.contact import ContactSurface, incline, table, wall
    from roboctl.plants.delayed_plant import DelayedPlant, DelayStart
    from roboctl.plants.force_sensor import ForceTorqueSensor
    from roboctl.plants.mujoco_plant import MujocoIntegrator, MujocoPlant
    from roboctl.plants.plant import Brakes, ExactReadings, Plant
    from roboctl.plants.rigid_body_plant import RigidBodyIntegrator, RigidBodyPlant
    from roboctl.plants.sensors import JointSensors

__all__ = [
    "Brakes",
    "ContactSurface",
    "DelayStart",
    "DelayedPlant",
    "ExactReadings",
    "ForceTorqueSensor",
    "JointSensors",
    "MujocoIntegrator",
    "MujocoPlant",
    "Plant",
    "RigidBodyIntegrator",
    "RigidBodyPlant",
    "incline",
    "table",
    "wall",
]

lazy_exports(__name__, __file__)
