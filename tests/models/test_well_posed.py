"""check_mass_matrix: legal robots pass, and a joint that moves no inertia is named in one line
together with its link and the fix."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from roboctl.errors import RobotDescriptionError
from roboctl.models import DHConvention, DHLink, DHTable
from roboctl.models.builtin import PANDA_DH, PUMA560_DH, UR5_DH
from roboctl.models.well_posed import _random_configurations, check_mass_matrix


def planar(links: list[dict[str, object]]) -> pin.Model:
    """A planar arm (standard DH, α = 0: every joint about the base z axis)."""
    rows = tuple(
        DHLink(**{"a": 0.5, "alpha": 0.0, "d": 0.0, "com": np.zeros(3), **link})  # type: ignore[arg-type]
        for link in links
    )
    return DHTable(DHConvention.STANDARD, rows).build_pinocchio_model()


BODY = {"mass": 1.0, "inertia": np.eye(3) * 1e-2}
NOTHING = {"mass": 0.0, "inertia": np.zeros((3, 3))}


@pytest.mark.parametrize(
    ("name", "table"), [("panda", PANDA_DH), ("ur5", UR5_DH), ("puma560", PUMA560_DH)]
)
def test_published_tables_are_well_posed(name, table):
    check_mass_matrix(table.build_pinocchio_model(), name)


def test_a_leaf_link_with_nothing_to_move_is_refused_by_name():
    with pytest.raises(RobotDescriptionError) as caught:
        check_mass_matrix(planar([BODY, BODY, NOTHING]), "three_link.urdf")
    message = str(caught.value)
    assert message.startswith(
        "three_link.urdf: the joint-space inertia M(q) is singular at q = 0 and at all 8 random "
        "postures tried (smallest eigenvalue 0, largest "
    )
    assert message.endswith(
        "motion mostly of joint 'joint3' meets (almost) no inertia; give link 'link3' mass or "
        "inertia about its joint axis, or add armature to joint 'joint3'"
    )
    assert "\n" not in message


def test_the_puma560_without_armature_and_with_a_bare_last_link_is_refused():
    # The published last link with its inertia removed: its 0.09 kg lie on the joint-6 axis
    # (r6 along z6 = z5), so mass alone moves nothing about that axis.
    last = dataclasses.replace(PUMA560_DH.links[5], inertia=np.zeros((3, 3)), armature=0.0)
    table = dataclasses.replace(PUMA560_DH, links=(*PUMA560_DH.links[:5], last))
    with pytest.raises(RobotDescriptionError, match=r"joint 'joint6' meets .* link 'link6'"):
        check_mass_matrix(table.build_pinocchio_model(), "puma560")
    # Each of the three remedies the message names makes it well-posed again.
    axis_only = np.diag([0.0, 0.0, 0.04e-3])  # about z6, the joint axis
    for fixed in (
        dataclasses.replace(last, armature=1e-3),
        dataclasses.replace(last, inertia=axis_only),
        dataclasses.replace(last, com=np.array([0.01, 0.0, 0.032])),  # mass off the axis
    ):
        table = dataclasses.replace(PUMA560_DH, links=(*PUMA560_DH.links[:5], fixed))
        check_mass_matrix(table.build_pinocchio_model(), "puma560")


def test_massless_links_inside_the_chain_are_fine_unless_only_the_tip_is_left():
    # Joint 1 still moves links 2 and 3: only a joint that moves no inertia is singular.
    check_mass_matrix(planar([NOTHING, BODY, BODY]), "arm")
    # With links 1 and 2 massless, three joints drive the one body's three planar freedoms;
    # stretched out (q = 0) the arm is at a kinematic singularity and the motion (1, -2, 1)
    # moves nothing. That is a model with no forward dynamics at its zero posture.
    with pytest.raises(RobotDescriptionError, match=r"at q = 0, though not .* joint 'joint2'"):
        check_mass_matrix(planar([NOTHING, NOTHING, BODY]), "arm")


def test_inertia_about_other_axes_does_not_help():
    # A leaf rod whose only moment is about x3, perpendicular to its joint (z): M stays singular.
    rod = {"mass": 0.0, "inertia": np.diag([1.0, 0.0, 0.0])}
    with pytest.raises(RobotDescriptionError, match="joint 'joint2'"):
        check_mass_matrix(planar([BODY, rod]), "arm")


def _one_joint(name: str, link: str) -> pin.Model:
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), name)
    model.appendBodyToJoint(joint, pin.Inertia(1.0, np.zeros(3), np.eye(3)), pin.SE3.Identity())
    model.addFrame(pin.Frame(link, joint, pin.SE3.Identity(), pin.FrameType.BODY))
    return model


def test_an_indefinite_inertia_from_a_file_is_named():
    # DHLink and pin.Inertia's constructor refuse this inertia; a model edited in place (or
    # read by another parser) need not have been through either.
    model = _one_joint("wrist", "hand")
    inertia = model.inertias[1]
    inertia.inertia = np.diag([1.0, 1.0, -1.0])
    model.inertias[1] = inertia
    with pytest.raises(RobotDescriptionError) as caught:
        check_mass_matrix(model, "hand.urdf")
    assert str(caught.value) == (
        "hand.urdf: the joint-space inertia M(q) is not positive definite at q = 0 (smallest "
        "eigenvalue -1, largest -1), along joint 'wrist'; check the inertia of link 'hand' and "
        "the links beyond it: each must be positive semi-definite"
    )


def test_non_finite_dynamics_are_refused():
    model = _one_joint("wrist", "hand")
    inertia = model.inertias[1]
    inertia.mass = float("nan")
    model.inertias[1] = inertia
    with pytest.raises(
        RobotDescriptionError, match=r"hand.urdf: the joint-space inertia M\(q\) has"
    ):
        check_mass_matrix(model, "hand.urdf")


def test_the_message_tells_a_missing_inertia_from_a_singular_posture():
    # Link 2 is a point mass on joint 2's axis (com along z2 = z1): joint 2 moves nothing,
    # whatever q is.
    rows = (
        DHLink(a=0.0, alpha=np.pi / 2, d=0.0, com=np.zeros(3), **BODY),  # type: ignore[arg-type]
        DHLink(a=0.0, alpha=0.0, d=0.0, mass=1.0, com=[0, 0, -0.3], inertia=np.zeros((3, 3))),
    )
    everywhere = DHTable(DHConvention.STANDARD, rows).build_pinocchio_model()
    with pytest.raises(RobotDescriptionError, match=r"at q = 0 and at all 8 random postures tri"):
        check_mass_matrix(everywhere, "arm")
    with pytest.raises(RobotDescriptionError, match=r"at q = 0 \(smallest .* joint 'joint2'"):
        check_mass_matrix(everywhere, "arm", samples=0)  # q = 0 alone
    # Three parallel joints driving one body are singular only when stretched out (q = 0).
    with pytest.raises(RobotDescriptionError, match=r"at q = 0, though not at 8 of 8 random pos"):
        check_mass_matrix(planar([NOTHING, NOTHING, BODY]), "arm")


def test_random_postures_lie_within_the_limits_and_within_pi_where_unbounded():
    model = planar([BODY, BODY, BODY])
    model.lowerPositionLimit = np.array([-0.1, 1.0, -np.inf])
    model.upperPositionLimit = np.array([0.2, 1.5, np.inf])
    q = np.array(_random_configurations(model, 200, seed=3))
    assert q.shape == (200, 3)
    assert (q[:, 0] >= -0.1).all()
    assert (q[:, 0] <= 0.2).all()
    assert (q[:, 1] >= 1.0).all()
    assert (q[:, 1] <= 1.5).all()
    assert (np.abs(q[:, 2]) <= np.pi).all()
    assert np.ptp(q[:, 2]) > np.pi
    # Pinocchio's own "no limit" (±DBL_MAX, as a DH model has) is unbounded too.
    default = np.array(_random_configurations(planar([BODY]), 50, seed=3))
    assert (np.abs(default) <= np.pi).all()
    # Deterministic under the seed.
    np.testing.assert_array_equal(q, _random_configurations(model, 200, seed=3))


def test_a_continuous_joint_with_nq_unequal_nv_is_checked_too():
    # RUBZ: q = (cos θ, sin θ), nv = 1 (how Pinocchio's URDF parser reads `continuous`).
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRUBZ(), pin.SE3.Identity(), "turntable")
    body = pin.Inertia(1.0, np.array([0.3, 0, 0]), np.eye(3) * 1e-2)
    model.appendBodyToJoint(j1, body, pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([0.5, 0, 0])), "finger")
    model.appendBodyToJoint(j2, pin.Inertia.Zero(), pin.SE3.Identity())
    model.addFrame(pin.Frame("finger_link", j2, pin.SE3.Identity(), pin.FrameType.BODY))
    assert (model.nq, model.nv) == (3, 2)
    with pytest.raises(RobotDescriptionError, match=r"joint 'finger' .* link 'finger_link'"):
        check_mass_matrix(model, "table.urdf")
    model.armature = np.array([0.0, 1e-3])
    check_mass_matrix(model, "table.urdf")
