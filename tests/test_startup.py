"""The command line starts without the heavy libraries, and the lazy package exports are the
eager ones they replaced.

``roboctl --help`` must answer at once: importing Pinocchio, MuJoCo and SciPy alone takes
about half a second. Each check runs in a fresh interpreter, since this test process has long
imported everything.
"""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from roboctl._lazy import exported_names

#: What parsing may never import (the issue's list, and NumPy: the parser needs none of it).
HEAVY = ("pinocchio", "mujoco", "scipy", "matplotlib", "torch", "ray", "numpy", "numba")

LAZY_PACKAGES = (
    "roboctl",
    "roboctl.controllers",
    "roboctl.controllers.task_space",
    "roboctl.estimators",
    "roboctl.experiments",
    "roboctl.logs",
    "roboctl.models",
    "roboctl.plants",
    "roboctl.rendering",
    "roboctl.runtime",
    "roboctl.trajectories",
    "roboctl.trajectories.cartesian",
)


def _heavy_modules_after(code: str) -> dict[str, object]:
    """Run ``code`` in a fresh interpreter; the heavy modules it loaded and what it printed."""
    probe = (
        "import sys, json, contextlib, io\n"
        "out = io.StringIO()\n"
        f"with contextlib.redirect_stdout(out):\n    {code}\n"
        f"print(json.dumps({{'loaded': [m for m in {HEAVY!r} if m in sys.modules], "
        "'out': out.getvalue()}))"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=120
    )
    result: dict[str, object] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def test_importing_the_cli_loads_no_heavy_library() -> None:
    assert _heavy_modules_after("import roboctl.cli")["loaded"] == []


def test_every_help_page_is_built_without_a_heavy_library() -> None:
    code = (
        "from roboctl.cli.parser import build_parser; import argparse; p = build_parser(); "
        "p.format_help(); "
        "[s.format_help() for a in p._actions if isinstance(a, argparse._SubParsersAction) "
        "for s in a.choices.values()]"
    )
    assert _heavy_modules_after(code)["loaded"] == []


def test_listing_the_robots_loads_no_model() -> None:
    result = _heavy_modules_after("from roboctl.cli import main; main(['robots', '--json'])")
    assert result["loaded"] == []
    listed = json.loads(str(result["out"]))
    assert [row["name"] for row in listed] == ["planar2", "panda", "ur5", "iiwa14"]


def test_the_catalog_agrees_with_the_loaded_robots() -> None:
    from roboctl.models.builtin import BUILTIN_ROBOTS
    from roboctl.models.catalog import BUILTIN_CATALOG

    assert list(BUILTIN_CATALOG) == list(BUILTIN_ROBOTS)
    for name, listed in BUILTIN_CATALOG.items():
        assert listed.dof == BUILTIN_ROBOTS[name].build_model().dof, name
        assert listed.source == BUILTIN_ROBOTS[name].source


@pytest.mark.parametrize("package", LAZY_PACKAGES)
def test_lazy_exports_are_the_package_api(package: str) -> None:
    module = importlib.import_module(package)
    init = Path(str(module.__file__)).read_text(encoding="utf-8")
    sources = exported_names(init)
    # Every listed name is served, and nothing is served that is not listed.
    assert set(sources) == set(module.__all__), set(sources) ^ set(module.__all__)
    for name, (source, attribute) in sources.items():
        assert getattr(module, name) is getattr(importlib.import_module(source), attribute)


def test_an_export_named_like_its_submodule_stays_the_export() -> None:
    # runtime.simulate is a function and a module: importing the module must not replace
    # the function the package exports (as an eager `from .simulate import simulate` did).
    code = (
        "import roboctl.runtime.simulate, roboctl.runtime as r, types; "
        "print(isinstance(r.simulate, types.FunctionType))"
    )
    probe = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert probe.stdout.strip() == "True"
