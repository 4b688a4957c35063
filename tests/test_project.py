"""The project's promises about itself: README commands, CI, examples, public API hygiene."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

import roboctl

ROOT = Path(__file__).resolve().parents[1]


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"```bash\n(.*?)```", text, re.S)
    assert block is not None, "README must open with a bash block of set-up commands"
    assert text.index("```bash") < text.index("\n## "), "the commands must come first"
    return [line for line in block.group(1).splitlines() if line.strip()]


def test_readme_opens_with_exactly_two_commands():
    install_and_demo, install_and_test = readme_commands()
    assert "roboctl demo" in install_and_demo
    assert ".[test]" in install_and_test
    assert "pytest" in install_and_test


def test_ci_runs_the_readme_test_command_verbatim_plus_linters():
    ci = (ROOT / ".ci" / "run").read_text()
    assert readme_commands()[1] in ci.splitlines()
    for tool in ("ruff check", "ruff format --check", "mypy src"):
        assert tool in ci


def test_readme_python_example_runs():
    text = (ROOT / "README.md").read_text()
    block = re.search(r"```python\n(.*?)```", text, re.S)
    assert block is not None
    exec(compile(block.group(1), "README.md", "exec"), {})


@pytest.mark.parametrize("script", sorted((ROOT / "examples").glob("*.py")), ids=lambda p: p.name)
def test_examples_run(script):
    runpy.run_path(str(script), run_name="__main__")


def test_package_docstring_tour_runs():
    tour = roboctl.__doc__.split("::", 1)[1]
    exec(compile(inspect.cleandoc(tour), "roboctl.__doc__", "exec"), {})


def public_members():
    for info in pkgutil.walk_packages(roboctl.__path__, "roboctl."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        module = importlib.import_module(info.name)
        yield info.name, module
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != info.name:
                continue
            if inspect.isclass(obj) or inspect.isfunction(obj):
                yield f"{info.name}.{name}", obj
                if inspect.isclass(obj):
                    for attr, member in vars(obj).items():
                        if attr.startswith("_") or not (
                            inspect.isfunction(member) or isinstance(member, property)
                        ):
                            continue
                        yield f"{info.name}.{name}.{attr}", member


def test_every_public_name_has_a_docstring():
    missing = [name for name, obj in public_members() if not inspect.getdoc(obj)]
    assert not missing, f"undocumented public names: {missing}"


def test_no_public_function_swallows_unknown_keywords():
    offenders = []
    for name, obj in public_members():
        function = obj.fget if isinstance(obj, property) else obj
        if not callable(function) or inspect.isclass(function):
            continue
        try:
            parameters = inspect.signature(function).parameters.values()
        except (TypeError, ValueError):
            continue
        if any(p.kind is p.VAR_KEYWORD for p in parameters):
            offenders.append(name)
    assert not offenders, f"public functions taking **kwargs: {offenders}"


def test_controllers_never_import_plants_or_mujoco():
    for path in (ROOT / "src" / "roboctl" / "controllers").rglob("*.py"):
        source = path.read_text()
        assert not re.search(r"^\s*(from|import)\s+(roboctl\.plants|mujoco)", source, re.M), path


def test_mujoco_is_imported_only_under_plants():
    # ... and under rendering, which draws the plant's MuJoCo model (it sits above the
    # engine, whose real-time mode paces the viewer, so it cannot live under plants), and
    # under batch, whose batched plant steps many MuJoCo worlds with MuJoCo's own pool.
    for path in (ROOT / "src" / "roboctl").rglob("*.py"):
        if {"plants", "rendering", "batch"} & set(path.parts):
            continue
        assert not re.search(r"^\s*(from|import)\s+mujoco", path.read_text(), re.M), path


def test_importing_roboctl_does_not_print():
    out = subprocess.run(
        [sys.executable, "-c", "import roboctl"], capture_output=True, text=True, check=True
    )
    assert out.stdout == ""
    assert out.stderr == ""
