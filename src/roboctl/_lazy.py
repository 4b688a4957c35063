"""Package attributes imported on first use, so ``import roboctl.cli`` stays cheap.

A package lists what it exports once, as ordinary imports under ``if TYPE_CHECKING:`` (type
checkers, IDEs and the docs read them as usual), and then calls::

    lazy_exports(__name__, __file__)

At run time those imports are not executed; the first access to a name imports its module.
Importing Pinocchio, MuJoCo and SciPy takes most of a second, and the command line must answer
``--help`` without any of them.

Each export is a data descriptor on the package's module class rather than a module
``__getattr__``: a package may export a name its own submodule also has
(``roboctl.runtime.simulate`` is a function and a module), and the import system binds the
submodule onto the package when something imports it. An eager ``from .simulate import
simulate`` in ``__init__`` won that race by running last; the descriptor wins it by ignoring
that one binding.
"""

from __future__ import annotations

import ast
import importlib
import sys
import types
from pathlib import Path
from typing import Any


def lazy_exports(package: str, init_file: str) -> None:
    """Serve the names ``init_file`` imports under ``if TYPE_CHECKING:``, importing on use.

    Args:
        package: The package's ``__name__``.
        init_file: The package's ``__file__`` (its ``__init__.py``).
    """
    module = sys.modules[package]
    exports = exported_names(Path(init_file).read_text(encoding="utf-8"))
    namespace = {
        name: _Export(package, name, source, attribute)
        for name, (source, attribute) in exports.items()
    }
    module.__class__ = type("LazyPackage", (types.ModuleType,), namespace)


def exported_names(init_source: str) -> dict[str, tuple[str, str]]:
    """``name -> (module, attribute)`` for every ``from M import A [as B]`` of the source's
    top-level ``if TYPE_CHECKING:`` blocks."""
    names: dict[str, tuple[str, str]] = {}
    for node in ast.parse(init_source).body:
        if not (isinstance(node, ast.If) and _is_type_checking(node.test)):
            continue
        for statement in node.body:
            if isinstance(statement, ast.ImportFrom) and statement.module and not statement.level:
                for alias in statement.names:
                    names[alias.asname or alias.name] = (statement.module, alias.name)
    return names


class _Export:
    """One exported name: imported from its module on first read, then kept."""

    _UNSET = object()

    def __init__(self, package: str, name: str, source: str, attribute: str) -> None:
        self._submodule = f"{package}.{name}"
        self._source = source
        self._attribute = attribute
        self._value: Any = self._UNSET

    def __get__(self, instance: object, owner: type | None = None) -> Any:
        if instance is None:
            return self
        if self._value is self._UNSET:
            self._value = getattr(importlib.import_module(self._source), self._attribute)
        return self._value

    def __set__(self, instance: object, value: Any) -> None:
        # The import system binding a same-named submodule onto the package: the export
        # keeps its name (as the eager import did). Any other assignment (a test's
        # monkeypatch) replaces the export.
        if isinstance(value, types.ModuleType) and value.__name__ == self._submodule:
            return
        self._value = value


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )
