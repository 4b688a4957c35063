"""package:// and file:// URIs resolve by the ROS conventions, in a documented order."""

from __future__ import annotations

import os

from roboctl.models.packages import PackageResolver


def make_package(root, name, *, manifest=False):
    folder = root / (f"{name}_src" if manifest else name)
    (folder / "meshes").mkdir(parents=True)
    (folder / "meshes" / "a.stl").write_bytes(b"")
    if manifest:
        (folder / "package.xml").write_text(f"<package><name>{name}</name></package>")
    return folder


def test_explicit_paths_come_first_then_ros_then_ament_then_the_file_itself(tmp_path):
    robot = tmp_path / "arm_description" / "urdf" / "arm.urdf"
    robot.parent.mkdir(parents=True)
    robot.write_text("<robot/>")
    (tmp_path / "arm_description" / "meshes").mkdir()
    (tmp_path / "arm_description" / "meshes" / "a.stl").write_bytes(b"")
    explicit = make_package(tmp_path / "explicit", "arm_description")
    ros = make_package(tmp_path / "ros", "arm_description")
    ament = make_package(tmp_path / "ament" / "share", "arm_description")
    uri = "package://arm_description/meshes/a.stl"
    env = {
        "ROS_PACKAGE_PATH": str(tmp_path / "ros"),
        "AMENT_PREFIX_PATH": str(tmp_path / "ament"),
    }
    assert PackageResolver(robot, [tmp_path / "explicit"], env).resolve(uri) == (
        explicit / "meshes" / "a.stl"
    )
    assert PackageResolver(robot, [], env).resolve(uri) == ros / "meshes" / "a.stl"
    only_ament = {"AMENT_PREFIX_PATH": env["AMENT_PREFIX_PATH"]}
    assert PackageResolver(robot, [], only_ament).resolve(uri) == ament / "meshes" / "a.stl"
    # Nothing configured: the URDF lives in its package, found by walking up.
    assert PackageResolver(robot, [], {}).resolve(uri) == (
        tmp_path / "arm_description" / "meshes" / "a.stl"
    )


def test_a_package_is_known_by_its_manifest_name_and_misses_are_none(tmp_path):
    robot = tmp_path / "arm.urdf"
    folder = make_package(tmp_path / "ws", "arm_description", manifest=True)
    resolver = PackageResolver(robot, [folder], {})
    assert resolver.resolve("package://arm_description/meshes/a.stl") == folder / "meshes/a.stl"
    assert resolver.resolve("package://arm_description/meshes/b.stl") is None
    assert resolver.resolve("package://other/meshes/a.stl") is None
    assert "the directories above" in resolver.searched("other")


def test_file_uris_and_relative_paths(tmp_path):
    robot = tmp_path / "arm.urdf"
    (tmp_path / "m.stl").write_bytes(b"")
    resolver = PackageResolver(robot, [], {})
    assert resolver.resolve(f"file://{tmp_path}/m.stl") == tmp_path / "m.stl"
    assert resolver.resolve("m.stl") == tmp_path / "m.stl"
    assert os.path.isabs(str(resolver.resolve("m.stl")))
