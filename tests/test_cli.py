"""The roboctl command line, run in-process and as the installed console script."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from roboctl.cli import main

URDF = """<?xml version="1.0"?>
<robot name="two_link">
  <link name="base"/>
  <link name="upper">
    <inertial><origin xyz="0.25 0 0"/><mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <link name="lower">
    <inertial><origin xyz="0.2 0 0"/><mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="lower"/><origin xyz="0.5 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="20" velocity="5"/>
  </joint>
</robot>
"""

RUN_KEYS = {
    "rms_joint_error_rad",
    "max_joint_error_rad",
    "max_abs_torque_nm",
    "compute_time_us_p50",
    "compute_time_us_p99",
    "realtime_factor",
    "steps",
}


def test_robots_json_lists_every_built_in(capsys):
    assert main(["robots", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {row["name"]: row["dof"] for row in rows} == {
        "planar2": 2,
        "panda": 7,
        "ur5": 6,
        "iiwa14": 7,
    }
    assert all(row["source"] for row in rows)


def test_robots_table(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    assert "panda" in out
    assert "Gaz" in out


@pytest.mark.parametrize("robot", ["panda", "ur5", "iiwa14", "planar2"])
def test_run_json_reports_the_metrics(capsys, robot):
    assert main(["run", "--robot", robot, "--controller", "pd_gravity", "--duration", "2",
                 "--json"]) == 0  # fmt: skip
    result = json.loads(capsys.readouterr().out)
    assert result.keys() >= RUN_KEYS
    assert result["steps"] == 2000
    assert 0 < result["rms_joint_error_rad"] <= result["max_joint_error_rad"]
    # The move ends at 1 s; after a further second of hold, PD + exact gravity compensation
    # (ω = 20 rad/s, critically damped: e^{-20 t}(1 + 20 t) ≈ 4e-8) has settled.
    assert result["final_joint_error_rad"] < 1e-3
    assert result["compute_time_us_p50"] <= result["compute_time_us_p99"]


def test_run_takes_a_urdf_path_and_saves_the_log(tmp_path, capsys):
    path = tmp_path / "two_link.urdf"
    path.write_text(URDF)
    log = tmp_path / "run.npz"
    assert main(["run", "--robot", str(path), "--duration", "0.5", "--json",
                 "--log", str(log)]) == 0  # fmt: skip
    result = json.loads(capsys.readouterr().out)
    assert result["steps"] == 500
    assert log.is_file()


def test_run_takes_an_mjcf_path(capsys):
    from roboctl.models import robot_description

    path = robot_description("planar2").path
    assert main(["run", "--robot", str(path), "--duration", "0.2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["steps"] == 200


def test_run_table_shows_units(capsys):
    assert main(["run", "--robot", "planar2", "--duration", "0.2"]) == 0
    out = capsys.readouterr().out
    assert "[rad]" in out
    assert "real-time factor" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "--robot", "pnda"], "unknown robot 'pnda'; known: iiwa14, panda, planar2, ur5"),
        (["run", "--controller", "pdi"], "unknown controller 'pdi'; did you mean 'pid'?"),
        (["run", "--robot", "/no/such/arm.urdf"], "does not exist"),
        (["run", "--duration", "-1"], "duration: must be positive, got -1.0"),
        (["run", "--control-period", "0.0015"], "not an integer multiple"),
    ],
)
def test_bad_input_is_one_line_on_stderr(capsys, args, message):
    assert main(args) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("roboctl: error: ")
    assert message in lines[0]


def test_the_console_script_is_installed():
    # pip puts console scripts next to the interpreter it installed into.
    exe = Path(sys.executable).with_name("roboctl")
    assert exe.is_file(), f"no roboctl script at {exe}; install the package with pip first"
    out = subprocess.run([exe, "robots", "--json"], capture_output=True, text=True, check=True)
    assert len(json.loads(out.stdout)) == 4


def test_run_with_a_velocity_estimator_reports_its_error(capsys):
    assert main(["run", "--robot", "panda", "--duration", "1", "--encoder-counts", "65536",
                 "--velocity-estimator", "kalman", "--json"]) == 0  # fmt: skip
    with_estimator = json.loads(capsys.readouterr().out)
    assert 0 < with_estimator["rms_velocity_estimate_error_rad_s"] < 0.05
    assert main(["run", "--robot", "panda", "--duration", "1", "--json"]) == 0
    assert "rms_velocity_estimate_error_rad_s" not in json.loads(capsys.readouterr().out)


def test_encoder_options_are_validated(capsys):
    assert main(["run", "--encoder-counts", "-5", "--velocity-estimator", "kalman"]) == 2
    assert "sensors.encoder_counts: must be non-negative, got -5" in capsys.readouterr().err


def test_gains_can_be_overridden_by_name_and_typos_are_refused(capsys):
    assert main(["run", "--robot", "planar2", "--duration", "0.5", "--gain", "kp=400",
                 "--gain", "kd=40", "--json"]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["run", "--robot", "planar2", "--gain", "kq=400"]) == 2
    assert "unknown gain for PDGains 'kq'; known: kd, kp" in capsys.readouterr().err
    assert main(["run", "--robot", "planar2", "--gain", "kp"]) == 2
    assert "NAME=VALUE" in capsys.readouterr().err


@pytest.mark.parametrize("plant", ["mujoco", "rigid"])
def test_plant_side_model_error_degrades_pd_gravity_the_same_on_both_plants(capsys, plant):
    # PD + gravity compensates the nominal weight only: an unknown 2 kg payload and 30% heavier
    # links leave a steady-state sag of about Kp⁻¹ Δg, far above the nominal run's error.
    args = ["run", "--robot", "panda", "--duration", "2", "--plant", plant, "--json"]
    assert main(args) == 0
    nominal = json.loads(capsys.readouterr().out)
    assert main([*args, "--payload-kg", "2", "--mass-scale", "1.3"]) == 0
    perturbed = json.loads(capsys.readouterr().out)
    assert perturbed["final_joint_error_rad"] > 100 * nominal["final_joint_error_rad"]
    assert perturbed["final_joint_error_rad"] > 1e-2


@pytest.mark.parametrize(
    "trajectory", ["quintic", "trapezoid", "minjerk", "spline", "sine", "fourier"]
)
def test_every_joint_trajectory_runs_from_the_cli(capsys, trajectory):
    assert main(["run", "--robot", "panda", "--duration", "2", "--trajectory", trajectory,
                 "--json"]) == 0  # fmt: skip
    result = json.loads(capsys.readouterr().out)
    # PD + gravity follows each of these gentle references to within a few milliradians.
    assert result["max_joint_error_rad"] < 0.02


def test_ilc_reports_its_last_trial_and_learns(capsys):
    from roboctl.experiments.metrics import summarize
    from roboctl.experiments.scenario import Scenario, run_scenario

    assert main(["run", "--controller", "ilc", "--trials", "4", "--duration", "1.5",
                 "--mass-scale", "1.2", "--json"]) == 0  # fmt: skip
    result = json.loads(capsys.readouterr().out)
    assert result["learning_trials"] == 4  # the metrics are the last trial's, disclosed
    # The same scenario from Python: every trial's log, the error shrinking trial by trial.
    scenario = Scenario().with_overrides(
        {"controller.name": "ilc", "controller.trials": 4, "duration": 1.5,
         "plant.mass_scale": 1.2}
    )  # fmt: skip
    trial_logs = run_scenario(scenario).trial_logs
    errors = [summarize(log).rms_joint_error_rad for log in trial_logs]
    assert len(errors) == 4
    assert all(later < earlier for earlier, later in itertools.pairwise(errors))
    # Simulated time is deterministic: the CLI's run is the same run, to the last bit.
    assert result["rms_joint_error_rad"] == errors[-1]


def test_press_task_reports_force_and_cartesian_metrics(capsys):
    assert main(["run", "--controller", "hybrid", "--task", "press", "--duration", "4",
                 "--force-n", "8", "--wall-stiffness", "1e5", "--ft-noise", "0.2",
                 "--json"]) == 0  # fmt: skip
    result = json.loads(capsys.readouterr().out)
    for key in ("rms_tool_position_error_mm", "max_tool_position_error_mm",
                "rms_tool_orientation_error_deg", "rms_force_error_n",
                "max_normal_force_n"):  # fmt: skip
        assert key in result
    assert result["rms_force_error_n"] < 0.5
    assert 8.0 <= result["max_normal_force_n"] < 16.0
    assert "rms_joint_error_rad" not in result  # joint errors would be against the posture


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "--controller", "pid", "--task", "line"], "needs a task-space law"),
        (["run", "--controller", "hybrid"], "reference.task: 'hybrid' tracks a tool reference"),
        (
            ["run", "--trials", "3"],
            "controller.trials: 'pd_gravity' does not learn over trials; 3 trials need one of: ilc",
        ),
    ],
)
def test_controller_and_task_must_match(capsys, args, message):
    assert main(args) == 2
    assert message in capsys.readouterr().err


def test_rt_reports_timing_and_safety_keys(capsys):
    # Real time on a shared machine: assert the report, not the timing.
    assert main(["rt", "--controller", "pd_gravity", "--duration", "1", "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)
    for key in ("deadline_misses", "period_error_us_p50", "period_error_us_p99",
                "period_error_us_max", "compute_us_p99", "safety_trips"):  # fmt: skip
        assert key in stats
    assert stats["ticks"] + stats["deadline_misses"] == 1000
    assert stats["safety_trips"] == 0


def test_rt_remote_runs_over_the_udp_link(capsys):
    assert main(["rt", "--remote", "--duration", "1", "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["fault"] is None
    assert stats["ticks"] == 1000
    assert "period_error_us_p99" in stats


def test_sweep_command_writes_results(tmp_path, capsys):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        '[scenario]\nrobot = "planar2"\nduration = 0.2\n[scenario.plant]\nkind = "rigid"\n'
        '[grid]\n"controller.name" = ["pd_gravity", "computed_torque"]\n'
    )
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--workers", "1", "--out", str(out)]) == 0
    lines = (out / "results.jsonl").read_text().splitlines()
    assert len(lines) == 2
    assert main(["sweep", str(sweep), "--out", str(out)]) == 2  # refuses to overwrite
    assert "resume" in capsys.readouterr().err


def test_train_then_run_the_policy(tmp_path, capsys):
    out = tmp_path / "policy"
    assert main(["train", "--algo", "ppo", "--env", "roboctl/Track-v1", "--steps", "256",
                 "--out", str(out)]) == 0  # fmt: skip
    assert (out / "policy.zip").is_file()
    capsys.readouterr()
    assert main(["run", "--controller", "policy", "--policy", str(out), "--robot", "planar2",
                 "--plant", "rigid", "--duration", "0.5", "--json"]) == 0  # fmt: skip
    assert json.loads(capsys.readouterr().out)["steps"] == 50  # the policy's 100 Hz


def test_demo_compares_every_law_and_writes_the_reports(tmp_path, capsys):
    from roboctl.experiments.registry import CONTROLLERS

    assert main(["demo", "--out", str(tmp_path), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    ranked = {e["controller"] for group in ("joint", "free space", "contact")
              for e in result[group]["ranking"]}  # fmt: skip
    assert ranked == set(CONTROLLERS) - {"policy"}  # policy needs a trained file
    assert (tmp_path / "report.html").is_file()
    for page in result["reports"].values():
        assert page.endswith("report.html")
        assert (tmp_path / page).is_file() or Path(page).is_file()
    # On the contact task the force controller wins, by measurement.
    assert result["contact"]["ranking"][0]["controller"] == "hybrid"


def test_version_prints_the_package_version(capsys):
    import roboctl

    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"roboctl {roboctl.__version__}"


def test_log_convert_writes_each_format_beside_the_run(tmp_path, capsys):
    from roboctl.logs import read_csv
    from roboctl.runtime.run_log import RunLog

    run = tmp_path / "run.npz"
    assert main(["run", "--duration", "1.0", "--log", str(run), "--json"]) == 0
    capsys.readouterr()
    for fmt in ("mcap", "rosbag2", "csv"):
        assert main(["log", "convert", str(run), "--to", fmt]) == 0
    assert (tmp_path / "run.mcap").is_file()
    assert (tmp_path / "run_rosbag2" / "metadata.yaml").is_file()
    np.testing.assert_array_equal(read_csv(tmp_path / "run.csv").q, RunLog.load(run).q)
    assert main(["log", "convert", str(tmp_path / "nothing.npz"), "--to", "csv"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_run_out_writes_the_video_and_log_formats_and_embeds_the_video(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["run", "--duration", "1.0", "--out", str(out), "--json", "--format", "csv"]
    argv += ["--set", "output.video=true", "--width", "160", "--height", "120", "--fps", "10"]
    assert main(argv) == 0
    capsys.readouterr()
    assert (out / "pd_gravity.mp4").is_file()
    assert (out / "pd_gravity.csv").is_file()
    page = (out / "report.html").read_text()
    assert "<video" in page
    assert "pd_gravity.mp4" in page


def test_replay_renders_a_saved_run_and_says_when_no_display_exists(tmp_path, capsys, monkeypatch):
    import imageio.v3 as iio

    run = tmp_path / "run.npz"
    assert main(["run", "--duration", "1.0", "--log", str(run), "--json"]) == 0
    capsys.readouterr()
    video = tmp_path / "replay.mp4"
    argv = ["replay", str(run), "--video", str(video), "--fps", "10"]
    assert main([*argv, "--width", "160", "--height", "120"]) == 0
    assert iio.imread(video).shape == (10, 120, 160, 3)  # 1 s at 10 Hz
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    capsys.readouterr()
    assert main(["replay", str(run)]) == 2
    assert "no display" in capsys.readouterr().err
    assert main(["run", "--viewer", "--duration", "1.0"]) == 2
    assert "no display" in capsys.readouterr().err


def test_outputs_without_a_destination_are_refused_before_the_run(capsys):
    assert main(["run", "--set", "output.video=true"]) == 2
    assert "--video out.mp4 or --out DIR" in capsys.readouterr().err
    assert main(["compare", "--controllers", "pid", "--video", "a.mp4"]) == 2
    assert "one video per law" in capsys.readouterr().err


def test_destinations_are_checked_before_the_run(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("")
    assert main(["run", "--out", str(afile)]) == 2
    assert "is a file; give a folder" in capsys.readouterr().err
    assert main(["run", "--log", str(tmp_path / "missing" / "run.npz")]) == 2
    assert "does not exist; create it first" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("text", "match"), [("{}", "not a policy description"), ("not json", "not a policy")]
)
def test_a_broken_policy_description_is_one_line(tmp_path, capsys, text, match):
    (tmp_path / "policy.json").write_text(text)
    assert main(["run", "--controller", "policy", "--policy", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert match in err
    assert str(tmp_path / "policy.json") in err


def test_a_run_too_long_to_log_is_refused_before_it_starts(capsys):
    assert main(["run", "--duration", "1e9", "--plant", "rigid"]) == 2
    assert "shorten the run" in capsys.readouterr().err
