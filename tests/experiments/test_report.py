"""write_report: the files it writes, the plots are real PNGs, the page is self-contained."""

from __future__ import annotations

import base64
import json
import struct
from dataclasses import fields
from html.parser import HTMLParser
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from roboctl.errors import DimensionMismatch
from roboctl.experiments.metrics import Metrics, compute_metrics
from roboctl.experiments.report import METRIC_LABELS, ranking, write_report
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
    assert "rms_force_error_n" in stored["hybrid press"]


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


def test_table_ranks_runs_and_escapes_names(comparison_report):
    text = comparison_report.path.read_text(encoding="utf-8")
    page = parse(comparison_report.path)
    assert page.title == "Panda <comparison>"
    assert "Panda &lt;comparison&gt;" in text
    key, order = ranking(comparison_report.metrics)
    # Joint and task runs share no tracking metric: ranked by RMS torque, the common one.
    assert key == "rms_torque_nm"
    values = [comparison_report.metrics[n].rms_torque_nm for n in order]
    assert values == sorted(values)
    positions = [text.index(f"{name} <span class=\"rank\">#{i + 1}</span>")
                 for i, name in enumerate(order)]  # fmt: skip
    assert positions == sorted(positions)
    for field in ("rms_joint_error_rad", "rms_force_error_n", "mechanical_energy_j"):
        label, unit = METRIC_LABELS[field]
        assert f'{label} <span class="unit">[{unit}]</span>' in text


def test_every_metric_has_a_label_in_table_order():
    assert list(METRIC_LABELS) == [f.name for f in fields(Metrics)]


def _tiny_runs(model, names):
    """Short synthetic joint logs, the i-th with a constant error of i mrad."""
    t = np.arange(5) * 1e-3
    home = np.tile(model.home, (5, 1))
    return {
        name: synthetic_log(t, home - 1e-3 * (i + 1), q_ref=home, tau_applied=np.ones((5, 7)))
        for i, name in enumerate(names)
    }


def test_ranking_puts_the_smallest_error_first(tmp_path):
    model = load_robot("panda")
    runs = _tiny_runs(model, ["worst", "middle", "best"][::-1])
    runs = {"worst": runs["worst"], "best": runs["best"], "middle": runs["middle"]}
    metrics = {name: compute_metrics(log) for name, log in runs.items()}
    key, order = ranking(metrics)
    assert key == "rms_joint_error_rad"
    assert order == ["best", "middle", "worst"]
    path = write_report(tmp_path, runs, model, title="tiny")
    text = path.read_text(encoding="utf-8")
    # Joint runs only: no Cartesian or force plots.
    assert {p.name for p in tmp_path.glob("*.png")} == {"joint_error.png", "torques.png"}
    # The smallest RMS error is the highlighted one.
    best_cell = f'<td class="best">{metrics["best"].rms_joint_error_rad:.4g}</td>'
    assert best_cell in text


def test_bad_arguments_raise_one_line_errors(tmp_path):
    model = load_robot("panda")
    runs = _tiny_runs(model, ["a b", "a_b"])
    with pytest.raises(ValueError, match="rename one") as error:
        write_report(tmp_path, runs, model, title="x")
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match="at least one run"):
        write_report(tmp_path, {}, model, title="x")
    one = {"a": runs["a b"]}
    with pytest.raises(ValueError, match="exactly the runs"):
        write_report(tmp_path, one, model, title="x", metrics={"b": compute_metrics(runs["a b"])})
    with pytest.raises(DimensionMismatch):
        write_report(tmp_path, one, load_robot("planar2"), title="x")
    assert not list(tmp_path.iterdir())  # nothing written on bad input
