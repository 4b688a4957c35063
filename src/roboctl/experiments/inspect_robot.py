"""``roboctl robots --inspect``: what roboctl reads from a robot file, and whether the model and
the plant built from it agree."""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np
import pinocchio as pin

from roboctl.models.description import RobotDescription
from roboctl.plants.agreement import check_agreement
from roboctl.plants.mujoco_model import mujoco_model


def inspect_robot(description: RobotDescription) -> dict[str, Any]:
    """The facts of one robot as plain data (JSON-ready).

    Keys: ``name``, ``source``, ``dof``, ``joints`` (name, kind, position limits [rad or m],
    velocity [rad/s or m/s] and torque [N·m or N] limits, armature, damping, friction),
    ``locked`` (name → position), ``tool_frame``, ``links`` (name, mass [kg]),
    ``total_mass_kg``, ``agreement`` (the model–plant check), ``warnings`` (raised while
    loading the plant) and ``load_time_ms`` (description → model + plant).
    """
    start = time.perf_counter()
    model = description.build_model()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        plant_model = mujoco_model(description)
    load_ms = 1e3 * (time.perf_counter() - start)
    agreement = check_agreement(description, plant_model, warn=False)
    pinocchio = model.pinocchio_model
    limits = model.limits
    friction = description.friction
    joints = []
    for i, name in enumerate(model.joint_names):
        kind = pinocchio.joints[i + 1].shortname()
        joints.append(
            {
                "name": name,
                "kind": "continuous"
                if model.continuous[i]
                else ("prismatic" if kind.startswith("JointModelP") else "revolute"),
                "position_min": _number(limits.position_min[i]),
                "position_max": _number(limits.position_max[i]),
                "velocity_max": _number(limits.velocity_max[i]),
                "torque_max": _number(limits.torque_max[i]),
                "armature": float(model.armature[i]),
                "damping": float(getattr(friction, "viscous", np.zeros(model.dof))[i]),
                "friction": float(getattr(friction, "coulomb", np.zeros(model.dof))[i]),
            }
        )
    links = [
        {"name": _link_name(pinocchio, j), "mass_kg": float(pinocchio.inertias[j].mass)}
        for j in range(1, pinocchio.njoints)
    ]
    return {
        "name": description.name,
        "source": description.source,
        "dof": model.dof,
        "joints": joints,
        "locked": description.locked,
        "tool_frame": description.tool_frame,
        "links": links,
        "total_mass_kg": sum(link["mass_kg"] for link in links),
        "agreement": {
            "ok": agreement.ok,
            "mass_matrix_error": agreement.mass_matrix_error,
            "bias_error": agreement.bias_error,
            "samples": agreement.samples,
            "causes": list(agreement.causes),
            "summary": agreement.summary(),
        },
        "warnings": [str(w.message) for w in caught],
        "load_time_ms": load_ms,
    }


def _number(value: float) -> float | None:
    """A finite limit, or ``None`` (JSON has no infinity) for an unpublished one."""
    return float(value) if np.isfinite(value) else None


def _link_name(model: pin.Model, joint: int) -> str:
    """The link a joint moves: its body frame at the joint's origin, else the joint's name."""
    for frame in model.frames:
        if frame.parentJoint == joint and frame.type == pin.FrameType.BODY:
            return str(frame.name)
    return str(model.names[joint])
