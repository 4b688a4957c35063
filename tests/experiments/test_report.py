"""write_report: the files it writes, the plots are real PNGs, the page is self-contained."""

from __future__ import annotations

import base64
import dataclasses
import html
import json
import re
import struct
from html.parser import HTMLParser
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from roboctl.errors import DimensionMismatch
from roboctl.experiments.metrics import METRIC_LABELS, RunKind, summarize
from roboctl.experiments.report import compute_time_warnings, rankings, write_report
from roboctl.models import load_robot
from roboctl.runtime.run_log import RunLog

from .synthetic import synthetic_log

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
EXPECTED_PLOTS = {
    "joint_error.png",
    "cartesian_error.png",
    "cartesian_path.png",
    "torques.png",
    "forces.png",
}


class _PageParser(HTMLParser):
    """Collects every tag with its attributes, and the text of <title>."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.title = ""
        self._in_title = False

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        self._in_title = tag == "title"

    def handle_endtag(self, tag):
        self._in_title = False

    def handle_data(self, data):
        if self._in_title:
            self.title += data


def parse(path: Path) -> _PageParser:
    parser = _PageParser()
    parser.feed(path.read_text(encoding="utf-8"))
    return parser


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == PNG_SIGNATURE
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def test_writes_logs_metrics_and_every_plot(comparison_report):
    out = comparison_report.path.parent
    assert comparison_report.path.name == "report.html"
    names = {p.name for p in out.iterdir()}
    assert names >= EXPECTED_PLOTS
    # Each log round-trips through its .npz (names made file-safe).
    for name, stem in (("PD + gravity", "PD_gravity"), ("computed torque", "computed_torque"),
                       ("hybrid press", "hybrid_press")):  # fmt: skip
        assert RunLog.load(out / f"{stem}.npz") == comparison_report.runs[name]
    # metrics.json is strict JSON (no NaN/Infinity) and holds exactly the metrics passed in.
    text = (out / "metrics.json").read_text()
    stored = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert stored == {n: m.to_dict() for n, m in comparison_report.metrics.items()}
    # The press run is judged against the target its own log carries.
    assert "rms_force_error_n" in stored["hybrid press"]
    assert stored["hybrid press"]["target_force_n"] == pytest.approx(10.0, rel=1e-12)  # conftest


def test_plots_are_valid_non_blank_pngs(comparison_report):
    out = comparison_report.path.parent
    for name in EXPECTED_PLOTS:
        data = (out / name).read_bytes()
        width, height = png_size(data)
        assert width >= 400
        assert height >= 300
        pixels = matplotlib.image.imread(out / name)  # decodes the whole image: it is valid
        assert pixels.shape[:2] == (height, width)
        assert pixels[..., :3].std() > 0.01, f"{name} is blank"


def test_every_image_is_an_embedded_data_uri_of_a_written_plot(comparison_report):
    page = parse(comparison_report.path)
    images = [attrs for tag, attrs in page.tags if tag == "img"]
    assert len(images) == len(EXPECTED_PLOTS)
    written = {(comparison_report.path.parent / n).read_bytes() for n in EXPECTED_PLOTS}
    embedded = set()
    for attrs in images:
        src = attrs["src"] or ""
        prefix = "data:image/png;base64,"
        assert src.startswith(prefix)
        embedded.add(base64.b64decode(src[len(prefix) :], validate=True))
        assert attrs.get("alt")
    assert embedded == written


def test_page_loads_nothing_from_elsewhere(comparison_report):
    text = comparison_report.path.read_text(encoding="utf-8")
    page = parse(comparison_report.path)
    tags = {tag for tag, _ in page.tags}
    assert not tags & {"script", "link", "iframe", "object", "embed"}
    for tag, attrs in page.tags:
        for attribute in ("src", "href"):
            value = attrs.get(attribute)
            assert value is None or value.startswith("data:"), (tag, attribute, value[:40])
    assert "http://" not in text
    assert "https://" not in text
    assert "url(" not in text
    assert "@import" not in text
    # The browser is told the same: nothing but inline styles and data: images.
    assert any(
        tag == "meta" and attrs.get("http-equiv") == "Content-Security-Policy"
        for tag, attrs in page.tags
    )


def test_each_kind_is_ranked_by_its_own_metric(comparison_report):
    text = comparison_report.path.read_text(encoding="utf-8")
    page = parse(comparison_report.path)
    assert page.title == "Panda <comparison>"
    assert "Panda &lt;comparison&gt;" in text
    ranked = rankings(comparison_report.runs, comparison_report.metrics)
    # Two joint runs and a press: two rankings, never one across kinds.
    assert [(r.kind, r.metric) for r in ranked] == [
        (RunKind.JOINT, "rms_joint_error_rad"),
        (RunKind.CONTACT, "rms_force_error_n"),
    ]
    joint, contact = ranked
    assert set(joint.order) == {"PD + gravity", "computed torque"}
    values = [comparison_report.metrics[n].rms_joint_error_rad for n in joint.order]
    assert values == sorted(values)
    assert contact.order == ("hybrid press",)
    # Ranks restart per kind: the press run is #1 of its kind, whatever its joint numbers.
    for r in ranked:
        positions = [text.index(f'{name} <span class="rank">#{i + 1}</span>')
                     for i, name in enumerate(r.order)]  # fmt: skip
        assert positions == sorted(positions)
    assert html.escape("Joint-space runs, by RMS joint error [rad], lowest first") in text
    assert html.escape("Contact task runs, by RMS normal-force error [N], lowest first") in text
    for field in ("rms_joint_error_rad", "rms_force_error_n", "mechanical_energy_j"):
        assert f'<th scope="row">{html.escape(METRIC_LABELS[field])}</th>' in text


def _joint_runs(model, errors_mrad, **metadata):
    """Short synthetic joint logs, each with a constant error of the given size [mrad]."""
    t = np.arange(5) * 1e-3
    home = np.tile(model.home, (5, 1))
    return {
        name: synthetic_log(
            t, home - 1e-3 * error, q_ref=home, tau_applied=np.ones((5, 7)), metadata=metadata
        )
        for name, error in errors_mrad.items()
    }


def _task_run(model, offset_mm, force_error_n=None):
    """A synthetic task run at home, its tool reference ``offset_mm`` away along world x; with
    a ``force_error_n``, a press on a table (normal +z) asking for 10 N and getting more."""
    t = np.arange(5) * 1e-3
    home = model.frame_pose(model.home)
    series = {
        "q_ref": np.tile(model.home, (5, 1)),
        "task_position_ref": np.tile(home.translation + np.array([offset_mm * 1e-3, 0, 0]), (5, 1)),
        "task_rotation_ref": np.tile(home.rotation.ravel(), (5, 1)),
    }
    if force_error_n is not None:
        series["task_normal"] = np.tile([0.0, 0.0, 1.0], (5, 1))
        series["task_wrench_ref"] = np.tile([0.0, 0.0, 10.0, 0.0, 0.0, 0.0], (5, 1))
        series["wrench"] = np.tile([0.0, 0.0, 10.0 + force_error_n, 0.0, 0.0, 0.0], (5, 1))
    return synthetic_log(t, np.tile(model.home, (5, 1)), **series)


def test_runs_of_different_kinds_are_never_ranked_together(tmp_path):
    model = load_robot("panda")
    joint = _joint_runs(model, {"joint worse": 2.0, "joint better": 1.0})
    # The contact runs have the smallest tool errors of all, the free-space runs the largest:
    # one ranking by tool error would put a contact run first.
    runs = {
        "joint worse": joint["joint worse"],
        "free worse": _task_run(model, 4.0),
        "contact worse": _task_run(model, 0.0, force_error_n=2.0),
        "free better": _task_run(model, 3.0),
        "contact better": _task_run(model, 0.5, force_error_n=1.0),
        "joint better": joint["joint better"],
    }
    metrics = {name: summarize(log, model) for name, log in runs.items()}
    ranked = rankings(runs, metrics)
    assert [(r.kind, r.order) for r in ranked] == [
        (RunKind.JOINT, ("joint better", "joint worse")),
        (RunKind.FREE_SPACE, ("free better", "free worse")),
        (RunKind.CONTACT, ("contact better", "contact worse")),
    ]
    assert metrics["contact better"].rms_force_error_n == pytest.approx(1.0, rel=1e-12)
    text = write_report(tmp_path, runs, model, title="kinds").read_text(encoding="utf-8")
    # One winner per kind in the table header (no settings logged: no second, runs table).
    assert text.count('<span class="rank">#1</span>') == 3
    # The best value of a row is picked within each kind, never across the table: the
    # free-space best (3 mm) is highlighted beside the contact best (0 mm).
    tool_best = sorted(_best_cells(text, "RMS tool position error [mm]"))
    assert tool_best == pytest.approx([0.0, 3.0], abs=1e-6)  # FK round-off, printed to 4 digits


def _best_cells(text, label):
    row = re.search(rf'<th scope="row">{re.escape(html.escape(label))}</th>(.*?)</tr>', text)
    return [float(v) for v in re.findall(r'<td class="best">([^<]*)</td>', row.group(1))]


def test_learning_runs_disclose_their_trial_in_the_ranking(tmp_path):
    model = load_robot("panda")
    runs = {
        **_joint_runs(model, {"ilc": 0.5}, trial=10),
        **_joint_runs(model, {"pid": 1.0}),
    }
    text = write_report(tmp_path, runs, model, title="learning").read_text(encoding="utf-8")
    assert "<li>ilc (trial 10): " in text
    assert 'ilc (trial 10) <span class="rank">#1</span>' in text
    assert "<li>pid: " in text  # a run without trials is named as given
    assert json.loads((tmp_path / "metrics.json").read_text())["ilc"]["learning_trials"] == 10


def test_a_run_whose_p99_compute_exceeds_its_period_is_warned_about(tmp_path):
    model = load_robot("panda")
    runs = _joint_runs(model, {"slow": 1.0, "fast": 1.0}, control_period=1e-3)
    slow = runs["slow"]
    runs["slow"] = dataclasses.replace(slow, compute_time=np.full(slow.steps, 2e-3))
    metrics = {name: summarize(log, model) for name, log in runs.items()}
    assert (metrics["slow"].compute_exceeds_period, metrics["fast"].compute_exceeds_period) == (
        True,
        False,
    )
    warning = "slow: p99 compute 2000 µs exceeds the control period 1000 µs"
    assert compute_time_warnings(metrics) == [warning]
    text = write_report(tmp_path, runs, model, title="timing").read_text(encoding="utf-8")
    assert text.count('<p class="warning">') == 1
    assert f'<p class="warning">⚠ {html.escape(warning)}' in text


def test_ranking_puts_the_smallest_error_first(tmp_path):
    model = load_robot("panda")
    runs = _joint_runs(model, {"worst": 3.0, "best": 1.0, "middle": 2.0})
    metrics = {name: summarize(log) for name, log in runs.items()}
    ((kind, key, order),) = rankings(runs, metrics)
    assert (kind, key) == (RunKind.JOINT, "rms_joint_error_rad")
    assert order == ("best", "middle", "worst")
    path = write_report(tmp_path, runs, model, title="tiny")
    text = path.read_text(encoding="utf-8")
    # Joint runs only: no Cartesian or force plots, and no timing warning (1 µs computes).
    assert {p.name for p in tmp_path.glob("*.png")} == {"joint_error.png", "torques.png"}
    assert '<p class="warning">' not in text
    # The smallest RMS error is the highlighted one.
    best_cell = f'<td class="best">{metrics["best"].rms_joint_error_rad:.4g}</td>'
    assert best_cell in text


def test_bad_arguments_raise_one_line_errors(tmp_path):
    model = load_robot("panda")
    runs = _joint_runs(model, {"a b": 1.0, "a_b": 2.0})
    with pytest.raises(ValueError, match="rename one") as error:
        write_report(tmp_path, runs, model, title="x")
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match="at least one run"):
        write_report(tmp_path, {}, model, title="x")
    one = {"a": runs["a b"]}
    with pytest.raises(ValueError, match="exactly the runs"):
        write_report(tmp_path, one, model, title="x", metrics={"b": summarize(runs["a b"])})
    with pytest.raises(DimensionMismatch):
        write_report(tmp_path, one, load_robot("planar2"), title="x")
    assert not list(tmp_path.iterdir())  # nothing written on bad input
