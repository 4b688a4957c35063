"""The check that the optional ``rl`` extra (gymnasium, stable-baselines3, torch) is installed."""

from __future__ import annotations

import importlib

#: The one-line remedy shown whenever the extra is missing.
INSTALL_HINT = "install the rl extra: pip install 'roboctl[rl]'"

_REQUIRED = ("gymnasium", "stable_baselines3", "torch")


def require_rl_extra() -> None:
    """Import the ``rl`` extra's packages, or raise one ImportError that names the extra."""
    missing = []
    for name in _REQUIRED:
        try:
            importlib.import_module(name)
        except ImportError:
            missing.append(name)
    if missing:
        raise ImportError(f"roboctl.learning needs {', '.join(missing)}; {INSTALL_HINT}")
