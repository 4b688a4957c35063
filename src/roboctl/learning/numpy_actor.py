"""NumpyActor: a trained policy's deterministic action map, evaluated with NumPy."""

from __future__ import annotations

from collections.abc import Callable, Sequence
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


class NumpyActor:
    """``u = squash(W_k … act(W_1 o + b_1) … + b_k)``: the mean action of an MLP policy.

    A control tick cannot afford torch's per-call overhead (tens of µs for a 64×64 network);
    the same weights in NumPy float64 cost a few µs and give the same action to float32
    rounding. Built from a stable-baselines3 model with :meth:`from_model`.

    Args:
        weights: ``W_i`` of each layer, shapes ``(out, in)``.
        biases: ``b_i`` of each layer.
        activations: Name of the activation after each hidden layer (``ReLU`` or ``Tanh``).
        squash: Apply ``tanh`` to the output (SAC's squashed Gaussian); else clip to [-1, 1]
            (PPO's Gaussian mean, clipped to the action space as stable-baselines3 does).
    """

    def __init__(
        self,
        weights: Sequence[FloatArray],
        biases: Sequence[FloatArray],
        activations: Sequence[str],
        *,
        squash: bool,
    ) -> None:
        if len(weights) != len(biases) or len(activations) != len(weights) - 1:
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
        self._activations = [_ACTIVATIONS[a] for a in activations]
        self.squash = squash
        self.input_size = self._layers[0][0].shape[1]

    def __call__(self, observation: NDArray[np.floating]) -> FloatArray:
        """Mean action in [-1, 1] for one observation."""
        x: FloatArray = np.asarray(observation, dtype=float)
        last = len(self._layers) - 1
        for i, (w, b) in enumerate(self._layers):
            x = w @ x + b
            if i < last:
                x = self._activations[i](x)
        if self.squash:
            return _tanh(x)
        clipped: FloatArray = np.minimum(np.maximum(x, -1.0), 1.0)
        return clipped

    @classmethod
    def from_model(cls, model: Any, algorithm: Algorithm) -> NumpyActor:
        """The deterministic actor of a stable-baselines3 SAC or PPO ``model`` (MLP policy
        on a flat observation)."""
        policy = model.policy
        if algorithm is Algorithm.SAC:
            hidden, head, squash = policy.actor.latent_pi, policy.actor.mu, True
        else:
            hidden, head, squash = policy.mlp_extractor.policy_net, policy.action_net, False
        weights: list[FloatArray] = []
        biases: list[FloatArray] = []
        activations: list[str] = []
        for layer in [*hidden, head]:
            name = type(layer).__name__
            if name == "Linear":
                weights.append(layer.weight.detach().cpu().numpy().astype(float))
                biases.append(layer.bias.detach().cpu().numpy().astype(float))
            else:
                activations.append(name)
        return cls(weights, biases, activations, squash=squash)
