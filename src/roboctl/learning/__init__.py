"""Learning-based control: identification, learned models, Gymnasium environments, policies.

Identification (least squares on the regressor's base parameters) and the learned residual
model need only NumPy and SciPy and import eagerly. Everything model-free — environments,
PPO/SAC training, policies as controllers, domain randomisation — needs the optional ``rl``
extra (gymnasium, stable-baselines3, CPU torch)::

    pip install 'roboctl[rl]'

and is imported on first use; a missing extra then raises one ImportError naming it. When
gymnasium is installed, importing this package registers the environment ids
(``roboctl/Reach-v1``, ``roboctl/Track-v1``, ``roboctl/ResidualTrack-v1``,
``roboctl/RandomizedTrack-v1``); ``import roboctl`` imports none of this.
"""

from __future__ import annotations

import importlib
from typing import Any

from roboctl.learning.base_parameters import BaseParameters
from roboctl.learning.identification import (
    IdentifiedParameters,
    JointMotionSamples,
    ZeroPhaseDifferentiator,
    identify,
)
from roboctl.learning.residual_model import ResidualDynamicsModel, ResidualInputs, ResidualSettings

#: Model-free names and the module each lives in (imported when first used).
_RL_NAMES = {
    "ActionMode": "action_mode",
    "Algorithm": "algorithm",
    "DomainRandomization": "domain_randomization",
    "EnvBackend": "env_backend",
    "EnvConfig": "env_config",
    "Episode": "episode",
    "GpuBackendUnavailable": "gpu_training",
    "HeldActionLayer": "held_action_layer",
    "ManipulatorEnv": "manipulator_env",
    "PlantParameters": "plant_parameters",
    "PolicyController": "policy_controller",
    "PolicyInterface": "policy_interface",
    "ENVIRONMENTS": "registration",
    "env_config": "registration",
    "make_env": "registration",
    "make_vector_env": "registration",
    "register_environments": "registration",
    "PolicyEvaluation": "sim_to_real",
    "SimToRealComparison": "sim_to_real",
    "compare_domain_randomization": "sim_to_real",
    "evaluate_policy": "sim_to_real",
    "TaskKind": "task_kind",
    "TrainingResult": "training",
    "train": "training",
}


def __getattr__(name: str) -> Any:
    module = _RL_NAMES.get(name)
    if module is None:
        raise AttributeError(f"module 'roboctl.learning' has no attribute {name!r}")
    from roboctl.learning._dependencies import require_rl_extra

    require_rl_extra()
    return getattr(importlib.import_module(f"roboctl.learning.{module}"), name)


try:
    import gymnasium  # noqa: F401  (registration needs gymnasium only, not torch)
except ImportError:
    pass  # the model-free names then raise the one-line "install the rl extra" on use
else:
    # Entry points are strings: `gym.make` works right after `import roboctl.learning`.
    from roboctl.learning.registration import env_config  # shadows the submodule's name
    from roboctl.learning.registration import register_environments as _register

    _register()

__all__ = [
    "ENVIRONMENTS",
    "ActionMode",
    "Algorithm",
    "BaseParameters",
    "DomainRandomization",
    "EnvBackend",
    "EnvConfig",
    "Episode",
    "GpuBackendUnavailable",
    "HeldActionLayer",
    "IdentifiedParameters",
    "JointMotionSamples",
    "ManipulatorEnv",
    "PlantParameters",
    "PolicyController",
    "PolicyEvaluation",
    "PolicyInterface",
    "ResidualDynamicsModel",
    "ResidualInputs",
    "ResidualSettings",
    "SimToRealComparison",
    "TaskKind",
    "TrainingResult",
    "ZeroPhaseDifferentiator",
    "compare_domain_randomization",
    "env_config",
    "evaluate_policy",
    "identify",
    "make_env",
    "make_vector_env",
    "register_environments",
    "train",
]
