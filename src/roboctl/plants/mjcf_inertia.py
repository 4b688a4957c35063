"""MJCF inertias as MuJoCo means them (for the description's MJCF parse; MuJoCo is
imported under ``plants`` only).

An MJCF body without an ``<inertial>`` element (or any body under ``<compiler
inertiafromgeom="true">``) takes its mass and inertia from its geoms; Pinocchio's MJCF parser
does not compute those, and would model such a link as massless. MuJoCo is the authority on
its own format, so those links take MuJoCo's compiled inertia. Explicit ``<inertial>``
elements keep Pinocchio's reading, so a file MuJoCo alters (a balanced inertia) still shows in
the model–plant agreement check.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin


def fill_geom_inertias(model: pin.Model, path: Path, root: ET.Element) -> list[str]:
    """Replace, in place, the inertia of every joint whose links take theirs from geoms.

    Returns:
        The names of the joints whose inertia was replaced.
    """
    compiler = root.find("compiler")
    mode = "auto" if compiler is None else compiler.get("inertiafromgeom", "auto")
    if mode == "false":
        return []
    implicit = {
        body.get("name")
        for body in root.iter("body")
        if mode == "true" or body.find("inertial") is None
    }
    if not implicit:
        return []
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)  # at qpos0, which Pinocchio's q = 0 matches for ref = 0
    data = model.createData()
    pin.forwardKinematics(model, data, np.zeros(model.nq))
    replaced = []
    for j in range(1, model.njoints):
        joint = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, model.names[j])
        if joint < 0:
            continue
        owner = int(m.jnt_bodyid[joint])
        group = [b for b in range(1, m.nbody) if _jointed_ancestor(m, b) == owner]
        names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in group}
        if not names & implicit:
            continue
        world = pin.Inertia.Zero()
        for body in group:
            rotation = d.ximat[body].reshape(3, 3)
            inertia = pin.Inertia(
                float(m.body_mass[body]),
                np.zeros(3),
                rotation @ np.diag(m.body_inertia[body]) @ rotation.T,
            )
            world += pin.SE3(np.eye(3), np.array(d.xipos[body])).act(inertia)
        model.inertias[j] = data.oMi[j].actInv(world)
        replaced.append(str(model.names[j]))
    return replaced


def _jointed_ancestor(m: mujoco.MjModel, body: int) -> int:
    """The body itself if it has a joint, else its nearest ancestor that has one (0: world)."""
    while body != 0 and m.body_jntnum[body] == 0:
        body = int(m.body_parentid[body])
    return body
