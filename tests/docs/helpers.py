"""Shared by the documentation tests: the docs hook module and the pages."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


def docs_hook() -> ModuleType:
    """``docs/hooks/roboctl_docs.py`` imported as a module (it needs no MkDocs to import)."""
    name = "roboctl_docs_hook"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, DOCS / "hooks" / "roboctl_docs.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def pages() -> list[Path]:
    """Every Markdown page of the site's source (the API pages are generated at build)."""
    skip = {DOCS / "hooks", DOCS / "examples"}
    return sorted(p for p in DOCS.rglob("*.md") if not any(s in p.parents for s in skip))
