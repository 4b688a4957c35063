"""Do the controller's model (Pinocchio) and the plant (MuJoCo) describe the same robot?

Both are built from one description, but two parsers read it: MuJoCo may balance an inertia
that violates the triangle inequality, floor a massless body, or import a joint differently.
:func:`check_agreement` compares the joint-space inertia ``M(q)`` and the bias forces
``C(q, q̇) q̇ + g(q)`` at random states, and, where they differ, each link's inertia, each
joint's axis and anchor, and each joint's armature, so a disagreement names its link and its
cause.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import mujoco
import numpy as np
import pinocchio as pin

from roboctl.errors import RobotFileWarning
from roboctl.models.description import RobotDescription
from roboctl.plants.mujoco_model import joint_axis, mujoco_model
from roboctl.types import FloatArray

#: Relative disagreement in ``M`` and the bias forces beyond which the check warns: two exact
#: descriptions of one robot agree to round-off (1e-15 relative); 1e-8 leaves room for the
#: floors of massless links (1e-12 kg) and for parsers that round decimals.
TOLERANCE = 1e-8


class Agreement(NamedTuple):
    """The result of :func:`check_agreement`.

    Attributes:
        mass_matrix_error: ``max |M_plant − M_model| / max |M_model|`` over the states [-].
        bias_error: ``max |b_plant − b_model| / max |b_model|`` over the states [-].
        causes: One line per link or joint found to differ, naming it and the cause.
        samples: Number of random states compared.
    """

    mass_matrix_error: float
    bias_error: float
    causes: tuple[str, ...]
    samples: int

    @property
    def ok(self) -> bool:
        """Whether model and plant agree within :data:`TOLERANCE`."""
        return self.mass_matrix_error <= TOLERANCE and self.bias_error <= TOLERANCE

    def summary(self) -> str:
        """One line: the errors and, if they disagree, the first cause."""
        line = (
            f"M agrees to {self.mass_matrix_error:.1e}, bias forces to {self.bias_error:.1e} "
            f"(relative, {self.samples} random states)"
        )
        if self.ok:
            return line
        cause = self.causes[0] if self.causes else "no single link explains it"
        more = f" (+{len(self.causes) - 1} more)" if len(self.causes) > 1 else ""
        return f"{line}: {cause}{more}"


def agreement(description: RobotDescription) -> Agreement:
    """:func:`check_agreement` of ``description``, computed (and warned about) once per
    description object: sweeps and trial runs build many plants of one robot."""
    key = id(description)
    cached = _CHECKED.get(key)
    if cached is None or cached[0] is not description:
        if len(_CHECKED) >= _CACHE_SIZE:
            del _CHECKED[next(iter(_CHECKED))]  # the oldest
        cached = _CHECKED[key] = (description, check_agreement(description))
    return cached[1]


#: Checked descriptions by ``id`` (each entry keeps its description alive, so ids stay unique).
_CHECKED: dict[int, tuple[RobotDescription, Agreement]] = {}
_CACHE_SIZE = 32


def check_agreement(
    description: RobotDescription,
    plant_model: mujoco.MjModel | None = None,
    *,
    samples: int = 20,
    seed: int = 0,
    warn: bool = True,
) -> Agreement:
    """Compare the description's Pinocchio model with its MuJoCo model.

    Args:
        description: The robot.
        plant_model: The MuJoCo model (compiled from the description when ``None``); it
            must carry no perturbation (mass scale, payload).
        samples: Random states ``q`` (within finite limits, else ±π) and ``q̇`` (±1 rad/s).
        seed: Seed of the random states.
        warn: Issue a :class:`~roboctl.errors.RobotFileWarning` when they disagree.
    """
    m = mujoco_model(description) if plant_model is None else plant_model
    d = mujoco.MjData(m)
    model = description.pinocchio_model()
    data = model.createData()
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -np.pi)
    hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, np.pi)
    lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
    M_plant = np.zeros((m.nv, m.nv))
    m_error = b_error = 0.0
    for _ in range(samples):
        q = rng.uniform(lo, hi)
        v = rng.uniform(-1.0, 1.0, model.nv)
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M_plant)
        M_model = pin.crba(model, data, q)
        M_model = np.triu(M_model) + np.triu(M_model, 1).T
        bias = pin.nonLinearEffects(model, data, q, v)
        m_error = max(m_error, _relative(M_plant, M_model))
        b_error = max(b_error, _relative(np.array(d.qfrc_bias), bias))
    causes: tuple[str, ...] = ()
    if max(m_error, b_error) > TOLERANCE:
        causes = tuple(_causes(model, m))
    result = Agreement(m_error, b_error, causes, samples)
    if warn and not result.ok:
        warnings.warn(
            f"{description.source or description.name}: the model and the MuJoCo plant "
            f"disagree: {result.summary()}",
            RobotFileWarning,
            stacklevel=2,
        )
    return result


def _relative(a: FloatArray, b: FloatArray) -> float:
    scale = max(float(np.abs(b).max()), 1e-12)
    return float(np.abs(a - b).max()) / scale


def _causes(model: pin.Model, m: mujoco.MjModel) -> list[str]:
    """Per joint, compared at the zero posture in world axes: armature, axis and anchor, and
    the spatial inertia of everything the joint moves before the next joint."""
    causes = []
    data = model.createData()
    q = np.zeros(model.nq)
    pin.forwardKinematics(model, data, q)
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    body_inertias = _mujoco_link_inertias(m, d)
    for j in range(1, model.njoints):
        name = model.names[j]
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            causes.append(f"joint {name!r} is missing from the plant")
            continue
        dof = int(m.jnt_dofadr[jid])
        model_armature = float(model.armature[model.joints[j].idx_v])
        if abs(m.dof_armature[dof] - model_armature) > 1e-12:
            causes.append(
                f"joint {name!r}: armature {m.dof_armature[dof]:g} in the plant, "
                f"{model_armature:g} in the model (a parser dropped it)"
            )
        placement = data.oMi[j]
        axis = placement.rotation @ joint_axis(model, j)
        if not np.allclose(axis, d.xaxis[jid], atol=1e-9) or not np.allclose(
            placement.translation, d.xanchor[jid], atol=1e-9
        ):
            causes.append(
                f"joint {name!r}: MuJoCo imports its axis or position differently "
                f"(axis {np.round(d.xaxis[jid], 6).tolist()} vs {np.round(axis, 6).tolist()})"
            )
        link = placement.act(model.inertias[j])
        body = int(m.jnt_bodyid[jid])
        plant = body_inertias.get(body)
        if plant is None or not np.allclose(link.matrix(), plant.matrix(), atol=1e-9):
            causes.append(_inertia_cause(m, body, model.inertias[j]))
    return causes


def _inertia_cause(m: mujoco.MjModel, body: int, inertia: pin.Inertia) -> str:
    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body)
    moments = np.sort(np.linalg.eigvalsh(inertia.inertia))
    if moments[0] + moments[1] < moments[2] * (1 - 1e-9):
        return (
            f"link {name!r}: its principal inertia {np.round(moments, 6).tolist()} violates the "
            "triangle inequality A + B ≥ C, and MuJoCo balanced it; fix the file's inertia"
        )
    if inertia.mass < 1e-9:
        return f"link {name!r}: massless in the file; the plant gives it MuJoCo's minimum mass"
    return (
        f"link {name!r}: mass {m.body_mass[body]:g} kg in the plant vs {inertia.mass:g} kg in the "
        "model, or a different centre of mass or inertia (the two parsers read it differently)"
    )


def _mujoco_link_inertias(m: mujoco.MjModel, d: mujoco.MjData) -> dict[int, pin.Inertia]:
    """World-frame spatial inertia of each jointed body plus the jointless bodies welded to it."""
    inertias: dict[int, pin.Inertia] = {}
    for body in range(1, m.nbody):
        owner = body
        while m.body_jntnum[owner] == 0 and owner != 0:
            owner = int(m.body_parentid[owner])
        if owner == 0:
            continue
        rotation = d.ximat[body].reshape(3, 3)
        inertia = pin.Inertia(
            float(m.body_mass[body]),
            np.zeros(3),
            rotation @ np.diag(m.body_inertia[body]) @ rotation.T,
        )
        world = pin.SE3(np.eye(3), np.array(d.xipos[body])).act(inertia)
        inertias[owner] = inertias[owner] + world if owner in inertias else world
    return inertias
