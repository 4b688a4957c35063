"""Every scenario field does something or is refused: no setting is silently ignored.

The table below has one row per leaf field of the scenario schema, for a joint run and for a
task run; a field added to the schema without a row fails :func:`test_the_table_covers_every
_field`. Each row says what setting the field must do on that kind of run:

* ``CHANGES`` — the run differs from the base run: some logged series (true or measured state,
  reference, torque, wrench, estimate) is not the same (NaN compared equal), or the log is of
  another length. Metadata alone does not count.
* ``ADVICE`` — fields that only ``roboctl advise`` reads: the advice differs (rules or the set
  of laws it measures).
* ``OUTPUT`` — fields of what is written after the run (``[output]``): the files written
  (names and sizes) differ.
* ``REFUSED`` — building the run fails with a one-line ScenarioError naming the field.
"""

from __future__ import annotations

import dataclasses
import enum
import typing
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from roboctl.experiments.advise import applicable_setups, select_rules
from roboctl.experiments.outputs import write_outputs
from roboctl.experiments.scenario import Scenario, ScenarioError
from roboctl.experiments.setup import build_setup
from roboctl.models.builtin import BUILTIN_ROBOTS, PANDA_DH
from roboctl.runtime.run_log import _SERIES, RunLog


class Does(enum.Enum):
    CHANGES = "changes the run"
    ADVICE = "changes the advice"
    OUTPUT = "changes what is written"
    REFUSED = "is refused"


#: Short runs: a field that matters shows within a few dozen ticks (the joint move must
#: still keep within the velocity limits).
JOINT = {"duration": 1.0}  # the default move over 0.5 s stays within the joint limits
LINE = {"duration": 0.1, "reference.task": "line"}
PRESS = {"duration": 0.6, "reference.task": "press"}  # long enough to touch the table
#: Seeds only matter where something is random.
NOISY = {"sensors.encoder_noise_rad": 1e-4}

C, A, R, W = Does.CHANGES, Does.ADVICE, Does.REFUSED, Does.OUTPUT
#: Runs with a video (small and short: what is compared is the file written).
JOINT_VIDEO = {**JOINT, "output.video": True, "output.width": 160, "output.height": 120}
LINE_VIDEO = {**LINE, "output.video": True, "output.width": 160, "output.height": 120}
UR5_FILE = str(BUILTIN_ROBOTS["ur5"].path)
#: The Panda's home with the first joint turned by 0.2 rad.
PANDA_HOME = [0.2, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4]

#: field -> [(base, value, what it must do), ...]: at least one joint and one task row each.
TABLE: dict[str, list[tuple[dict[str, Any], Any, Does]]] = {
    "robot.name": [(JOINT, "iiwa14", C), (LINE, "iiwa14", C)],
    # The file form of a built-in robot reads its limits from the file, not the datasheet.
    "robot.file": [(JOINT, UR5_FILE, C), (LINE, UR5_FILE, C)],
    "robot.package_paths": [(JOINT, ["/opt/ros"], R), (LINE, ["/opt/ros"], R)],
    "robot.locked_joints": [(JOINT, {"joint7": 0.0}, R), (LINE, {"joint7": 0.0}, R)],
    "robot.tool_frame": [(JOINT, "link7", R), (LINE, "link7", C)],
    "robot.tool_offset": [(JOINT, [0.0, 0.0, 0.05], R), (LINE, [0.0, 0.0, 0.05], C)],
    "robot.home": [(JOINT, PANDA_HOME, C), (LINE, PANDA_HOME, C)],
    "robot.dh": [(JOINT, PANDA_DH.to_dict(), C), (LINE, PANDA_DH.to_dict(), C)],
    "robot.collision": [(JOINT, "meshes", R), (LINE, "meshes", R)],
    "duration": [(JOINT, 1.2, C), (LINE, 0.2, C)],
    # Gains far too stiff: the safety layer trips and holds; without it the law runs on.
    "safety": [
        ({**JOINT, "controller.gains.kp": 1e6}, False, C),
        ({**LINE, "controller.gains.nullspace_stiffness": 1e6}, False, C),
    ],
    "seed": [({**JOINT, **NOISY}, 7, C), ({**LINE, **NOISY}, 7, C)],
    "plant.kind": [(JOINT, "rigid", C), (LINE, "rigid", C), (PRESS, "rigid", R)],
    "plant.timestep": [(JOINT, 5e-4, C), (LINE, 5e-4, C)],
    "plant.friction": [(JOINT, False, C), (LINE, False, C)],
    "plant.mass_scale": [(JOINT, 1.3, C), (LINE, 1.3, C)],
    "plant.payload_kg": [(JOINT, 2.0, C), (LINE, 2.0, C)],
    "plant.actuation_delay_ticks": [(JOINT, 3, C), (LINE, 3, C)],
    "sensors.encoder_counts": [(JOINT, 4096, C), (LINE, 4096, C)],
    "sensors.encoder_noise_rad": [(JOINT, 1e-3, C), (LINE, 1e-3, C)],
    "sensors.velocity_noise_rad_s": [(JOINT, 1e-2, C), (LINE, 1e-2, C)],
    "sensors.ft_noise_n": [
        (JOINT, 0.5, R),
        (LINE, 0.5, C),
        ({**LINE, "plant.kind": "rigid"}, 0.5, R),
    ],
    "environment.stiffness_n_per_m": [(JOINT, 1e4, R), (LINE, 1e4, R), (PRESS, 1e4, C)],
    "environment.damping_n_s_per_m": [(JOINT, 50.0, R), (LINE, 50.0, R), (PRESS, 50.0, C)],
    "environment.friction": [(JOINT, 0.8, R), (LINE, 0.8, R), (PRESS, 0.8, C)],
    "reference.trajectory": [(JOINT, "sine", C), (LINE, "sine", R)],
    "reference.task": [(JOINT, "line", C), (LINE, "circle", C)],
    "reference.force_n": [(JOINT, 5.0, R), (LINE, 5.0, R), (PRESS, 5.0, C)],
    "estimator.velocity": [(JOINT, "kalman", C), (LINE, "kalman", C)],
    "controller.name": [(JOINT, "computed_torque", C), (LINE, "osc", C)],
    "controller.control_period": [(JOINT, 2e-3, C), (LINE, 2e-3, C)],
    "controller.gains": [
        (JOINT, {"kp": 50.0}, C),
        (LINE, {"nullspace_stiffness": 1.0}, C),
        (JOINT, {"kq": 50.0}, R),
    ],
    "controller.trials": [
        ({**JOINT, "controller.name": "ilc"}, 2, C),
        (JOINT, 2, R),
        (LINE, 2, R),
    ],
    "controller.policy": [(JOINT, "runs/somewhere", R), (LINE, "runs/somewhere", R)],
    "controller.task_axes": [(JOINT, "position", R), (LINE, "position", C)],
    "output.video": [(JOINT, True, W), (LINE, True, W)],
    "output.fps": [(JOINT_VIDEO, 10.0, W), (LINE_VIDEO, 10.0, W), (JOINT, 10.0, R)],
    "output.width": [(JOINT_VIDEO, 200, W), (LINE_VIDEO, 200, W), (JOINT_VIDEO, 201, R)],
    "output.height": [(JOINT_VIDEO, 100, W), (LINE_VIDEO, 100, W), (LINE, 100, R)],
    "output.formats": [(JOINT, ["csv"], W), (LINE, ["mcap"], W), (JOINT, ["bag"], R)],
    "facts.model": [({**JOINT, "plant.payload_kg": 1.0}, "known", A), (LINE, "none", A)],
    "facts.disturbances": [(JOINT, True, A), (PRESS, True, A)],
}


def leaf_fields(cls: type = Scenario, prefix: str = "") -> list[str]:
    """Dotted paths of every leaf field of the schema (gains count as one field)."""
    paths = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            paths += leaf_fields(hint, f"{prefix}{f.name}.")
        else:
            paths.append(f"{prefix}{f.name}")
    return paths


def test_the_table_covers_every_field():
    assert set(TABLE) == set(leaf_fields())
    for path, rows in TABLE.items():
        kinds = {"task" if "reference.task" in base else "joint" for base, _, _ in rows}
        assert kinds == {"joint", "task"}, f"{path}: a joint row and a task row are needed"


def scenario(base: dict[str, Any], path: str | None = None, value: Any = None) -> Scenario:
    overrides = dict(base)
    if path == "controller.gains":
        overrides.update({f"controller.gains.{k}": v for k, v in value.items()})
    elif path is not None:
        overrides[path] = value
    return Scenario().with_overrides(overrides)


@cache
def run_of(key: str) -> RunLog:
    """The log of a scenario, cached by its TOML text (bases are shared by many rows)."""
    return build_setup(Scenario.from_dict(_toml(key))).run().log


def _toml(text: str) -> dict[str, Any]:
    import tomllib

    return tomllib.loads(text)


def differs(a: RunLog, b: RunLog) -> bool:
    """Whether any logged series differs (the metadata does not count)."""
    for name in _SERIES:
        x, y = getattr(a, name), getattr(b, name)
        if name == "compute_time":
            continue  # wall-clock time differs between any two runs
        if x.shape != y.shape or not np.array_equal(x, y, equal_nan=True):
            return True
    return a.extras.keys() != b.extras.keys()


def written(s: Scenario, folder: Path) -> dict[str, int]:
    """The files the run's outputs write, by path relative to ``folder``, with their sizes."""
    setup = build_setup(s)
    write_outputs(folder, "run", run_of(s.to_toml()), s, model=setup.model)
    return {str(p.relative_to(folder)): p.stat().st_size for p in folder.rglob("*") if p.is_file()}


def advice_of(s: Scenario) -> tuple[Any, ...]:
    """What ``advise`` decides before measuring: its rules and the laws it would measure."""
    try:
        names = tuple(name for name, _ in applicable_setups(s)[0])
    except ScenarioError as e:
        names = ("error", str(e))
    return select_rules(s), names


ROWS = [
    pytest.param(
        path,
        base,
        value,
        does,
        id=f"{path}={value!r}@{'task' if 'reference.task' in base else 'joint'}",
    )
    for path, rows in TABLE.items()
    for base, value, does in rows
]


@pytest.mark.slow
@pytest.mark.parametrize(("path", "base", "value", "does"), ROWS)
def test_every_field_changes_the_run_or_is_refused(path, base, value, does, tmp_path):
    reference = scenario(base)
    if does is Does.REFUSED:
        with pytest.raises(ScenarioError) as info:
            build_setup(scenario(base, path, value))
        lines = str(info.value).splitlines()
        assert len(lines) == 1, lines
        field = path.split(".")[-1]
        assert field in lines[0] or path.split(".")[0] in lines[0], lines[0]
        return
    changed = scenario(base, path, value)
    assert changed != reference, "the override did not reach the scenario"
    if does is Does.ADVICE:
        assert advice_of(changed) != advice_of(reference)
        return
    if does is Does.OUTPUT:
        assert written(reference, tmp_path / "reference") != written(changed, tmp_path / "changed")
        return
    assert differs(run_of(reference.to_toml()), run_of(changed.to_toml()))
