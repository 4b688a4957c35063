"""Policy files: a trained policy as data, and the one loader, which runs no code from a file.

A policy folder holds ``policy.json``, the description: the actor network's architecture, the
observation and action spaces with their scaling, and the robot and environment the policy
was trained for. It also holds the weights file the description names (``policy.npz``; a
``.safetensors`` file is read when the ``safetensors`` package is installed). Both are read
as data: JSON, and NumPy's archive with pickling off.

A stable-baselines3 archive (``.zip``) is read without unpickling too. Its ``data`` document
is parsed as JSON, and any entry stored as a pickle (``":serialized:"``) is refused, because
unpickling it would run whatever code it names. The weights come from ``policy.pth`` through
torch's tensors-only reader. Only ``trust_policy_code=True`` hands the archive to
stable-baselines3's own ``load()``, which unpickles. Every archive stable-baselines3 writes
holds such entries (its policy class, its spaces), so in practice an archive needs that trust,
or retraining with ``roboctl train``, which writes the data format.
"""

from __future__ import annotations

import importlib
import io
import json
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from roboctl.errors import RoboctlError
from roboctl.learning.algorithm import Algorithm
from roboctl.learning.env_config import EnvConfig
from roboctl.learning.numpy_actor import ACTIVATIONS, NumpyActor
from roboctl.learning.policy_interface import (
    OBSERVATION_BOUND,
    OBSERVATION_LAYOUT,
    observation_scales,
    observation_size,
    resolved_torque_scale,
)
from roboctl.models.robot_model import RobotModel

#: ``format`` and ``version`` of a policy description this module reads and writes.
FORMAT = "roboctl.policy"
FORMAT_VERSION = 1
#: The description in every policy folder.
POLICY_DESCRIPTION = "policy.json"
#: The weights :func:`roboctl.learning.train` writes (named by the description).
POLICY_WEIGHTS = "policy.npz"
#: The stable-baselines3 archive :func:`roboctl.learning.train` also writes (to continue
#: training with stable-baselines3; roboctl runs it only with ``trust_policy_code``).
SB3_ARCHIVE = "policy.zip"
#: The entry marker of a pickled value in a stable-baselines3 archive's ``data``.
SERIALIZED = ":serialized:"

_WEIGHT_SUFFIXES = (".npz", ".safetensors")
#: Largest archive member read into memory [bytes]. A policy network is a few megabytes;
#: anything larger is a wrong or crafted file, refused before it fills the memory.
_MAX_MEMBER_BYTES = 256 * 2**20
#: stable-baselines3's default activation of each algorithm's MlpPolicy (SACPolicy: ReLU,
#: ActorCriticPolicy: Tanh). The weights-only reader cannot learn another one from the
#: archive: a custom ``activation_fn`` is a class, which stable-baselines3 stores pickled.
_SB3_ACTIVATION = {Algorithm.SAC: "ReLU", Algorithm.PPO: "Tanh"}
#: ``policy_kwargs`` that leave the deterministic MLP actor as :class:`NumpyActor` computes it.
_SB3_NEUTRAL_KWARGS = frozenset(
    {"net_arch", "use_sde", "log_std_init", "ortho_init", "n_critics", "share_features_extractor"}
)
_REMEDY = "pass the folder `roboctl train --out DIR` wrote (policy.json and policy.npz)"
_REWRITE = "write the policy again with `roboctl train`"
_TRUST = "pass --trust-policy-code (trust_policy_code=True) only if you trust whoever made it"


class PolicyFileError(RoboctlError, ValueError):
    """A policy file or folder that is missing, unreadable or not a roboctl policy."""


class PolicyCodeRefused(PolicyFileError):
    """A policy archive holding pickled Python, which only running its code could read.

    Attributes:
        archive: The archive.
        entry: The ``data`` entry that holds the pickle (dotted for nested entries).
    """

    def __init__(self, archive: Path, entry: str) -> None:
        self.archive = archive
        self.entry = entry
        super().__init__(
            f"policy archive {archive}: its data entry {entry!r} is pickled Python "
            f"({SERIALIZED!r}), which runs code when loaded, so it was not read; retrain with "
            f"`roboctl train` (it saves weights as data), or {_TRUST}"
        )


class PolicyMismatch(PolicyFileError):
    """A policy trained for another robot (or observation size) than the run's."""


@dataclass(frozen=True, kw_only=True)
class PolicyDescription:
    """What a policy's weights mean: everything about the policy but the numbers.

    Attributes:
        config: The environment it was trained in (robot, task, action mode, control period,
            observation and reward scales).
        algorithm: The algorithm that trained it.
        layer_sizes: Width of each layer of the MLP actor, input (the observation) first,
            output (one action per joint) last.
        activations: The activation after each hidden layer (``ReLU`` or ``Tanh``).
        squash: ``tanh`` on the output (SAC); otherwise the output is clipped to [-1, 1] (PPO).
        joint_names: The robot's joints, base to tip: the order of actions and observations.
        observation_scales: Divisor of each block of ``OBSERVATION_LAYOUT``, in the block's
            unit (the observation is clipped to ±``OBSERVATION_BOUND`` after scaling).
        torque_scale: Torque [N·m] per joint for a unit action, before the residual fraction.
        weights: File name of the weights in the description's folder.
        env_id: The registered environment id it was trained on (empty if none).
        seed: Training seed, ``None`` if unknown.
        steps: Training budget [environment steps], ``None`` if unknown.

    Raises:
        PolicyFileError: For fields that contradict each other or this version of roboctl.
    """

    config: EnvConfig
    algorithm: Algorithm
    layer_sizes: tuple[int, ...]
    activations: tuple[str, ...]
    squash: bool
    joint_names: tuple[str, ...]
    observation_scales: tuple[float, ...]
    torque_scale: tuple[float, ...]
    weights: str = POLICY_WEIGHTS
    env_id: str = ""
    seed: int | None = None
    steps: int | None = None

    def __post_init__(self) -> None:
        dof = len(self.joint_names)
        sizes = self.layer_sizes
        if len(sizes) < 2 or sizes[0] != observation_size(dof) or sizes[-1] != dof:
            raise PolicyFileError(
                f"layer sizes {list(sizes)} do not fit a robot of {dof} joints (observation "
                f"{observation_size(dof)} in, {dof} actions out)"
            )
        unknown = sorted(set(self.activations) - set(ACTIVATIONS))
        if len(self.activations) != len(sizes) - 2 or unknown:
            raise PolicyFileError(
                f"{len(sizes) - 2} hidden layers need as many activations, each one of "
                f"{', '.join(ACTIVATIONS)}; got {list(self.activations)}"
            )
        expected = observation_scales(self.config)
        if self.observation_scales != expected:
            raise PolicyFileError(
                f"observation scales {list(self.observation_scales)} are not the ones this "
                f"roboctl builds for its config ({list(expected)}); retrain the policy"
            )
        torque = self.torque_scale
        if len(torque) != dof or not all(np.isfinite(x) and x > 0 for x in torque):
            raise PolicyFileError(
                f"torque_scale {list(torque)} needs one positive torque [N·m] per joint ({dof})"
            )
        name = self.weights
        if Path(name).name != name or not name.endswith(_WEIGHT_SUFFIXES):
            raise PolicyFileError(
                f"weights {name!r} must be a .npz or .safetensors file name in the policy folder"
            )

    @classmethod
    def of(
        cls,
        actor: NumpyActor,
        config: EnvConfig,
        model: RobotModel,
        *,
        algorithm: Algorithm,
        env_id: str = "",
        seed: int | None = None,
        steps: int | None = None,
    ) -> PolicyDescription:
        """The description of ``actor``, trained in ``config`` on ``model`` (its robot)."""
        return cls(
            config=config,
            algorithm=algorithm,
            layer_sizes=actor.layer_sizes,
            activations=actor.activation_names,
            squash=actor.squash,
            joint_names=model.joint_names,
            observation_scales=observation_scales(config),
            torque_scale=tuple(float(x) for x in resolved_torque_scale(config, model)),
            env_id=env_id,
            seed=seed,
            steps=steps,
        )

    @property
    def robot(self) -> str:
        """The built-in robot it was trained for."""
        return self.config.robot

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def observation_size(self) -> int:
        """Length of the observation."""
        return self.layer_sizes[0]

    def check_runs_on(self, model: RobotModel, source: str | Path) -> None:
        """Refuse a ``model`` other than the robot the policy was trained for.

        Raises:
            PolicyMismatch: For another robot name, joint count, observation size or joint
                names; the message names both robots.
        """
        obs = observation_size(model.dof)
        trained = f"{self.robot} ({self.dof} joints, obs {self.observation_size})"
        if (model.name, model.dof, obs) != (self.robot, self.dof, self.observation_size):
            raise PolicyMismatch(
                f"policy {source} was trained for {trained} but the run's robot is "
                f"{model.name} ({model.dof} joints, obs {obs}); run it with --robot "
                f"{self.robot}, or train a policy for this robot (roboctl train --robot NAME)"
            )
        if model.joint_names != self.joint_names:
            raise PolicyMismatch(
                f"policy {source} was trained for {self.robot} with joints "
                f"{list(self.joint_names)} but the run's {model.name} has joints "
                f"{list(model.joint_names)}; run it on the robot it was trained for"
            )

    def to_json(self) -> str:
        """The description as the JSON document of ``policy.json``."""
        config = self.config
        document = {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "algorithm": self.algorithm.value,
            "env_id": self.env_id,
            "seed": self.seed,
            "steps": self.steps,
            "weights": self.weights,
            "architecture": {
                "kind": "mlp",
                "layer_sizes": list(self.layer_sizes),
                "activations": list(self.activations),
                "output": "tanh" if self.squash else "clip",
            },
            "observation": {
                "size": self.observation_size,
                "dtype": "float32",
                "layout": list(OBSERVATION_LAYOUT),
                "scales": list(self.observation_scales),
                "clip": OBSERVATION_BOUND,
            },
            "action": {
                "size": self.dof,
                "low": -1.0,
                "high": 1.0,
                "torque_scale": list(self.torque_scale),
            },
            "robot": {"name": self.robot, "dof": self.dof, "joints": list(self.joint_names)},
            "environment": {
                "task": config.task.value,
                "action_mode": config.action_mode.value,
                "control_period": config.control_period,
            },
            "config": json.loads(config.to_json()),
        }
        return json.dumps(document, indent=2)

    @classmethod
    def from_json(cls, text: str, source: str | Path = POLICY_DESCRIPTION) -> PolicyDescription:
        """The description a :meth:`to_json` document holds.

        Raises:
            PolicyFileError: Naming ``source`` and the offending field, for anything but a
                consistent description of this format.
        """
        return _description(_document(text, source), source)


class LoadedPolicy(NamedTuple):
    """A policy read from its files.

    Attributes:
        actor: The deterministic action map.
        description: What its inputs and outputs mean and whom it was trained for.
        source: The path it was loaded from, as given.
    """

    actor: NumpyActor
    description: PolicyDescription
    source: Path


def save_policy(out_dir: str | Path, actor: NumpyActor, description: PolicyDescription) -> Path:
    """Write ``actor``'s weights (``.npz``) and ``policy.json`` into ``out_dir``; returns the
    weights' path."""
    out = Path(out_dir)
    if not description.weights.endswith(".npz"):
        raise PolicyFileError(f"roboctl writes .npz weights, not {description.weights!r}")
    weights = out / description.weights
    save_weights(weights, actor)
    (out / POLICY_DESCRIPTION).write_text(description.to_json(), encoding="utf-8")
    return weights


def save_weights(path: str | Path, actor: NumpyActor) -> None:
    """Write ``actor``'s weights to the ``.npz`` file ``path`` (plain float64 arrays)."""
    # Any: typed arrays would match savez's allow_pickle keyword to mypy (NumPy ≥ 2.1).
    arrays: dict[str, Any] = actor.to_arrays()
    np.savez(Path(path), **arrays)


def load_policy(path: str | Path, *, trust_policy_code: bool = False) -> LoadedPolicy:
    """The policy at ``path``, read as data.

    Args:
        path: A policy folder; a weights file (``.npz``, ``.safetensors``) in one (e.g. a
            ``best_model.npz``); or a stable-baselines3 archive (``.zip``) next to a
            ``policy.json`` that says which environment it was trained in.
        trust_policy_code: Let stable-baselines3's ``load()`` unpickle an archive, which runs
            any code the archive names. Data folders never need it.

    Raises:
        PolicyFileError: Naming the file or folder, for anything missing or malformed.
        PolicyCodeRefused: For an archive holding pickled entries, unless trusted.
    """
    description_path, target = _locate(Path(path))
    document = _read_document(description_path)
    if "format" in document:
        description = _description(document, description_path)
        target = target or description_path.parent / description.weights
        if target.suffix in _WEIGHT_SUFFIXES:
            return LoadedPolicy(_read_weights(target, description), description, Path(path))
    else:
        # A description written before policies were data: config and algorithm only, next
        # to the stable-baselines3 archive that holds the policy.
        target = target or description_path.parent / SB3_ARCHIVE
        if target.suffix in _WEIGHT_SUFFIXES:
            raise PolicyFileError(
                f"{description_path} is not a policy description: it has no 'format' and no "
                f"architecture for {target.name}; {_REMEDY}"
            )
    config = _config(document, description_path)
    algorithm = _algorithm(document, description_path)
    if not target.is_file():
        raise PolicyFileError(f"no {target.name} in {target.parent}; {_REMEDY}")
    actor = _sb3_actor(target, algorithm, trust_policy_code)
    # Imported here: only an archive needs the robot model to describe itself.
    from roboctl.models.builtin import load_robot

    description = PolicyDescription.of(
        actor, config, load_robot(config.robot), algorithm=algorithm, env_id=_env_id(document)
    )
    return LoadedPolicy(actor, description, Path(path))


def read_policy_config(path: str | Path) -> EnvConfig:
    """The environment the policy at ``path`` was trained in, from its ``policy.json`` only
    (nothing else is opened): what a command needs before the run, e.g. the control period.

    Raises:
        PolicyFileError: As :func:`load_policy` does for the description.
    """
    description_path, _ = _locate(Path(path))
    return _config(_read_document(description_path), description_path)


def read_sb3_weights(archive: str | Path, algorithm: Algorithm) -> NumpyActor:
    """The actor in a stable-baselines3 archive's ``policy.pth`` alone, read tensors-only (the
    archive's ``data`` is not opened), with the algorithm's default activation: how
    :func:`~roboctl.learning.train` turns the archives it wrote into data.

    Raises:
        PolicyFileError: For a file that is not such an archive.
    """
    archive = Path(archive)
    with _open_zip(archive) as zf:
        return _sb3_weights(zf, archive, algorithm, _SB3_ACTIVATION[algorithm])


# ------------------------------------------------------------------------------- internals


def _locate(path: Path) -> tuple[Path, Path | None]:
    """``(policy.json, the file to load or None for the one the description names)``."""
    if path.is_dir():
        folder, target = path, None
    elif not path.exists():
        raise PolicyFileError(f"policy {path} does not exist; {_REMEDY}")
    elif path.suffix in (*_WEIGHT_SUFFIXES, ".zip"):
        folder, target = path.parent, path
    elif path.name == POLICY_DESCRIPTION:
        folder, target = path.parent, None
    else:
        raise PolicyFileError(
            f"policy {path} is not a policy folder, {POLICY_DESCRIPTION}, weights file "
            f"({', '.join(_WEIGHT_SUFFIXES)}) or stable-baselines3 archive (.zip); {_REMEDY}"
        )
    description = folder / POLICY_DESCRIPTION
    if not description.is_file():
        raise PolicyFileError(f"no {POLICY_DESCRIPTION} in {folder}; {_REMEDY}")
    return description, target


def _not_a_description(source: str | Path, what: str) -> PolicyFileError:
    return PolicyFileError(f"{source} is not a policy description: {what}; {_REMEDY}")


def _read_document(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise _not_a_description(path, "not UTF-8 text") from None
    except OSError as e:
        raise PolicyFileError(f"cannot read {path}: {e.strerror or e}") from None
    return _document(text, path)


def _document(text: str, source: str | Path) -> dict[str, Any]:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise _not_a_description(source, f"not JSON ({e})") from None
    except RecursionError:
        raise _not_a_description(source, "JSON nested too deeply") from None
    if not isinstance(data, dict):
        raise _not_a_description(source, f"a JSON {type(data).__name__}, not an object")
    return data


def _field(data: Mapping[str, Any], key: str, kind: type, source: str | Path) -> Any:
    """``data[key]`` (a dotted key reads nested objects), which must be a ``kind``."""
    value: Any = data
    for part in key.split("."):
        if not isinstance(value, dict) or part not in value:
            raise _not_a_description(source, f"it has no {key!r}")
        value = value[part]
    # bool is an int to Python, never a size or a count here.
    if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
        raise _not_a_description(source, f"{key!r} must be a {kind.__name__}, got {value!r}")
    return value


def _items(
    data: Mapping[str, Any], key: str, kind: type | tuple[type, ...], source: str | Path
) -> tuple[Any, ...]:
    """``data[key]``, a list whose every item is a ``kind`` (never a bool)."""
    values = _field(data, key, list, source)
    for value in values:
        if not isinstance(value, kind) or isinstance(value, bool):
            raise _not_a_description(source, f"{key!r} holds {value!r}")
    return tuple(values)


def _config(document: Mapping[str, Any], source: str | Path) -> EnvConfig:
    if "config" not in document:
        raise _not_a_description(
            source, "it has no 'config' (the environment the policy was trained in)"
        )
    try:
        return EnvConfig.from_json(json.dumps(document["config"]))
    except (ValueError, TypeError, KeyError) as e:
        raise _not_a_description(source, f"its 'config' is no environment ({e})") from None


def _algorithm(document: Mapping[str, Any], source: str | Path) -> Algorithm:
    value = document.get("algorithm")
    try:
        return Algorithm(value)
    except ValueError:
        known = ", ".join(a.value for a in Algorithm)
        raise _not_a_description(source, f"'algorithm' {value!r} is not one of {known}") from None


def _env_id(document: Mapping[str, Any]) -> str:
    value = document.get("env_id", "")
    return value if isinstance(value, str) else ""


def _description(document: Mapping[str, Any], source: str | Path) -> PolicyDescription:
    if document.get("format") != FORMAT:
        raise _not_a_description(source, f"'format' is {document.get('format')!r}, not {FORMAT!r}")
    version = _field(document, "version", int, source)
    if version != FORMAT_VERSION:
        raise PolicyFileError(
            f"{source} is a version {version} policy description; this roboctl reads version "
            f"{FORMAT_VERSION}: upgrade roboctl or retrain the policy"
        )
    config = _config(document, source)
    sizes = _items(document, "architecture.layer_sizes", int, source)
    joints = _items(document, "robot.joints", str, source)
    output = _field(document, "architecture.output", str, source)
    if output not in ("tanh", "clip") or not sizes:
        raise _not_a_description(source, f"'architecture.output' {output!r} is not tanh or clip")
    # The redundant fields are for people and other tools; they must agree with the rest.
    for key, kind, expected in (
        ("architecture.kind", str, "mlp"),
        ("observation.size", int, sizes[0]),
        ("observation.clip", float, OBSERVATION_BOUND),
        ("action.size", int, sizes[-1]),
        ("robot.name", str, config.robot),
        ("robot.dof", int, len(joints)),
        ("environment.task", str, config.task.value),
    ):
        value = _field(document, key, kind, source)
        if value != expected:
            raise _not_a_description(source, f"{key!r} is {value!r} but should be {expected!r}")
    layout = _items(document, "observation.layout", str, source)
    if layout != OBSERVATION_LAYOUT:
        raise _not_a_description(
            source, f"observation layout {list(layout)} is not {list(OBSERVATION_LAYOUT)}"
        )
    seed, steps = document.get("seed"), document.get("steps")
    fields = {
        "config": config,
        "algorithm": _algorithm(document, source),
        "layer_sizes": sizes,
        "activations": _items(document, "architecture.activations", str, source),
        "squash": output == "tanh",
        "joint_names": joints,
        "observation_scales": tuple(
            float(x) for x in _items(document, "observation.scales", (int, float), source)
        ),
        "torque_scale": tuple(
            float(x) for x in _items(document, "action.torque_scale", (int, float), source)
        ),
        "weights": _field(document, "weights", str, source),
        "env_id": _env_id(document),
        "seed": seed if isinstance(seed, int) else None,
        "steps": steps if isinstance(steps, int) else None,
    }
    try:
        return PolicyDescription(**fields)
    except PolicyFileError as e:  # fields that contradict each other
        raise _not_a_description(source, str(e)) from None


def _read_weights(path: Path, description: PolicyDescription) -> NumpyActor:
    if not path.is_file():
        raise PolicyFileError(f"no weights {path.name} in {path.parent}; {_REMEDY}")
    arrays = _read_npz(path) if path.suffix == ".npz" else _read_safetensors(path)
    for name, array in arrays.items():
        if array.dtype.kind != "f" or not np.isfinite(array).all():
            raise PolicyFileError(
                f"weights {path}: {name} must hold finite floats, got {array.dtype}"
                f"{' with non-finite entries' if array.dtype.kind == 'f' else ''}; {_REWRITE}"
            )
    try:
        actor = NumpyActor.from_arrays(arrays, description.activations, squash=description.squash)
    except ValueError as e:
        raise PolicyFileError(f"weights {path}: {e}; {_REWRITE}") from None
    if actor.layer_sizes != description.layer_sizes:
        raise PolicyFileError(
            f"weights {path} have layer sizes {list(actor.layer_sizes)} but its "
            f"{POLICY_DESCRIPTION} says {list(description.layer_sizes)}; {_REWRITE}"
        )
    return actor


def _read_npz(path: Path) -> dict[str, NDArray[Any]]:
    try:
        # allow_pickle=False: an object array (a pickle) is refused, never unpickled.
        with np.load(path, allow_pickle=False) as npz:
            if not isinstance(npz, np.lib.npyio.NpzFile):
                raise ValueError("a single .npy array, not an .npz archive")
            return {name: npz[name] for name in npz.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        # NumPy reads what is not an array as a pickle, and suggests loading it unsafely.
        reason = "pickled data or junk, never unpickled" if "pickle" in str(e) else str(e)
        raise PolicyFileError(
            f"weights {path} are not a plain .npz of arrays ({reason}); {_REWRITE}"
        ) from None


def _read_safetensors(path: Path) -> dict[str, NDArray[Any]]:
    try:
        safetensors = importlib.import_module("safetensors")
        numpy_api = importlib.import_module("safetensors.numpy")
    except ImportError:
        raise PolicyFileError(
            f"weights {path} are a safetensors file and the safetensors package is not "
            "installed: pip install safetensors, or save the weights as .npz"
        ) from None
    try:
        arrays: dict[str, NDArray[Any]] = numpy_api.load_file(str(path))
    except (safetensors.SafetensorError, OSError, ValueError) as e:
        raise PolicyFileError(f"weights {path} are not a readable safetensors file ({e})") from None
    return arrays


# ------------------------------------------------------------ stable-baselines3 archives


def _sb3_actor(archive: Path, algorithm: Algorithm, trust_policy_code: bool) -> NumpyActor:
    if trust_policy_code:
        return NumpyActor.from_model(_sb3_load(archive, algorithm), algorithm)
    with _open_zip(archive) as zf:
        data = _document(_member(zf, archive, "data").decode("utf-8", "replace"), archive)
        entry = _serialized_entry(data)
        if entry is not None:
            raise PolicyCodeRefused(archive, entry)
        activation = _sb3_activation(data, archive, algorithm)
        return _sb3_weights(zf, archive, algorithm, activation)


def _serialized_entry(data: dict[str, Any]) -> str | None:
    """The dotted name of the first value marked ``:serialized:``, at any depth."""
    # Iterative: a crafted document nests as deep as JSON allows, deeper than recursion does.
    # Children go on the stack reversed, so the first entry in the document is found first.
    stack: list[tuple[str, Any]] = list(reversed(data.items()))
    while stack:
        name, value = stack.pop()
        if isinstance(value, dict):
            if SERIALIZED in value:
                return name
            stack.extend(reversed([(f"{name}.{k}", v) for k, v in value.items()]))
        elif isinstance(value, list):
            stack.extend(reversed([(f"{name}[{i}]", v) for i, v in enumerate(value)]))
    return None


def _sb3_activation(data: Mapping[str, Any], archive: Path, algorithm: Algorithm) -> str:
    kwargs = data.get("policy_kwargs") or {}
    unsupported = sorted(set(kwargs) - _SB3_NEUTRAL_KWARGS) if isinstance(kwargs, dict) else []
    if not isinstance(kwargs, dict) or unsupported or kwargs.get("use_sde") or data.get("use_sde"):
        what = f"policy_kwargs {unsupported}" if unsupported else "its policy_kwargs or use_sde"
        raise PolicyFileError(
            f"policy archive {archive}: {what} change the actor beyond the MLP the weights-only "
            f"reader runs; {_TRUST}"
        )
    return _SB3_ACTIVATION[algorithm]


def _sb3_weights(
    zf: zipfile.ZipFile, archive: Path, algorithm: Algorithm, activation: str
) -> NumpyActor:
    raw = _member(zf, archive, "policy.pth")
    try:
        import torch
    except ImportError:
        from roboctl.learning._dependencies import INSTALL_HINT

        raise PolicyFileError(
            f"reading the stable-baselines3 archive {archive} needs torch: {INSTALL_HINT}"
        ) from None
    try:
        # weights_only: torch's restricted unpickler, which builds tensors and plain
        # containers and refuses every other class (nothing in the file can run).
        state = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many kinds for a corrupt or crafted file
        reason = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise PolicyFileError(
            f"policy.pth in {archive} is not a tensors-only state dict ({reason})"
        ) from None
    if not isinstance(state, dict):
        raise PolicyFileError(f"policy.pth in {archive} is a {type(state).__name__}, not a dict")
    arrays = {
        str(k): v.detach().cpu().numpy() for k, v in state.items() if isinstance(v, torch.Tensor)
    }
    try:
        return NumpyActor.from_state_dict(arrays, algorithm, activation)
    except ValueError as e:
        raise PolicyFileError(f"policy.pth in {archive}: {e}") from None


def _open_zip(archive: Path) -> zipfile.ZipFile:
    try:
        return zipfile.ZipFile(archive)
    except (zipfile.BadZipFile, OSError) as e:
        raise PolicyFileError(
            f"{archive} is not a stable-baselines3 archive ({e}); {_REMEDY}"
        ) from None


def _member(zf: zipfile.ZipFile, archive: Path, name: str) -> bytes:
    try:
        info = zf.getinfo(name)
    except KeyError:
        raise PolicyFileError(
            f"{archive} has no {name!r}; it is not a stable-baselines3 archive"
        ) from None
    if info.file_size > _MAX_MEMBER_BYTES:
        raise PolicyFileError(
            f"{name!r} in {archive} is {info.file_size} bytes, more than a policy's "
            f"{_MAX_MEMBER_BYTES}; it is not a policy archive"
        )
    try:
        return zf.read(info)
    except (zipfile.BadZipFile, OSError, ValueError) as e:
        raise PolicyFileError(f"cannot read {name!r} in {archive} ({e})") from None


def _sb3_load(archive: Path, algorithm: Algorithm) -> object:
    # Imported here: stable-baselines3 pulls in torch. This is the one path that unpickles,
    # taken only when the caller said it trusts the archive.
    from roboctl.learning._dependencies import require_rl_extra

    require_rl_extra()
    from stable_baselines3 import PPO, SAC

    algorithm_class = SAC if algorithm is Algorithm.SAC else PPO
    return algorithm_class.load(archive, device="cpu")
