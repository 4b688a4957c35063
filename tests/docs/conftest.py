"""The ``docs`` marker: tests that build the documentation site and open it in Chromium.

They need the ``docs`` extra and a Chromium, and take a minute, so the ordinary test run leaves
them out; ``.ci/run`` selects them with ``pytest -m docs tests/docs``. Any explicit ``-m``
expression decides for itself.
"""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.option.markexpr:
        return
    deselected = [item for item in items if item.get_closest_marker("docs") is not None]
    if deselected:
        config.hook.pytest_deselected(items=deselected)
        items[:] = [item for item in items if item.get_closest_marker("docs") is None]
