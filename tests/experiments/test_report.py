"""write_report: the files it writes, the plots are real PNGs, the page is self-contained."""

from __future__ import annotations

import base64
import dataclasses
import hashlib
import html
import json
import re
import struct
from html.parser import HTMLParser
from pathlib import Path

import imageio
import matplotlib.colors
import matplotlib.image
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from roboctl.errors import DimensionMismatch
from roboctl.experiments import plots
from roboctl.experiments.metrics import METRIC_LABELS, RunKind, run_kind, summarize, tool_tracking
from roboctl.experiments.report import (
    SETTLING_NOTE,
    compute_time_warnings,
    rankings,
    write_report,
)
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
        assert f'<th scope="row">{row_header(METRIC_LABELS[field])}</th>' in text


def row_header(label):
    """A metric's row header as the page writes it: the unit on a line of its own."""
    name, unit = re.fullmatch(r"(.*?)\s*(\[[^\]]*\])", label).groups()
    return f'{html.escape(name)}<span class="unit">{html.escape(unit)}</span>'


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
    """The highlighted values of the row ``label`` in every table that has it."""
    rows = re.findall(rf'<th scope="row">{re.escape(row_header(label))}</th>(.*?)</tr>', text)
    assert rows, label
    return [float(v) for row in rows for v in re.findall(r'<td class="best">([^<]*)</td>', row)]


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


def test_a_name_that_already_says_its_trial_says_it_once_and_wraps_at_underscores(tmp_path):
    model = load_robot("panda")
    runs = {
        **_joint_runs(model, {"ilc (trial 5) (joint)": 0.5}, trial=5),
        **_joint_runs(model, {"computed_torque (joint)": 1.0}),
    }
    text = write_report(tmp_path, runs, model, title="labels").read_text(encoding="utf-8")
    assert "(trial 5) (trial 5)" not in text
    assert "(trial 5) (joint) (trial 5)" not in text
    assert "<li>ilc (trial 5) (joint): " in text
    assert 'computed_<wbr>torque (joint) <span class="rank">#2</span>' in text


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
    # ...and a highlighted row of the table, the first, saying which run and by how much.
    assert text.count('<tr class="warning-row">') == 1
    row = re.search(r'<tr class="warning-row">(.*?)</tr>', text).group(1)
    header = re.search(r'<thead><tr><th scope="col">metric</th>(.*?)</tr></thead>', text)
    order = re.findall(r'</span>([^<]+) <span class="rank">', header.group(1))
    cells = re.findall(r"<td[^>]*>([^<]*)</td>", row)
    assert dict(zip(order, cells, strict=True)) == {
        "slow": "⚠ 2000 µs &gt; 1000 µs",
        "fast": "within",
    }
    assert text.index('<tr class="warning-row">') < text.index(row_header("RMS joint error [rad]"))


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
    assert "warning-row" not in text.split("</style>")[1]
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


# --- report fixes: one table per kind, plots that show what the metrics measure --------------


def test_each_metrics_table_holds_one_kind_of_run(tmp_path):
    model = load_robot("panda")
    runs = {
        **_joint_runs(model, {"joint a": 1.0, "joint b": 2.0}),
        "free a": _task_run(model, 3.0),
        "contact a": _task_run(model, 0.5, force_error_n=1.0),
        "free b": _task_run(model, 4.0),
        "contact b": _task_run(model, 0.0, force_error_n=2.0),
    }
    kinds = {name: run_kind(log) for name, log in runs.items()}
    text = write_report(tmp_path, runs, model, title="kinds").read_text(encoding="utf-8")
    headers = re.findall(r'<thead><tr><th scope="col">metric</th>(.*?)</tr></thead>', text)
    tables = [re.findall(r'</span>([^<]+) <span class="rank">', h) for h in headers]
    # A joint run never shares a table with a task run, nor a contact run with a free one.
    assert [{kinds[n] for n in names} for names in tables] == [
        {RunKind.JOINT},
        {RunKind.FREE_SPACE},
        {RunKind.CONTACT},
    ]
    assert sorted(n for names in tables for n in names) == sorted(runs)
    bodies = re.findall(r"</thead>\s*<tbody>(.*?)</tbody>", text, flags=re.S)
    joint_body, free_body, contact_body = bodies[:3]
    assert "tool position error" not in joint_body  # no empty rows of another kind's metrics
    assert "joint error" not in free_body
    assert "normal-force error" in contact_body
    assert "normal-force error" not in free_body


def test_a_settling_time_of_zero_is_explained_not_bare(tmp_path):
    model = load_robot("panda")
    # The reference ramps over 0.4 s and holds for 0.5 s; the arm follows it exactly, so it is
    # inside the ±2 % band the moment the reference stops: settling time 0 by definition.
    t = np.arange(10) * 0.1
    ramp = np.minimum(t / 0.4, 1.0)[:, None] * np.full(7, 0.3) + model.home
    log = synthetic_log(t, ramp, q_ref=ramp, tau_applied=np.ones((10, 7)))
    assert summarize(log, model).settling_time_s == 0.0
    text = write_report(tmp_path, {"exact": log}, model, title="s").read_text(encoding="utf-8")
    label = "settling time after the reference stops (±2 % of the step) [s]"
    row = re.search(rf'<th scope="row">{re.escape(row_header(label))}</th>(.*?)</tr>', text)
    assert row is not None
    assert row.group(1) == "<td>0 (in band on arrival)</td>"
    assert html.escape(SETTLING_NOTE) in text  # the definition is on the page


def _contact_log(model, *, position_offset_m, normal, wrench_ref, wrench):
    """A synthetic contact run at home: reference offset from the tool, normal, target, force."""
    t = np.arange(5) * 1e-3
    home = model.frame_pose(model.home)
    return synthetic_log(
        t,
        np.tile(model.home, (5, 1)),
        q_ref=np.tile(model.home, (5, 1)),
        task_position_ref=np.tile(home.translation + np.asarray(position_offset_m), (5, 1)),
        task_rotation_ref=np.tile(home.rotation.ravel(), (5, 1)),
        task_normal=np.tile(normal, (5, 1)),
        task_wrench_ref=np.tile([*wrench_ref, 0.0, 0.0, 0.0], (5, 1)),
        wrench=np.tile([*wrench, 0.0, 0.0, 0.0], (5, 1)),
    )


def test_tool_error_plot_shows_the_error_along_the_surface_as_the_metric_does():
    model = load_robot("panda")
    # 1 mm off along the surface (x), 5 mm into it (along the normal z, force-controlled): the
    # metric counts 1 mm; the 3-D norm would be √26 ≈ 5.1 mm.
    log = _contact_log(
        model, position_offset_m=[1e-3, 0.0, 5e-3], normal=[0.0, 0.0, 1.0],
        wrench_ref=[0.0, 0.0, 10.0], wrench=[0.0, 0.0, 10.0],
    )  # fmt: skip
    metric = summarize(log, model).rms_tool_position_error_mm
    assert metric == pytest.approx(1.0, abs=1e-6)  # FK round-off [mm]
    figure = plots.cartesian_error_figure({"press": (log, tool_tracking(log, model))}, colors=["k"])
    (line,) = figure.axes[0].lines
    np.testing.assert_allclose(line.get_ydata(), metric, atol=1e-6)
    assert "along the surface" in figure.axes[0].get_ylabel()


def test_force_plot_draws_the_normal_force_and_its_target():
    model = load_robot("panda")
    # A tilted table, normal (0, 0.6, 0.8); the reference wrench asks for 10 N along it plus a
    # 3 N push along x (in the surface plane); the tool feels 12 N along the normal.
    normal = np.array([0.0, 0.6, 0.8])
    log = _contact_log(
        model, position_offset_m=[0.0, 0.0, 0.0], normal=normal,
        wrench_ref=[3.0, 6.0, 8.0], wrench=list(12.0 * normal),
    )  # fmt: skip
    figure = plots.force_figure({"press": log}, colors=["k"])
    top = figure.axes[0]
    solid = [ln for ln in top.lines if ln.get_linestyle() == "-"]
    dashed = [ln for ln in top.lines if ln.get_linestyle() == "--"]
    assert len(solid) == len(dashed) == 1
    np.testing.assert_allclose(solid[0].get_ydata(), 12.0, rtol=1e-12)  # f·n
    np.testing.assert_allclose(dashed[0].get_ydata(), 10.0, rtol=1e-12)  # task_wrench_ref·n
    # The metric compares the same two series: 12 − 10 = 2 N.
    assert summarize(log, model).rms_force_error_n == pytest.approx(2.0, rel=1e-12)
    np.testing.assert_allclose(figure.axes[1].lines[0].get_ydata(), 0.0, atol=1e-12)


def _torque_runs(model, peak_nm):
    t = np.arange(20) / 20  # one full period: the torque spans ±peak_nm
    tau = peak_nm * np.sin(2 * np.pi * t)[:, None] * np.ones(7)
    return {"a": synthetic_log(t, np.tile(model.home, (20, 1)), tau_applied=tau)}


def test_torque_plot_is_scaled_to_the_data_and_names_limits_off_scale():
    model = load_robot("panda")
    limits = model.limits.torque_max  # 87 / 12 N·m, far above 1 N·m of data
    figure = plots.torque_figure(_torque_runs(model, 1.0), colors=["k"], torque_max=limits)
    for joint, ax in enumerate(figure.axes[:7]):
        low, high = ax.get_ylim()
        # The data span ±1 N·m; the axis adds a margin of 8 % of the range: ±1.16 N·m.
        assert low == pytest.approx(-1.16, rel=1e-9), joint
        assert high == pytest.approx(1.16, rel=1e-9), joint
        texts = [t.get_text() for t in ax.texts]
        assert texts == [f"limit ±{limits[joint]:.4g} N·m, off scale"]


def test_torque_limits_within_the_data_are_drawn():
    model = load_robot("panda")
    limits = model.limits.torque_max
    figure = plots.torque_figure(_torque_runs(model, 100.0), colors=["k"], torque_max=limits)
    for joint, ax in enumerate(figure.axes[:7]):
        dotted = sorted(ln.get_ydata()[0] for ln in ax.lines if ln.get_linestyle() == ":")
        assert dotted == pytest.approx([-limits[joint], limits[joint]], rel=1e-12)
        assert not ax.texts


def test_fifteen_runs_get_distinct_colours_and_a_legend_inside_the_image():
    colors = [plots.color_of(i) for i in range(15)]
    rgb = np.array([matplotlib.colors.to_rgb(c) for c in colors])
    distance = np.linalg.norm(rgb[:, None] - rgb[None], axis=-1)
    np.fill_diagonal(distance, np.inf)
    # 0.1 of the RGB cube's unit edge: two lines side by side are told apart (the closest
    # pair of the palette is 0.17 apart).
    assert distance.min() > 0.1
    model = load_robot("panda")
    t = np.arange(5) * 1e-3
    runs = {
        f"computed_torque (trial 10) (joint) {i}": synthetic_log(
            t, np.tile(model.home, (5, 1)), tau_applied=np.ones((5, 7))
        )
        for i in range(15)
    }
    figure = plots.torque_figure(runs, colors=colors)
    FigureCanvasAgg(figure).draw()
    (legend,) = figure.legends
    box, page = legend.get_window_extent(), figure.bbox
    assert len(legend.get_texts()) == 15
    assert box.x0 >= page.x0, (box, page)
    assert box.x1 <= page.x1, (box, page)
    assert box.y0 >= page.y0, (box, page)
    axes_bottom = min(ax.get_window_extent().y0 for ax in figure.axes if ax.get_visible())
    assert box.y1 <= axes_bottom  # below the axes, overlapping none


# --- videos ---------------------------------------------------------------------------------

#: Frame rate [frames/s] and size [px] of the test videos (small: they only need to decode).
VIDEO_FPS = 10
VIDEO_SIZE = (128, 96)


def write_mp4(path: Path, duration_s: float, fps: int = VIDEO_FPS) -> Path:
    """An H.264 MP4 of ``duration_s`` [s] at ``fps``: a bar that sweeps across the frame."""
    width, height = VIDEO_SIZE
    count = round(duration_s * fps)
    writer = imageio.get_writer(
        path, fps=fps, codec="libx264", pixelformat="yuv420p", macro_block_size=16
    )
    try:
        for k in range(count):
            frame = np.full((height, width, 3), 30, dtype=np.uint8)
            frame[:, : 1 + k * width // count] = (200, 120, 40)
            writer.append_data(frame)
    finally:
        writer.close()
    return path


def run_videos(runs, metrics, folder: Path, duration_s=None) -> dict[str, Path]:
    """One MP4 per run, as long as the run (or ``duration_s`` [s])."""
    folder.mkdir(parents=True, exist_ok=True)
    return {
        name: write_mp4(folder / f"render-{i}.mp4", duration_s or metrics[name].duration_s)
        for i, name in enumerate(runs)
    }


def test_videos_are_copied_beside_the_page_and_embedded(tmp_path):
    model = load_robot("panda")
    runs = _joint_runs(model, {"a": 1.0, "b": 2.0}, control_period=1e-3)
    metrics = {name: summarize(log, model) for name, log in runs.items()}
    videos = run_videos(runs, metrics, tmp_path / "renders", duration_s=0.5)  # 5 ticks: too short
    out = tmp_path / "report"
    page = write_report(out, runs, model, title="v", metrics=metrics, videos=videos)
    parsed = parse(page)
    tags = [attrs for tag, attrs in parsed.tags if tag == "video"]
    assert len(tags) == 2
    for attrs in tags:
        assert {"controls", "muted", "playsinline", "data-sync"} <= set(attrs)
        assert attrs["preload"] == "auto"
        assert attrs["src"].startswith("videos/")
        assert (out / attrs["src"]).is_file()
    copied = {(out / a["src"]).read_bytes() for a in tags}
    assert copied == {p.read_bytes() for p in videos.values()}
    text = page.read_text(encoding="utf-8")
    # One synchronising script, allowed by its hash alone; media only from beside the page.
    scripts = re.findall(r"<script>(.*?)</script>", text, flags=re.S)
    assert len(scripts) == 1
    digest = base64.b64encode(hashlib.sha256(scripts[0].encode()).digest()).decode()
    policy = next(a["content"] for t, a in parsed.tags if a.get("http-equiv"))
    assert f"script-src 'sha256-{digest}'" in policy
    assert "media-src 'self'" in policy
    assert "unsafe-inline" not in policy.split("script-src")[1]
    for control in ('id="sync-play"', 'id="sync-seek"', 'id="sync-time"'):
        assert control in text


def test_a_single_video_needs_no_script_and_bad_videos_are_refused(tmp_path):
    model = load_robot("panda")
    runs = _joint_runs(model, {"a": 1.0, "b": 2.0})
    clip = write_mp4(tmp_path / "a.mp4", 0.5)
    page = write_report(tmp_path / "one", runs, model, title="v", videos={"a": clip})
    text = page.read_text(encoding="utf-8")
    assert text.count("<video ") == 1
    assert "<script" not in text
    assert "data-sync" not in text
    with pytest.raises(ValueError, match="not in the report") as error:
        write_report(tmp_path / "bad", runs, model, title="v", videos={"c": clip})
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match="not found"):
        write_report(tmp_path / "bad", runs, model, title="v", videos={"a": tmp_path / "no.mp4"})
    assert not (tmp_path / "bad").exists()  # nothing written on bad input
