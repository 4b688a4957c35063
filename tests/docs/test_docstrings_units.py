"""Meta-test: public docstrings that deal in physical quantities say their units.

The rule, applied to every public class, function, method and property of the physics-facing
packages (``controllers``, ``models``, ``plants``, ``estimators``, ``trajectories``):

* A callable **deals in physical quantities** when one of its parameters has a physical name
  (``q``, ``v``, ``tau``, ``duration``, ``stiffness``, ``..._kg``, … — see ``PHYSICAL``) or
  when it returns a float or an array (a property ``-> float``, a method ``-> FloatArray``).
  A class deals in them when its constructor does (or its dataclass fields are floats or
  arrays).
* Such a docstring must name a unit: a bracketed unit (``[rad]``, ``[N·m]``, ``[1/s]``,
  ``[N/m]``, ``[-]`` for dimensionless …) or the word "dimensionless".

Names that take no physical quantity (``dof -> int``, ``reset(state)``, enums, protocols of
methods only) are not held to it: the rule is there so that the API reference, generated from
these docstrings, tells every unit a user has to know. ``KNOWN_GAPS`` lists the names that
broke the rule when the rule was introduced; it may only shrink (the test fails on a stale
entry too, so fixing a docstring means deleting its line).
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
import typing

import roboctl

PACKAGES = (
    "controllers", "models", "plants", "estimators", "trajectories", "rendering", "batch",
)  # fmt: skip

#: A bracketed unit such as [rad], [N·m], [1/s], [kg·m²], [-], or the word "dimensionless".
UNIT = re.compile(
    r"\[(?:[^\[\]]*?(?:rad|deg|m|s|N|kg|J|W|Hz|µs|mm|counts|1/)[^\[\]]*|-)\]|dimensionless"
)

#: Parameter names that carry a physical quantity (exact names, then suffixes).
PHYSICAL = {
    "q", "v", "a", "tau", "t", "q0", "v0", "q_ref", "v_ref", "a_ref", "q_setpoint", "dt",
    "duration", "control_period", "timestep", "plant_timestep", "period", "sample_period",
    "natural_frequency", "frequency", "bandwidth", "damping_ratio", "stiffness", "damping",
    "mass", "inertia", "force", "target_force", "wrench", "radius", "height", "angle",
    "length", "point", "velocity", "acceleration", "position", "time", "cutoff_hz",
    "translational_stiffness", "rotational_stiffness", "gain",
}  # fmt: skip
#: Return or field types that carry physical quantities: numbers, arrays, and the loop's
#: records of torques, states and references.
NUMERIC = r"\b(float|FloatArray|NDArray|ndarray|TorqueCommand|SensorReading|RobotState|Reference)\b"
PHYSICAL_SUFFIXES = ("_kg", "_n", "_nm", "_s", "_m", "_rad", "_rad_s", "_hz", "_max", "_std")

#: Names that did not state their units when this test was written (see the module
#: docstring). Fix the docstring, then delete the line.
KNOWN_GAPS: set[str] = {
    "roboctl.controllers.joint.adaptive.AdaptiveController.dynamic_parameter_estimate",
    "roboctl.controllers.joint.adaptive.AdaptiveController.estimate_history",
    "roboctl.controllers.joint.adaptive.AdaptiveController.initial_estimate",
    "roboctl.controllers.joint.hinf.HInfinityController.controller_state",
    "roboctl.controllers.joint.hinf.HInfinityController.gamma",
    "roboctl.controllers.task_space.target_impedance.TargetImpedance.with_stiffness",
    "roboctl.estimators.butterworth.ButterworthFilter.reset",
    "roboctl.estimators.butterworth.ButterworthFilter.update",
    "roboctl.estimators.estimator.Estimator.reset",
    "roboctl.estimators.estimator.Estimator.update",
    "roboctl.estimators.finite_difference.FilteredDifferenceEstimator.reset",
    "roboctl.estimators.finite_difference.FilteredDifferenceEstimator.update",
    "roboctl.estimators.finite_difference.FiniteDifferenceEstimator.reset",
    "roboctl.estimators.finite_difference.FiniteDifferenceEstimator.update",
    "roboctl.estimators.kalman.KalmanVelocityEstimator.reset",
    "roboctl.estimators.kalman.KalmanVelocityEstimator.update",
    "roboctl.estimators.pipeline.EstimatorPipeline",
    "roboctl.estimators.pipeline.EstimatorPipeline.reset",
    "roboctl.estimators.pipeline.EstimatorPipeline.update",
    "roboctl.models.dh.DHFlange",
    "roboctl.models.robot_model.DynamicsTerms.frame_jacobian_world",
    "roboctl.models.robot_model.DynamicsTerms.solve_mass",
    "roboctl.models.robot_model.RobotModel.at",
    "roboctl.models.robot_model.RobotModel.check_q",
    "roboctl.models.robot_model.RobotModel.check_v",
    "roboctl.models.robot_model.RobotModel.frame_jacobian_local",
    "roboctl.models.robot_model.RobotModel.frame_jacobian_world",
    "roboctl.models.robot_model.RobotModel.frame_pose",
    "roboctl.models.robot_model.RobotModel.torque_regressor",
    "roboctl.plants.delayed_plant.DelayedPlant.ground_truth",
    "roboctl.plants.delayed_plant.DelayedPlant.reset",
    "roboctl.plants.mujoco_plant.MujocoPlant.ground_truth",
    "roboctl.plants.mujoco_plant.MujocoPlant.set_state",
    "roboctl.plants.plant.SimulatedPlant.ground_truth",
    "roboctl.plants.rigid_body_plant.RigidBodyPlant.ground_truth",
    "roboctl.plants.rigid_body_plant.RigidBodyPlant.tool_wrench",
    "roboctl.trajectories.fourier.FourierTrajectory.duration",
    "roboctl.trajectories.setpoint.Setpoint.duration",
    "roboctl.trajectories.setpoint.Setpoint.sample",
    "roboctl.trajectories.sinusoid.SinusoidTrajectory.duration",
    "roboctl.trajectories.task_space.PoseHold.duration",
    "roboctl.trajectories.task_space.PoseHold.sample",
}


def _is_numeric(annotation: object) -> bool:
    text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", "")
    text = str(text)
    return bool(re.search(NUMERIC, text))


def _physical(name: str) -> bool:
    return name in PHYSICAL or name.endswith(PHYSICAL_SUFFIXES)


def _function_deals_in_physics(function: typing.Callable[..., object]) -> bool:
    try:
        signature = inspect.signature(function)
    except (TypeError, ValueError):
        return False
    if any(_physical(name) for name in signature.parameters if name not in ("self", "cls")):
        return True
    return _is_numeric(signature.return_annotation)


def _class_deals_in_physics(cls: type) -> bool:
    fields = getattr(cls, "__dataclass_fields__", None)
    if fields and any(_is_numeric(field.type) for field in fields.values()):
        return True
    if "__init__" in vars(cls):
        return _function_deals_in_physics(vars(cls)["__init__"])
    return False


def physical_public_names() -> list[tuple[str, str]]:
    """``(qualified name, docstring)`` of every public name the rule applies to."""
    found = []
    for package in PACKAGES:
        root = importlib.import_module(f"roboctl.{package}")
        modules = [root.__name__] + [
            info.name for info in pkgutil.walk_packages(root.__path__, f"{root.__name__}.")
        ]
        for module_name in modules:
            if any(part.startswith("_") for part in module_name.split(".")):
                continue
            module = importlib.import_module(module_name)
            for name, obj in vars(module).items():
                if name.startswith("_") or getattr(obj, "__module__", None) != module_name:
                    continue
                qualified = f"{module_name}.{name}"
                if inspect.isfunction(obj) and _function_deals_in_physics(obj):
                    found.append((qualified, inspect.getdoc(obj) or ""))
                if not inspect.isclass(obj):
                    continue
                if _class_deals_in_physics(obj):
                    found.append((qualified, inspect.getdoc(obj) or ""))
                for attribute, member in vars(obj).items():
                    if attribute.startswith("_"):
                        continue
                    if isinstance(member, classmethod | staticmethod):
                        member = member.__func__
                    if isinstance(member, property) and member.fget is not None:
                        if _is_numeric(inspect.signature(member.fget).return_annotation):
                            found.append((f"{qualified}.{attribute}", member.__doc__ or ""))
                    elif inspect.isfunction(member) and _function_deals_in_physics(member):
                        found.append((f"{qualified}.{attribute}", inspect.getdoc(member) or ""))
    return found


def test_the_rule_covers_the_physics_facing_api():
    names = {name for name, _ in physical_public_names()}
    # The rule must reach the laws, the models and the plants, or it proves nothing.
    for expected in (
        "roboctl.controllers.gains.PDGains",
        "roboctl.controllers.joint.pd_gravity.PDGravityController.compute",
        "roboctl.models.robot_model.RobotModel.gravity",
        "roboctl.plants.rigid_body_plant.RigidBodyPlant.step",
    ):
        assert expected in names, f"{expected} escaped the units rule"


def test_physical_docstrings_state_their_units():
    missing = sorted(name for name, doc in physical_public_names() if not UNIT.search(doc))
    new = [name for name in missing if name not in KNOWN_GAPS]
    assert not new, (
        f"{len(new)} public docstrings deal in physical quantities without a unit "
        f"(add e.g. [rad], [N·m], [1/s] or [-]): {new}"
    )


def test_known_gaps_are_not_stale():
    names = dict(physical_public_names())
    fixed = sorted(n for n in KNOWN_GAPS if n not in names or UNIT.search(names[n]))
    assert not fixed, f"these names now state their units; delete them from KNOWN_GAPS: {fixed}"


def test_unit_pattern_accepts_units_and_rejects_prose():
    for text in ("[rad]", "[N·m]", "[1/s]", "[kg·m²]", "[-]", "[N, N·m]", "is dimensionless"):
        assert UNIT.search(text), text
    for text in ("see [the paper]", "a list [a, b]", "no unit here"):
        assert not UNIT.search(text), text


def test_every_public_roboctl_module_is_covered_or_exempt():
    # A new physics-facing subpackage must be added to PACKAGES (the rest of roboctl —
    # runtime, experiments, learning, the CLI — is checked for docstrings by
    # tests/test_project.py).
    subpackages = {
        info.name.split(".")[1]
        for info in pkgutil.iter_modules(roboctl.__path__, "roboctl.")
        if info.ispkg and not info.name.split(".")[1].startswith("_")
    }
    assert subpackages - set(PACKAGES) <= {"runtime", "experiments", "learning", "logs", "cli"}, (
        subpackages
    )
