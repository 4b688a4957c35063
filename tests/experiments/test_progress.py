"""Progress of compare, advise and demo: the labels and counts, and the terminal choice."""

from __future__ import annotations

import io
from pathlib import Path

from rich.console import Console

from roboctl.experiments import demo
from roboctl.experiments.advise import advise
from roboctl.experiments.compare import Comparison, compare
from roboctl.experiments.progress import (
    RichProgress,
    SilentProgress,
    progress_for,
    within,
)
from roboctl.experiments.scenario import Scenario


class Recording:
    """A Progress that records every call, and checks the calls come in a sane order."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, ...]] = []
        self.open = False

    def start(self, total: int, what: str) -> None:
        assert not self.open, "start inside a running batch"
        self.open = True
        self.calls.append(("start", str(total), what))

    def step(self, label: str) -> None:
        assert self.open, "step outside a batch"
        self.calls.append(("step", label))

    def done(self) -> None:
        self.open = False
        self.calls.append(("done",))

    @property
    def steps(self) -> list[str]:
        return [call[1] for call in self.calls if call[0] == "step"]


class FakeStream(io.StringIO):
    def __init__(self, tty: bool) -> None:
        super().__init__()
        self._tty = tty

    def isatty(self) -> bool:
        return self._tty


SHORT = {"duration": 1.0}


def test_compare_reports_each_law_as_it_runs():
    progress = Recording()
    comparison = compare(
        Scenario().with_overrides(SHORT), ["pd_gravity", "computed_torque"], progress=progress
    )
    assert len(comparison.ranking) == 2
    assert progress.calls == [
        ("start", "2", "compare"),
        ("step", "running pd_gravity"),
        ("step", "running computed_torque"),
        ("done",),
    ]


def test_advise_reports_every_measured_law():
    progress = Recording()
    advice = advise(Scenario().with_overrides(SHORT), progress=progress)
    measured = len(advice.comparison.ranking)
    assert measured >= 2
    assert progress.calls[0] == ("start", str(measured), "advise")
    assert sorted(progress.steps) == sorted(
        f"running {e.controller}" for e in advice.comparison.ranking
    )
    assert progress.calls[-1] == ("done",)


def test_demo_counts_every_run_and_report_in_one_batch(monkeypatch, tmp_path):
    laws: dict[str, list[str]] = {}

    def fake_compare(scenario, controllers, *, progress):
        # The real compare's steps (tested above); the demo must count them in its total.
        progress.start(len(controllers), "compare")  # a sub-batch: must not restart the bar
        for name in controllers:
            progress.step(f"running {name}")
        progress.done()
        laws[str(len(laws))] = list(controllers)
        return Comparison(scenario, "rms_joint_error_rad", ())

    def fake_write_report(out_dir, runs, model, **kwargs):
        return Path(out_dir) / "report.html"

    monkeypatch.setattr(demo, "compare", fake_compare)
    monkeypatch.setattr("roboctl.experiments.report.write_report", fake_write_report)
    progress = Recording()
    demo.run_demo(tmp_path, progress=progress)
    joint, free, contact = laws.values()
    total = len(joint) + len(free) + len(contact) + 4  # three group reports and the combined one
    assert progress.calls[0] == ("start", str(total), "demo")
    assert progress.calls[-1] == ("done",)
    assert [c[0] for c in progress.calls[1:-1]] == ["step"] * total  # one batch, never restarted
    assert progress.steps == [
        *(f"joint: running {n}" for n in joint),
        *(f"free space: running {n}" for n in free),
        *(f"contact: running {n}" for n in contact),
        "writing the joint report",
        "writing the free space report",
        "writing the contact report",
        "writing the combined report",
    ]


def test_within_forwards_steps_only():
    outer = Recording()
    outer.start(3, "all")
    inner = within(outer, "group")
    inner.start(7, "ignored")
    inner.step("running pid")
    inner.done()
    assert outer.open  # the inner batch's end did not close the outer one
    assert outer.calls == [("start", "3", "all"), ("step", "group: running pid")]


def test_progress_is_silent_when_piped_and_drawn_on_a_terminal():
    piped = FakeStream(tty=False)
    quiet = progress_for(piped)
    assert isinstance(quiet, SilentProgress)
    quiet.start(2, "compare")
    quiet.step("running pid")
    quiet.done()
    assert piped.getvalue() == ""
    assert isinstance(progress_for(FakeStream(tty=True)), RichProgress)


def test_rich_progress_shows_the_law_and_how_many_remain():
    stream = FakeStream(tty=True)
    console = Console(file=stream, force_terminal=True, width=100)
    progress = RichProgress(console)
    progress.start(7, "compare")
    progress.step("running pid")
    progress.step("running hinf")
    progress.step("running sliding_mode")
    console.print(progress._bar.get_renderable())  # the line as a terminal would show it now
    progress.done()
    text = stream.getvalue()
    assert "compare · running sliding_mode (3/7)" in text
    assert "2/7" in text  # two laws finished, five remain
