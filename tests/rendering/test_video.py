"""Headless video of a run: the MP4's frame count, size, content and motion; the overlays; the
OpenGL backend choice and its error message. Rendering must work on CI (EGL from apt), so
nothing here skips."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import imageio.v2 as imageio
import mujoco
import numpy as np
import pytest

from roboctl.experiments.scenario import Scenario, run_scenario
from roboctl.models.description import RobotDescription
from roboctl.plants.contact import table
from roboctl.rendering import (
    OffscreenRenderer,
    RenderingUnavailable,
    RenderScene,
    render_video,
    select_gl_backend,
)
from roboctl.rendering.scene import PATH_SEGMENTS, frame_times, sample_frames
from roboctl.runtime.run_log import RunLog

WIDTH, HEIGHT, FPS = 320, 240, 30

#: A frame MuJoCo draws of a model without lights or geometry has a pixel standard deviation
#: of ~0.5 (of 255; measured in the issue); ours has a sky gradient, a checker floor and the
#: arm, ~15. Ten times the blank one separates the two with room for codec noise.
MIN_PIXEL_STD = 5.0
#: H.264 at CRF 23 moves a static pixel by a few grey levels; the arm (white and orange links)
#: against the sky and floor differs by far more than this where it moved.
MIN_MOVED_DIFFERENCE = 25.0


@pytest.fixture(scope="module")
def panda_run() -> tuple[RunLog, RobotDescription]:
    scenario = Scenario().with_overrides({"duration": 2.0})
    return run_scenario(scenario).log, scenario.robot.description()


@pytest.fixture(scope="module")
def video(
    panda_run: tuple[RunLog, RobotDescription], tmp_path_factory: pytest.TempPathFactory
) -> list[np.ndarray]:
    log, description = panda_run
    path = tmp_path_factory.mktemp("video") / "run.mp4"
    written = render_video(log, description, path, fps=FPS, width=WIDTH, height=HEIGHT)
    assert written == path
    assert path.stat().st_size > 0
    return [np.asarray(f) for f in imageio.mimread(str(path), format="FFMPEG", memtest=False)]


def test_two_second_run_gives_sixty_frames_of_the_requested_size(video: list[np.ndarray]) -> None:
    assert len(video) == 2 * FPS
    assert all(frame.shape == (HEIGHT, WIDTH, 3) and frame.dtype == np.uint8 for frame in video)


def test_frames_are_not_blank(video: list[np.ndarray]) -> None:
    stds = [float(frame.std()) for frame in (video[0], video[len(video) // 2], video[-1])]
    assert min(stds) > MIN_PIXEL_STD, stds


def _arm_mask(renderer: OffscreenRenderer, frame: object) -> np.ndarray:
    """Pixels where the added links are: the frame with them against the frame without."""
    renderer.option.geomgroup[1] = 1
    with_arm = renderer.render(frame).astype(int)  # type: ignore[arg-type]
    renderer.option.geomgroup[1] = 0
    without = renderer.render(frame).astype(int)  # type: ignore[arg-type]
    renderer.option.geomgroup[1] = 1
    mask: np.ndarray = np.abs(with_arm - without).sum(axis=2) > 30
    return mask


def test_the_arm_moves_between_first_and_last_frame(
    panda_run: tuple[RunLog, RobotDescription], video: list[np.ndarray]
) -> None:
    log, description = panda_run
    scene = RenderScene(description, log)
    frames = sample_frames(log, frame_times(log, FPS))
    with OffscreenRenderer(scene, WIDTH, HEIGHT) as renderer:
        first, last = _arm_mask(renderer, frames[0]), _arm_mask(renderer, frames[-1])
    # The arm is in view (at least 1 % of the image) in both frames ...
    assert first.mean() > 0.01
    assert last.mean() > 0.01
    # ... and the pixels it covers in one frame only changed in the video.
    moved = first ^ last
    assert moved.mean() > 0.002, "the default joint move (0.25 rad per joint) should show"
    difference = np.abs(video[-1].astype(int) - video[0].astype(int)).sum(axis=2)
    assert float(difference[moved].mean()) > MIN_MOVED_DIFFERENCE
    # Far from the arm nothing moves but the codec's noise (and the thin path changing colour).
    still = ~(first | last)
    assert float(difference[still].mean()) < float(difference[moved].mean()) / 4


def test_overlays_are_drawn_for_a_task_run_with_contact(
    panda_run: tuple[RunLog, RobotDescription],
) -> None:
    log, description = panda_run
    n = log.steps
    target = np.tile([0.4, 0.0, 0.3], (n, 1))
    wrench = np.zeros((n, 6))
    wrench[:, 2] = 15.0  # N, upwards: the table pushing on the tool
    task_log = dataclasses.replace(
        log,
        task_position_ref=target,
        task_rotation_ref=np.tile(np.eye(3).reshape(9), (n, 1)),
        wrench=wrench,
    )
    scene = RenderScene(description, task_log, environment=[table(height=0.1)])
    frame = sample_frames(task_log, np.array([1.0]))[0]
    scene.set_state(frame.q)
    mjv = mujoco.MjvScene(scene.model, maxgeom=1000)
    scene.add_overlays(mjv, frame)
    kinds = [int(mjv.geoms[i].type) for i in range(mjv.ngeom)]
    # a constant target: the path has repeated points, which draw no segment
    assert kinds.count(int(mujoco.mjtGeom.mjGEOM_BOX)) == 1  # the table
    assert kinds.count(int(mujoco.mjtGeom.mjGEOM_SPHERE)) == 1  # the target
    assert kinds.count(int(mujoco.mjtGeom.mjGEOM_ARROW)) == 1  # the force
    assert kinds.count(int(mujoco.mjtGeom.mjGEOM_CAPSULE)) == 3  # the target's axes
    arrow = next(mjv.geoms[i] for i in range(mjv.ngeom) if kinds[i] == mujoco.mjtGeom.mjGEOM_ARROW)
    # 15 N at 1 cm/N: a 15 cm arrow (mjv_connector puts the length in size[2])
    assert float(arrow.size[2]) == pytest.approx(0.15, rel=1e-6)


def test_joint_run_path_follows_the_reference(panda_run: tuple[RunLog, RobotDescription]) -> None:
    log, description = panda_run
    scene = RenderScene(description, log)
    assert scene.path.shape == (PATH_SEGMENTS + 1, 3)
    scene.set_state(log.q_ref[-1])
    assert np.allclose(scene.path[-1], scene.tool_position(), atol=1e-12)


def test_odd_sizes_are_refused_with_a_fix(
    panda_run: tuple[RunLog, RobotDescription], tmp_path: Path
) -> None:
    log, description = panda_run
    with pytest.raises(ValueError, match=r"width must be even .* try 322"):
        render_video(log, description, tmp_path / "x.mp4", width=321, height=240)
    assert not (tmp_path / "x.mp4").exists()


def test_no_backend_names_the_apt_packages() -> None:
    def broken(name: str) -> object:
        raise ImportError(f"libEGL.so.1 not found ({name})")

    with pytest.raises(RenderingUnavailable) as info:
        select_gl_backend({}, importer=broken)  # type: ignore[arg-type]
    message = str(info.value)
    assert "\n" not in message
    assert "libegl1 libegl-mesa0" in message
    assert "libosmesa6" in message
    assert "egl:" in message
    assert "osmesa:" in message


def test_a_users_mujoco_gl_is_respected() -> None:
    tried: list[str] = []

    def broken(name: str) -> object:
        tried.append(name)
        raise ImportError("no")

    with pytest.raises(RenderingUnavailable, match=r"MUJOCO_GL=osmesa cannot render .*libosmesa6"):
        select_gl_backend({"MUJOCO_GL": "osmesa"}, importer=broken)  # type: ignore[arg-type]
    assert tried == ["osmesa"]
    with pytest.raises(RenderingUnavailable, match="disables MuJoCo's rendering"):
        select_gl_backend({"MUJOCO_GL": "off"})


def test_egl_is_chosen_first_when_it_works() -> None:
    name, _ = select_gl_backend({})
    assert name == "egl"  # CI installs EGL (libegl1 libegl-mesa0 libgl1-mesa-dri)


TWO_LINK_URDF = """<robot name="arm">
  <link name="base"/>
  <link name="link1"><inertial><origin xyz="0 0 0.25"/><mass value="1"/>
    <inertia ixx="0.02" iyy="0.02" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="link2"><inertial><origin xyz="0 0 0.25"/><mass value="1"/>
    <inertia ixx="0.02" iyy="0.02" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool"/>
  <joint name="joint1" type="revolute"><parent link="base"/><child link="link1"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="5"/></joint>
  <joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="100" velocity="5"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="link2"/><child link="tool"/>
    <origin xyz="0 0 0.5"/></joint>
</robot>"""


@pytest.fixture(scope="module")
def urdf_scenario(tmp_path_factory: pytest.TempPathFactory) -> Scenario:
    path = tmp_path_factory.mktemp("urdf") / "arm.urdf"
    path.write_text(TWO_LINK_URDF)
    return Scenario().with_overrides({"robot.file": str(path), "duration": 1.0})


def test_a_urdf_robot_without_visual_geometry_is_drawn_and_moves(
    urdf_scenario: Scenario, tmp_path: Path
) -> None:
    log = run_scenario(urdf_scenario).log
    path = render_video(
        log, urdf_scenario.robot.description(), tmp_path / "arm.mp4", fps=FPS, width=160,
        height=120,
    )  # fmt: skip
    frames = [np.asarray(f) for f in imageio.mimread(str(path), format="FFMPEG", memtest=False)]
    assert len(frames) == FPS
    assert frames[0].shape == (120, 160, 3)
    assert min(float(f.std()) for f in frames) > MIN_PIXEL_STD
    difference = np.abs(frames[-1].astype(int) - frames[0].astype(int)).sum(axis=2)
    assert (difference > 3 * MIN_MOVED_DIFFERENCE).mean() > 0.002  # the links moved


@pytest.mark.parametrize("robot", ["panda", "ur5", "planar2", "urdf"])
def test_render_model_poses_the_tool_where_the_robot_model_does(
    robot: str, urdf_scenario: Scenario, rng: np.random.Generator
) -> None:
    description = (
        urdf_scenario.robot.description()
        if robot == "urdf"
        else Scenario().with_overrides({"robot": robot}).robot.description()
    )
    model = description.build_model()
    scene = RenderScene(description)
    for _ in range(5):
        q = rng.uniform(-1.0, 1.0, len(model.joint_names))
        scene.set_state(q)
        # the same kinematic tree compiled by MuJoCo and by Pinocchio: equal to rounding
        expected = model.frame_pose(q, model.tool_frame).translation
        assert np.allclose(scene.tool_position(), expected, atol=1e-9)
