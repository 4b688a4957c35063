"""NumpyActor: a trained policy's deterministic action map, evaluated with NumPy."""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from roboctl.learning.algorithm import Algorithm
from roboctl.types import FloatArray


def _relu(x: FloatArray) -> FloatArray:
    return np.maximum(x, 0.0)


def _tanh(x: FloatArray) -> FloatArray:
    return np.tanh(x)


_ACTIVATIONS: dict[str, Callable[[FloatArray], FloatArray]] = {"ReLU": _relu, "Tanh": _tanh}
#: The activations an actor may use, by their torch names.
ACTIVATIONS = tuple(_ACTIVATIONS)

#: Where stable-baselines3 keeps the actor of each algorithm in a policy's ``state_dict``:
#: the hidden layers (``<prefix><i>.weight``, ``i`` the index in the ``nn.Sequential``), the
#: action head, and whether the output is squashed by ``tanh`` (SAC) or clipped (PPO).
_SB3_ACTOR = {
    Algorithm.SAC: ("actor.latent_pi.", "actor.mu.", True),
    Algorithm.PPO: ("mlp_extractor.policy_net.", "action_net.", False),
}


class NumpyActor:
    """``u = squash(W_k … act(W_1 o + b_1) … + b_k)``: the mean action of an MLP policy.

    A control tick cannot afford torch's per-call overhead (tens of µs for a 64×64 network);
    the same weights in NumPy float64 cost a few µs and give the same action to float32
    rounding. Built from a stable-baselines3 model with :meth:`from_model`, from its
    ``state_dict`` with :meth:`from_state_dict`, or from saved arrays with
    :meth:`from_arrays`.

    Args:
        weights: ``W_i`` of each layer, shapes ``(out, in)``.
        biases: ``b_i`` of each layer.
        activations: Name of the activation after each hidden layer (``ReLU`` or ``Tanh``).
        squash: Apply ``tanh`` to the output (SAC's squashed Gaussian); else clip to [-1, 1]
            (PPO's Gaussian mean, clipped to the action space as stable-baselines3 does).

    Raises:
        ValueError: For layers whose counts or shapes do not chain, or an unknown activation.
    """

    def __init__(
        self,
        weights: Sequence[FloatArray],
        biases: Sequence[FloatArray],
        activations: Sequence[str],
        *,
        squash: bool,
    ) -> None:
        if not weights or len(weights) != len(biases) or len(activations) != len(weights) - 1:
            raise ValueError(
                f"an MLP of {len(weights)} layers needs as many biases and one activation per "
                f"hidden layer; got {len(biases)} biases and {len(activations)} activations"
            )
        unknown = [a for a in activations if a not in _ACTIVATIONS]
        if unknown:
            raise ValueError(f"unsupported activations {unknown}; known: {sorted(_ACTIVATIONS)}")
        self._layers = [
            (np.asarray(w, dtype=float), np.asarray(b, dtype=float))
            for w, b in zip(weights, biases, strict=True)
        ]
        for i, (w, b) in enumerate(self._layers):
            inputs = w.shape[1] if w.ndim == 2 else -1
            expected = self._layers[i - 1][0].shape[0] if i else inputs
            if w.ndim != 2 or b.shape != (w.shape[0],) or inputs != expected:
                raise ValueError(
                    f"layer {i} has weight {w.shape} and bias {b.shape}; each layer needs a "
                    "weight (out, in) whose in is the previous layer's out, and a bias (out,)"
                )
        self.activation_names = tuple(activations)
        self._activations = [_ACTIVATIONS[a] for a in activations]
        self.squash = squash
        self.input_size: int = self._layers[0][0].shape[1]

    @property
    def layer_sizes(self) -> tuple[int, ...]:
        """``(inputs, hidden…, outputs)``: the width of every layer, input first."""
        return (self.input_size, *(int(w.shape[0]) for w, _ in self._layers))

    @property
    def output_size(self) -> int:
        """Length of the action."""
        return self.layer_sizes[-1]

    def __call__(self, observation: NDArray[np.floating]) -> FloatArray:
        """Mean action [-] in [-1, 1]: of one observation ``(obs,)``, or of each row of a
        batch ``(N, obs)`` (one matrix product per layer for all rows).
        """
        x: FloatArray = np.asarray(observation, dtype=float)
        batch = x.ndim == 2
        last = len(self._layers) - 1
        for i, (w, b) in enumerate(self._layers):
            x = x @ w.T + b if batch else w @ x + b
            if i < last:
                x = self._activations[i](x)
        if self.squash:
            return _tanh(x)
        clipped: FloatArray = np.minimum(np.maximum(x, -1.0), 1.0)
        return clipped

    def to_arrays(self) -> dict[str, FloatArray]:
        """The weights as named arrays, ``layers.<i>.weight`` and ``layers.<i>.bias``."""
        arrays: dict[str, FloatArray] = {}
        for i, (w, b) in enumerate(self._layers):
            arrays[f"layers.{i}.weight"] = w
            arrays[f"layers.{i}.bias"] = b
        return arrays

    @classmethod
    def from_arrays(
        cls, arrays: Mapping[str, NDArray[Any]], activations: Sequence[str], *, squash: bool
    ) -> NumpyActor:
        """The actor whose :meth:`to_arrays` gave ``arrays`` (one layer more than
        ``activations``).

        Raises:
            ValueError: For a missing or unexpected array, or shapes that do not chain.
        """
        count = len(activations) + 1
        expected = {f"layers.{i}.{part}" for i in range(count) for part in ("weight", "bias")}
        if set(arrays) != expected:
            missing, extra = sorted(expected - set(arrays)), sorted(set(arrays) - expected)
            raise ValueError(
                f"the weights of a {count}-layer MLP are layers.<i>.weight and layers.<i>.bias; "
                f"missing {missing}, unexpected {extra}"
            )
        weights = [np.asarray(arrays[f"layers.{i}.weight"]) for i in range(count)]
        biases = [np.asarray(arrays[f"layers.{i}.bias"]) for i in range(count)]
        return cls(weights, biases, activations, squash=squash)

    @classmethod
    def from_state_dict(
        cls, state: Mapping[str, NDArray[Any]], algorithm: Algorithm, activation: str
    ) -> NumpyActor:
        """The deterministic actor in a stable-baselines3 SAC or PPO MLP policy's
        ``state_dict`` (arrays by name), with ``activation`` after every hidden layer.

        Raises:
            ValueError: If the actor's layers are not in ``state``.
        """
        hidden_prefix, head, squash = _SB3_ACTOR[algorithm]
        pattern = re.compile(re.escape(hidden_prefix) + r"(\d+)\.weight")
        hidden = sorted(int(m.group(1)) for k in state if (m := pattern.fullmatch(k)))
        names = [f"{hidden_prefix}{i}." for i in hidden] + [head]
        missing = [n + p for n in names for p in ("weight", "bias") if n + p not in state]
        if missing:
            raise ValueError(
                f"no {algorithm.value.upper()} MLP actor in the weights (missing {missing}); "
                "only MlpPolicy on a flat observation is supported"
            )
        weights = [np.asarray(state[n + "weight"], dtype=float) for n in names]
        biases = [np.asarray(state[n + "bias"], dtype=float) for n in names]
        return cls(weights, biases, [activation] * len(hidden), squash=squash)

    @classmethod
    def from_model(cls, model: Any, algorithm: Algorithm) -> NumpyActor:
        """The deterministic actor of a stable-baselines3 SAC or PPO ``model`` (MLP policy
        on a flat observation)."""
        policy = model.policy
        sac = algorithm is Algorithm.SAC
        hidden = policy.actor.latent_pi if sac else policy.mlp_extractor.policy_net
        kinds = {type(layer).__name__ for layer in hidden} - {"Linear"}
        if len(kinds) > 1:
            raise ValueError(f"an actor mixing activations {sorted(kinds)} is not supported")
        state = {k: v.detach().cpu().numpy() for k, v in policy.state_dict().items()}
        return cls.from_state_dict(state, algorithm, kinds.pop() if kinds else "ReLU")
