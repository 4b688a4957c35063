"""Policy files: a policy is data (weights + a JSON description), loading runs no code from a
file, a stable-baselines3 archive's pickled entries are refused unless trusted, and every bad
policy input is one line naming the file or folder."""

from __future__ import annotations

import base64
import dataclasses
import io
import itertools
import json
import pickle
import pickletools
import subprocess
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO, SAC

from roboctl.errors import RoboctlError
from roboctl.experiments.registry import build_controller
from roboctl.learning import ENVIRONMENTS, Algorithm, PolicyController, make_env
from roboctl.learning.numpy_actor import NumpyActor
from roboctl.learning.policy_file import (
    POLICY_DESCRIPTION,
    PolicyCodeRefused,
    PolicyDescription,
    PolicyFileError,
    PolicyMismatch,
    load_policy,
    read_policy_config,
    save_policy,
)
from roboctl.models import load_robot

CONFIG = ENVIRONMENTS["roboctl/Track-v1"]  # planar2: 2 joints, observation 12


class _WritesFile:
    """Unpickling this creates ``path``: the side effect a crafted policy archive would have.
    The tests only ever pickle it; nothing may unpickle it."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self) -> tuple[object, tuple[str, str]]:
        return (open, (self.path, "w"))


def _payload(marker: Path) -> bytes:
    payload = pickle.dumps(_WritesFile(marker))
    # A live payload, checked without running it: the pickle calls a global (REDUCE) on the
    # marker's path, so a loader that unpickled it would create the marker.
    assert "REDUCE" in {op.name for op, _, _ in pickletools.genops(payload)}
    assert str(marker).encode() in payload
    return payload


def _actor(rng: np.random.Generator, sizes=(12, 8, 8, 2), squash=True) -> NumpyActor:
    weights = [rng.normal(0, 0.5, (n, m)) for m, n in itertools.pairwise(sizes)]
    biases = [rng.normal(0, 0.1, n) for n in sizes[1:]]
    return NumpyActor(weights, biases, ["ReLU"] * (len(sizes) - 2), squash=squash)


@pytest.fixture
def policy_dir(tmp_path, rng) -> Path:
    """A planar2 policy folder as `roboctl train` writes it (random weights, no training)."""
    actor = _actor(rng)
    description = PolicyDescription.of(
        actor, CONFIG, load_robot("planar2"), algorithm=Algorithm.SAC, env_id="roboctl/Track-v1"
    )
    folder = tmp_path / "policy"
    folder.mkdir()
    save_policy(folder, actor, description)
    return folder


def _sb3_state(rng: np.random.Generator) -> dict[str, torch.Tensor]:
    """A SAC policy's state dict as stable-baselines3 names it (actor and a critic layer)."""
    shapes = {
        "actor.latent_pi.0": (8, 12),
        "actor.latent_pi.2": (8, 8),
        "actor.mu": (2, 8),
        "actor.log_std": (2, 8),
        "critic.qf0.0": (8, 14),
    }
    state = {}
    for name, (rows, cols) in shapes.items():
        state[f"{name}.weight"] = torch.tensor(rng.normal(0, 0.5, (rows, cols)))
        state[f"{name}.bias"] = torch.tensor(rng.normal(0, 0.1, rows))
    return state


def _write_archive(path: Path, data: dict, state: dict[str, torch.Tensor]) -> Path:
    """A stable-baselines3 archive by hand: its ``data`` JSON and its ``policy.pth``."""
    weights = io.BytesIO()
    torch.save(state, weights)
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("data", json.dumps(data))
        archive.writestr("policy.pth", weights.getvalue())
    # The description next to it says which environment the policy was trained in.
    description = {"algorithm": "sac", "config": json.loads(CONFIG.to_json())}
    (path.parent / POLICY_DESCRIPTION).write_text(json.dumps(description))
    return path


def _one_line(error: BaseException) -> str:
    message = str(error)
    assert "\n" not in message, message
    return message


# ---------------------------------------------------------------- code in a policy never runs


@pytest.mark.parametrize(
    ("entry", "place"),
    [
        ("policy_class", lambda data, value: data.update(policy_class=value)),
        (
            "policy_kwargs.net_arch",
            lambda data, value: data["policy_kwargs"].update(net_arch=value),
        ),
        ("ep_info_buffer[1]", lambda data, value: data.update(ep_info_buffer=[1, value])),
    ],
)
def test_a_pickled_archive_entry_is_refused_and_its_payload_never_runs(tmp_path, rng, entry, place):
    marker = tmp_path / "payload-ran"
    serialized = {":type:": "<class 'abc.ABCMeta'>", ":serialized:": ""}
    serialized[":serialized:"] = base64.b64encode(_payload(marker)).decode()
    data = {"verbose": 0, "policy_kwargs": {"net_arch": [8, 8]}}
    place(data, serialized)
    state = _sb3_state(rng)
    archive = _write_archive(tmp_path / "policy.zip", data, state)

    # The way `roboctl run --controller policy --policy ARCHIVE` loads it.
    with pytest.raises(PolicyCodeRefused) as refused:
        build_controller("policy", load_robot("planar2"), policy=str(archive))
    message = _one_line(refused.value)
    assert refused.value.entry == entry
    assert str(archive) in message
    assert repr(entry) in message
    assert "--trust-policy-code" in message
    assert not marker.exists()

    # The refusal is the entry's doing: without it the same archive loads, weights only.
    clean = {"verbose": 0, "policy_kwargs": {"net_arch": [8, 8]}}
    clean_archive = _write_archive(tmp_path / "clean.zip", clean, state)
    controller = PolicyController.load(clean_archive)
    expected = NumpyActor.from_state_dict(
        {k: v.numpy() for k, v in state.items()}, Algorithm.SAC, "ReLU"
    )
    observation = rng.uniform(-3, 3, 12)
    np.testing.assert_array_equal(controller.actor(observation), expected(observation))
    assert not marker.exists()


def test_a_pickle_inside_the_weights_is_refused_and_never_runs(policy_dir, tmp_path):
    marker = tmp_path / "payload-ran"
    arrays = dict(np.load(policy_dir / "policy.npz"))
    evil = np.empty(1, dtype=object)
    evil[0] = _WritesFile(marker)
    # np.savez pickles an object array; the loader must refuse it rather than unpickle it.
    np.savez(policy_dir / "policy.npz", **{**arrays, "layers.0.bias": evil})
    with pytest.raises(PolicyFileError, match=r"not a plain \.npz") as refused:
        PolicyController.load(policy_dir)
    assert str(policy_dir / "policy.npz") in _one_line(refused.value)
    assert not marker.exists()


@pytest.mark.parametrize("algorithm", list(Algorithm))
def test_stable_baselines3_archives_need_trust_and_their_weights_alone_load_as_data(
    algorithm, tmp_path, rng
):
    cls = SAC if algorithm is Algorithm.SAC else PPO
    arch = [8, 8] if algorithm is Algorithm.SAC else {"pi": [8, 8], "vf": [8, 8]}
    model = cls("MlpPolicy", make_env("roboctl/Track-v1"), seed=3, device="cpu",
                policy_kwargs={"net_arch": arch})  # fmt: skip
    archive = tmp_path / "policy.zip"
    model.save(archive)
    description = {"algorithm": algorithm.value, "config": json.loads(CONFIG.to_json())}
    (tmp_path / POLICY_DESCRIPTION).write_text(json.dumps(description))

    # stable-baselines3 stores its policy class pickled: refused without trust ...
    with pytest.raises(PolicyCodeRefused) as refused:
        PolicyController.load(archive)
    assert refused.value.entry == "policy_class"
    # ... and run by stable-baselines3's own load() with it.
    trusted = PolicyController.load(archive, trust_policy_code=True)

    # The same archive with its pickled entries dropped: read without unpickling anything.
    with zipfile.ZipFile(archive) as original:
        data = json.loads(original.read("data"))
        members = {name: original.read(name) for name in original.namelist()}
    plain = {k: v for k, v in data.items() if not (isinstance(v, dict) and ":serialized:" in v)}
    stripped = tmp_path / "stripped.zip"
    with zipfile.ZipFile(stripped, "w") as out:
        for name, content in members.items():
            out.writestr(name, json.dumps(plain) if name == "data" else content)
    weights_only = PolicyController.load(stripped)

    for _ in range(10):
        observation = rng.uniform(-3, 3, 12).astype(np.float32)
        expected, _ = model.predict(observation, deterministic=True)
        # float64 NumPy against float32 torch: equal to float32 rounding through the net.
        np.testing.assert_allclose(weights_only.actor(observation), expected, atol=1e-5)
        np.testing.assert_array_equal(weights_only.actor(observation), trusted.actor(observation))


# ------------------------------------------------------------------- the data format itself


def test_a_saved_policy_loads_back_exactly(policy_dir, rng):
    description = PolicyDescription.from_json((policy_dir / POLICY_DESCRIPTION).read_text())
    assert PolicyDescription.from_json(description.to_json()) == description
    actor, loaded, _ = load_policy(policy_dir)
    assert loaded == description
    document = json.loads((policy_dir / POLICY_DESCRIPTION).read_text())
    original = NumpyActor.from_arrays(dict(np.load(policy_dir / "policy.npz")), ["ReLU"] * 2,
                                      squash=True)  # fmt: skip
    for _ in range(5):
        observation = rng.uniform(-3, 3, 12)
        np.testing.assert_array_equal(actor(observation), original(observation))
    assert document["robot"] == {"name": "planar2", "dof": 2, "joints": ["joint1", "joint2"]}
    assert document["observation"]["size"] == 12
    assert document["architecture"]["layer_sizes"] == [12, 8, 8, 2]


def test_the_run_uses_the_torque_scale_the_policy_was_trained_with(policy_dir):
    document = json.loads((policy_dir / POLICY_DESCRIPTION).read_text())
    # Not what planar2's own inertia gives: the loaded controller must take the file's value.
    document["action"]["torque_scale"] = [5.0, 3.0]
    (policy_dir / POLICY_DESCRIPTION).write_text(json.dumps(document))
    controller = PolicyController.load(policy_dir)
    np.testing.assert_array_equal(controller.interface.torque_scale, [5.0, 3.0])


def test_a_policy_for_another_robot_is_refused_before_the_run_naming_both(policy_dir):
    with pytest.raises(PolicyMismatch) as refused:
        build_controller("policy", load_robot("panda"), policy=str(policy_dir))
    message = _one_line(refused.value)
    assert f"policy {policy_dir} was trained for planar2 (2 joints, obs 12)" in message
    assert "the run's robot is panda (7 joints, obs 42)" in message


def test_a_policy_for_other_joints_is_refused(policy_dir):
    _, description, _ = load_policy(policy_dir)
    renamed = dataclasses.replace(description, joint_names=("shoulder", "elbow"))
    with pytest.raises(PolicyMismatch, match=r"joints \['shoulder', 'elbow'\].*'joint1'"):
        renamed.check_runs_on(load_robot("planar2"), policy_dir)


def test_the_period_is_read_from_the_description_alone(policy_dir):
    (policy_dir / "policy.npz").unlink()  # nothing but policy.json is opened
    assert read_policy_config(policy_dir).control_period == CONFIG.control_period


# ------------------------------------------------------------------------ bad policy inputs


def _edit(change: Callable[[dict], None]) -> Callable[[Path], Path]:
    def apply(folder: Path) -> Path:
        document = json.loads((folder / POLICY_DESCRIPTION).read_text())
        change(document)
        (folder / POLICY_DESCRIPTION).write_text(json.dumps(document))
        return folder

    return apply


def _write(name: str, content: bytes, result: str = "") -> Callable[[Path], Path]:
    def apply(folder: Path) -> Path:
        (folder / name).write_bytes(content)
        return folder / result if result else folder

    return apply


def _weights(change: Callable[[dict], dict]) -> Callable[[Path], Path]:
    def apply(folder: Path) -> Path:
        arrays = change(dict(np.load(folder / "policy.npz")))
        np.savez(folder / "policy.npz", **arrays)
        return folder

    return apply


def _nan(arrays: dict) -> dict:
    arrays["layers.1.weight"][0, 0] = np.nan
    return arrays


# Each case: how to break a good policy folder (returns the path to pass to --policy), and
# what the one-line error must name ("{dir}" is the folder, "{json}" its policy.json).
BAD_POLICIES = {
    "no config": (_edit(lambda d: d.pop("config")), "{json}", "no 'config'"),
    "old description without config": (
        _write(POLICY_DESCRIPTION, b'{"algorithm": "sac"}'),
        "{json}",
        "no 'config'",
    ),
    "not JSON": (_write(POLICY_DESCRIPTION, b"policy = 1"), "{json}", "not JSON"),
    "not UTF-8": (_write(POLICY_DESCRIPTION, b"\xff\xfe{"), "{json}", "not UTF-8"),
    "a JSON list": (_write(POLICY_DESCRIPTION, b"[]"), "{json}", "not an object"),
    "missing folder": (lambda d: d / "nonexistent" / "dir", "{dir}/nonexistent/dir", "not exist"),
    "no description": (lambda d: (d / POLICY_DESCRIPTION).unlink() or d, "{dir}", "no policy.json"),
    "not a policy file": (_write("notes.txt", b"hi", "notes.txt"), "{dir}/notes.txt", "not a"),
    "weights missing": (lambda d: (d / "policy.npz").unlink() or d, "{dir}", "no weights"),
    "weights not an npz": (_write("policy.npz", b"junk"), "{dir}/policy.npz", "not a plain"),
    "non-finite weights": (_weights(_nan), "{dir}/policy.npz", "finite"),
    "a layer missing": (
        _weights(lambda a: {k: v for k, v in a.items() if not k.startswith("layers.2")}),
        "{dir}/policy.npz",
        "missing ['layers.2.bias', 'layers.2.weight']",
    ),
    "sizes disagree": (
        _edit(lambda d: d["architecture"].update(layer_sizes=[12, 16, 8, 2])),
        "{dir}/policy.npz",
        "layer sizes [12, 8, 8, 2]",
    ),
    "robot disagrees": (_edit(lambda d: d["robot"].update(dof=3)), "{json}", "'robot.dof'"),
    "unknown activation": (
        _edit(lambda d: d["architecture"].update(activations=["GELU", "ReLU"])),
        "{json}",
        "GELU",
    ),
    "weights outside the folder": (
        _edit(lambda d: d.update(weights="../policy.npz")),
        "{json}",
        "file name in the",
    ),
    "newer format": (_edit(lambda d: d.update(version=2)), "{json}", "version 2"),
    "algorithm unknown": (_edit(lambda d: d.update(algorithm="dqn")), "{json}", "'dqn'"),
    "archive not a zip": (_write("policy.zip", b"junk", "policy.zip"), "{dir}/policy.zip", "zip"),
}


@pytest.mark.parametrize("case", BAD_POLICIES, ids=list(BAD_POLICIES))
def test_a_bad_policy_is_one_line_naming_the_file(policy_dir, case):
    breaks, names, says = BAD_POLICIES[case]
    path = breaks(policy_dir)
    with pytest.raises(PolicyFileError) as refused:
        build_controller("policy", load_robot("planar2"), policy=str(path))
    assert isinstance(refused.value, RoboctlError)
    message = _one_line(refused.value)
    expected = names.format(dir=policy_dir, json=policy_dir / POLICY_DESCRIPTION)
    assert expected in message, message
    assert says in message, message


def test_the_missing_folder_itself_is_named_not_its_parent(tmp_path):
    missing = tmp_path / "nonexistent" / "dir"
    for read in (load_policy, read_policy_config):
        with pytest.raises(PolicyFileError) as refused:
            read(missing)
        assert f"policy {missing} does not exist" in _one_line(refused.value)


def test_safetensors_weights_without_the_package_name_the_file_and_the_fix(policy_dir, monkeypatch):
    # None in sys.modules makes the import fail, whether or not the package is installed.
    monkeypatch.setitem(sys.modules, "safetensors", None)
    monkeypatch.setitem(sys.modules, "safetensors.numpy", None)
    (policy_dir / "policy.safetensors").write_bytes(b"")
    with pytest.raises(PolicyFileError) as refused:
        load_policy(policy_dir / "policy.safetensors")
    message = _one_line(refused.value)
    assert str(policy_dir / "policy.safetensors") in message
    assert "pip install safetensors" in message


def test_a_data_policy_runs_without_torch_stable_baselines3_or_gymnasium(policy_dir):
    # Loading is NumPy and JSON only: the run works where the rl extra is not installed.
    script = f"""
import importlib.abc, sys
class Absent(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in ("torch", "stable_baselines3", "gymnasium"):
            raise ImportError(name)
sys.meta_path.insert(0, Absent())
from roboctl.experiments.registry import build_controller
from roboctl.models import load_robot
build_controller("policy", load_robot("planar2"), policy={str(policy_dir)!r})
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
