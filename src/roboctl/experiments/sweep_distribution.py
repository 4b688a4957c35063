"""Monte-Carlo distributions of a sweep's ``[random]`` table.

A distribution is written as an inline table with exactly one key, the distribution's name::

    "plant.payload_kg" = { uniform = [0, 3] }        # low, high (same unit as the field)
    "plant.mass_scale" = { normal = [1.0, 0.1] }     # mean, standard deviation
    "controller.name" = { choice = ["pd_gravity", "computed_torque"] }  # equally likely

Draws come from a seeded :class:`numpy.random.Generator`, one scalar at a time, so the first
``N`` draws of a sweep stay the same when its draw count grows.
"""

from __future__ import annotations

import difflib
import enum
import math
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np


class DistributionKind(enum.Enum):
    """The distributions a ``[random]`` entry may name."""

    UNIFORM = "uniform"
    NORMAL = "normal"
    CHOICE = "choice"


class Distribution(NamedTuple):
    """One path's distribution.

    Attributes:
        kind: Which distribution.
        parameters: ``(low, high)`` for uniform, ``(mean, std)`` for normal, the values for
            choice.
    """

    kind: DistributionKind
    parameters: tuple[Any, ...]

    @classmethod
    def parse(cls, spec: Any, where: str) -> tuple[Distribution | None, list[str]]:
        """Read a TOML inline table such as ``{ uniform = [0, 3] }``.

        Args:
            spec: The TOML value.
            where: The entry's name in messages (e.g. ``random."plant.payload_kg"``).

        Returns:
            The distribution (None when invalid) and the one-line problems found.
        """
        known = [kind.value for kind in DistributionKind]
        if not isinstance(spec, Mapping) or len(spec) != 1:
            return None, [
                f"{where}: expected one distribution such as {{ uniform = [low, high] }}, "
                f"got {spec!r} (known: {', '.join(known)})"
            ]
        ((name, raw),) = spec.items()
        try:
            kind = DistributionKind(name)
        except ValueError:
            close = difflib.get_close_matches(str(name), known, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            return None, [
                f"{where}: unknown distribution {name!r}{hint} (known: {', '.join(known)})"
            ]
        if kind is DistributionKind.CHOICE:
            if not isinstance(raw, list) or not raw:
                return None, [f"{where}: choice needs a non-empty list of values, got {raw!r}"]
            return cls(kind, tuple(raw)), []
        numbers = (
            isinstance(raw, list)
            and len(raw) == 2
            and all(
                isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                for x in raw
            )
        )
        if kind is DistributionKind.UNIFORM:
            if not numbers or raw[0] > raw[1]:
                return None, [
                    f"{where}: uniform needs [low, high], two finite numbers with low <= high, "
                    f"got {raw!r}"
                ]
        elif not numbers or raw[1] < 0:
            return None, [
                f"{where}: normal needs [mean, std], two finite numbers with std >= 0, got {raw!r}"
            ]
        return cls(kind, (float(raw[0]), float(raw[1]))), []

    def sample(self, rng: np.random.Generator) -> Any:
        """One draw (a Python scalar, JSON-ready)."""
        if self.kind is DistributionKind.UNIFORM:
            return float(rng.uniform(self.parameters[0], self.parameters[1]))
        if self.kind is DistributionKind.NORMAL:
            return float(rng.normal(self.parameters[0], self.parameters[1]))
        return self.parameters[int(rng.integers(len(self.parameters)))]

    def typical(self) -> Any:
        """A representative value (low bound, mean, first choice), to check the path early."""
        return self.parameters[0]

    def to_dict(self) -> dict[str, list[Any]]:
        """The TOML/JSON form, the inverse of :meth:`parse`."""
        return {self.kind.value: list(self.parameters)}
