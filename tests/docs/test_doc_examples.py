"""Every law example of the documentation runs, and its figure and results table are drawn.

The docs build runs them too (and shows their output); running them here means a change that
breaks an example fails the ordinary test suite, without building the site. Each example is a
short simulated run (1–3 s of robot time), so the whole set takes seconds.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from roboctl import RunLog

from .helpers import docs_hook

#: Covered by the docs build only: it trains a PPO policy (torch, ~10 s), which the learning
#: tests (tests/learning) already exercise; every other example runs here as well.
BUILD_ONLY = {"learned"}


@pytest.mark.parametrize("name", [n for n in docs_hook().example_names() if n not in BUILD_ONLY])
def test_example_runs_and_draws_its_figure(name):
    hook = docs_hook()
    module = hook.load_example(name)
    runs = module.run()
    assert runs, f"docs/examples/{name}.py returned no runs"
    for label, log in runs.items():
        assert isinstance(log, RunLog), label
        assert log.steps > 0, label
        assert np.isfinite(log.tau).all(), f"{name}: {label} commanded a non-finite torque"
    png = hook.figure_png(runs, module)
    assert png.startswith(b"\x89PNG"), "the figure is not a PNG"
    table = hook.results_table(runs, module)
    assert table.count("\n") == len(runs) + 1, "one table row per run"


def test_examples_show_what_their_pages_claim():
    # The pages interpret the figures; these are the claims they make, measured.
    hook = docs_hook()

    def rms(log):
        return float(np.sqrt(np.mean(log.joint_error**2)))

    ct = hook.load_example("computed_torque").run()
    # "two orders of magnitude less error" on the exact model.
    assert rms(ct["computed torque"]) < 0.01 * rms(ct["PD + gravity"])
    ilc = list(hook.load_example("ilc").run().values())
    errors = [rms(log) for log in ilc]
    # "each trial's error is a fraction of the one before".
    assert all(b < a for a, b in itertools.pairwise(errors)), errors
    pid = hook.load_example("pid").run()
    # Without the integral a steady error remains against gravity.
    assert abs(pid["PID"].joint_error[-1]).max() < abs(pid["PD (ki = 0)"].joint_error[-1]).max()
