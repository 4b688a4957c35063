"""MkDocs hook: run every example of the documentation while the site is built.

Nothing the documentation shows is stored: it is produced from a real run at build time, and
an example that no longer runs fails the build.

* **Law examples** (``docs/examples/*.py``): each module's ``run()`` returns labelled run
  logs; the hook draws the figure its ``PLOTS`` name (matplotlib, Agg canvas) into
  ``assets/plots/<name>.png`` of the built site, and replaces ``<!-- results: name -->`` on a
  page with a table of the runs' headline metrics. Pages include the example's source with
  ``--8<-- "docs/examples/<name>.py"`` (pymdownx.snippets), so the code shown is the code run.
* **Python blocks** of a page run in order, in one namespace per page, in a fresh temporary
  working folder; what a block prints is shown below it as an output block.
* **TOML blocks** are scenarios: each must validate (``Scenario.from_dict``). A block whose
  first line is ``# file: NAME.toml`` is also written to the page's working folder.
* **Console blocks**: each ``$ roboctl ...`` line runs the command line in-process in that
  folder, and the block shows the real output under the command.
* **Bash blocks** (installation) are never run.

The functions that find and classify blocks need no MkDocs, so the test suite uses them too
(``tests/docs``).
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import logging
import math
import os
import re
import shlex
import tempfile
import textwrap
import traceback
from collections.abc import Callable, Mapping
from pathlib import Path
from types import ModuleType
from typing import Any, NamedTuple

log = logging.getLogger("mkdocs.hooks.roboctl_docs")

DOCS = Path(__file__).resolve().parents[1]
EXAMPLES = DOCS / "examples"
#: Where the generated figures land in the built site (relative to the site root).
PLOT_DIR = "assets/plots"
#: Fence languages a page may use, and what the build does with each.
LANGUAGES = {
    "python": "run",
    "toml": "validate as a scenario",
    "console": "run each `$ roboctl` line, show its output",
    "bash": "never run (installation commands)",
    "text": "shown as is (formulas, diagrams, output)",
}
RESULTS_MARKER = re.compile(r"<!--\s*results:\s*([a-z0-9_]+)\s*-->")
SNIPPET = re.compile(r'^--8<--\s+"([^"]+)"\s*$')
_FENCE = re.compile(
    r"^(?P<indent>[ ]*)```(?P<info>[^\n`]*)\n(?P<body>.*?)^(?P=indent)```[ ]*$",
    re.MULTILINE | re.DOTALL,
)


class CodeBlock(NamedTuple):
    """A fenced code block of a Markdown page.

    Attributes:
        language: The fence's language (first word of its info string).
        body: The block's text, indentation removed.
        indent: Indentation of the fence (blocks inside admonitions are indented).
        start: Offset of the opening fence in the page.
        end: Offset just past the closing fence.
        line: Line number [-] of the opening fence, 1-based.
    """

    language: str
    body: str
    indent: str
    start: int
    end: int
    line: int


def code_blocks(markdown: str) -> list[CodeBlock]:
    """Every fenced code block of ``markdown``, in page order."""
    blocks = []
    for match in _FENCE.finditer(markdown):
        indent = match.group("indent")
        info = match.group("info").strip()
        body = textwrap.dedent(match.group("body"))
        blocks.append(
            CodeBlock(
                language=info.split()[0] if info else "",
                body=body,
                indent=indent,
                start=match.start(),
                end=match.end(),
                line=markdown.count("\n", 0, match.start()) + 1,
            )
        )
    return blocks


def snippet_path(block: CodeBlock) -> str | None:
    """The file a block includes with ``--8<--``, if it is such an include."""
    lines = [line for line in block.body.splitlines() if line.strip()]
    if len(lines) == 1 and (match := SNIPPET.match(lines[0].strip())):
        return match.group(1)
    return None


def console_commands(block: CodeBlock) -> list[str]:
    """The ``$ roboctl ...`` command lines of a console block (without the prompt)."""
    return [
        line[2:].strip()
        for line in block.body.splitlines()
        if line.startswith("$ ") and line[2:].strip()
    ]


def example_names() -> list[str]:
    """Names of the law examples (``docs/examples/<name>.py``)."""
    return sorted(p.stem for p in EXAMPLES.glob("*.py") if not p.stem.startswith("_"))


def load_example(name: str) -> ModuleType:
    """Import ``docs/examples/<name>.py`` as a fresh module."""
    path = EXAMPLES / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"roboctl_docs_example_{name}", path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import the docs example {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# ------------------------------------------------------------------------- figures


def _norm_mrad(log: Any) -> Any:
    import numpy as np

    return 1e3 * np.linalg.norm(log.joint_error, axis=1)


def _panel_joint_error(axes: Any, runs: Mapping[str, Any], module: ModuleType) -> None:
    for label, run in runs.items():
        axes.plot(run.t, _norm_mrad(run), label=label)
    axes.set(xlabel="t [s]", ylabel="‖q_ref − q‖ [mrad]", title="joint tracking error")


def _panel_torque(axes: Any, runs: Mapping[str, Any], module: ModuleType) -> None:
    joint = int(getattr(module, "TORQUE_JOINT", 1))
    for label, run in runs.items():
        axes.plot(run.t, run.tau[:, joint], label=label)
    axes.set(xlabel="t [s]", ylabel=f"τ{joint + 1} [N·m]", title=f"torque of joint {joint + 1}")
    if (window := getattr(module, "TORQUE_WINDOW", None)) is not None:
        axes.set_xlim(*window)
        axes.set_title(f"torque of joint {joint + 1}, {window[0]:g}–{window[1]:g} s")


def _tool_error_mm(run: Any, module: ModuleType) -> Any:
    import numpy as np

    from roboctl.experiments.metrics import tool_tracking
    from roboctl.models import load_robot

    tracking = tool_tracking(run, load_robot(getattr(module, "ROBOT", "panda")))
    error = tracking.position_error_m
    if _in_contact(module):  # the reference aims below the table: keep the in-plane part
        error = error[:, :2]
    return 1e3 * np.linalg.norm(error, axis=1)


def _in_contact(module: ModuleType) -> bool:
    return "force" in getattr(module, "PLOTS", ())


def _panel_cartesian_error(axes: Any, runs: Mapping[str, Any], module: ModuleType) -> None:
    for label, run in runs.items():
        axes.plot(run.t, _tool_error_mm(run, module), label=label)
    plane = " along the table" if _in_contact(module) else ""
    axes.set(xlabel="t [s]", ylabel="‖p_ref − p‖ [mm]", title=f"tool position error{plane}")


def _panel_force(axes: Any, runs: Mapping[str, Any], module: ModuleType) -> None:
    for label, run in runs.items():
        axes.plot(run.t, run.wrench[:, 2], label=label)
    target = getattr(module, "TARGET_FORCE_N", None)
    if target is not None:
        axes.axhline(target, color="0.4", linestyle="--", linewidth=0.8, label="target")
    axes.set(xlabel="t [s]", ylabel="f_z [N]", title="normal contact force on the tool")


def _panel_trials(axes: Any, runs: Mapping[str, Any], module: ModuleType) -> None:
    import numpy as np

    rms = [1e3 * float(np.sqrt(np.mean(run.joint_error**2))) for run in runs.values()]
    axes.semilogy(range(1, len(rms) + 1), rms, marker="o")
    axes.set(xlabel="trial", ylabel="RMS joint error [mrad]", title="error trial after trial")


def _panel_payload(axes: Any, runs: Mapping[str, Any], module: ModuleType) -> None:
    for label, run in runs.items():
        if "parameter_estimate" in run.extras:
            axes.plot(run.t, run.extras["parameter_estimate"][:, 0], label=label)
    truth = getattr(module, "PAYLOAD_KG", None)
    if truth is not None:
        axes.axhline(truth, color="0.4", linestyle="--", linewidth=0.8, label="true payload")
    axes.set(xlabel="t [s]", ylabel="m̂ [kg]", title="estimated payload mass")


PANELS: dict[str, Callable[[Any, Mapping[str, Any], ModuleType], None]] = {
    "joint_error": _panel_joint_error,
    "torque": _panel_torque,
    "cartesian_error": _panel_cartesian_error,
    "force": _panel_force,
    "trials": _panel_trials,
    "payload": _panel_payload,
}


def figure_png(runs: Mapping[str, Any], module: ModuleType) -> bytes:
    """The example's figure: one panel per entry of its ``PLOTS``, as PNG bytes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    kinds = tuple(getattr(module, "PLOTS", ("joint_error",)))
    unknown = [kind for kind in kinds if kind not in PANELS]
    if unknown:
        raise ValueError(f"unknown PLOTS {unknown} in {module.__file__}; known: {list(PANELS)}")
    figure = Figure(figsize=(4.2 * len(kinds), 3.0), layout="constrained")
    FigureCanvasAgg(figure)
    for i, kind in enumerate(kinds):
        axes = figure.add_subplot(1, len(kinds), i + 1)
        axes.grid(True, alpha=0.3)
        PANELS[kind](axes, runs, module)
        if len(runs) > 1 and kind != "trials":
            axes.legend(fontsize=7, frameon=False)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100)
    return buffer.getvalue()


def results_table(runs: Mapping[str, Any], module: ModuleType) -> str:
    """Markdown table of each run's headline metrics (all on the true state)."""
    import numpy as np

    from roboctl.experiments.metrics import summarize

    kinds = set(getattr(module, "PLOTS", ("joint_error",)))
    task = "cartesian_error" in kinds or "force" in kinds
    where = " along the table" if _in_contact(module) else ""
    header = ["run", f"RMS tool error{where} [mm]" if task else "RMS joint error [mrad]"]
    header += [f"max tool error{where} [mm]" if task else "max joint error [mrad]"]
    header += ["max abs(τ) [N·m]", "compute p50 [µs]"]
    rows = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for label, run in runs.items():
        summary = summarize(run)
        if task:
            error = _tool_error_mm(run, module)
            values = [float(np.sqrt(np.mean(error**2))), float(error.max())]
        else:
            values = [1e3 * summary.rms_joint_error_rad, 1e3 * summary.max_joint_error_rad]
        values += [summary.max_abs_torque_nm, summary.compute_time_us_p50]
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"the run {label!r} of {module.__file__} has non-finite metrics")
        rows.append("| " + " | ".join([label, *(f"{v:.3g}" for v in values)]) + " |")
    return "\n".join(rows)


def run_example(name: str) -> tuple[bytes, str]:
    """Run one law example; return its figure (PNG) and its results table (Markdown)."""
    module = load_example(name)
    runs = module.run()
    if not runs:
        raise ValueError(f"docs/examples/{name}.py: run() returned no runs")
    return figure_png(runs, module), results_table(runs, module)


# ------------------------------------------------------------------ API reference

SOURCE = DOCS.parent / "src" / "roboctl"
#: API pages (``api/<page>.md``): title, and the subpackages (or top-level modules) they cover.
API_PAGES: dict[str, tuple[str, tuple[str, ...]]] = {
    "core": ("Core types, errors and the CLI", ("types", "capability", "errors", "cli")),
    "models": ("Models", ("models",)),
    "plants": ("Plants", ("plants",)),
    "trajectories": ("Trajectories", ("trajectories",)),
    "controllers": ("Controllers", ("controllers",)),
    "estimators": ("Estimators", ("estimators",)),
    "runtime": ("Runtime", ("runtime",)),
    "experiments": ("Experiments", ("experiments",)),
    "logs": ("Log formats (MCAP, rosbag2, CSV)", ("logs",)),
    "rendering": ("Rendering (video, viewer)", ("rendering",)),
    "learning": ("Learning (optional `rl` extra)", ("learning",)),
    "batch": ("Batched simulation", ("batch",)),
}
API_INTRO = """# API reference

Generated from the docstrings of the source tree at build time: every public module of
`roboctl` appears on one of the pages below, so a new module is documented the day it lands.
Conventions used throughout: SI units in brackets (`[rad]`, `[N·m]`, `[N/m]`, `[-]` for
dimensionless), arrays with their shapes (`(n,)` per joint, `(6,)` a wrench or twist, linear
part first), and frames in names and docstrings: "world" means world-aligned axes at the tool
origin unless a docstring says otherwise.

| page | covers |
| --- | --- |
"""


def public_modules() -> list[str]:
    """Dotted names of roboctl's public modules, from the source tree (nothing imported)."""
    names = []
    for path in sorted(SOURCE.rglob("*.py")):
        parts = path.relative_to(SOURCE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if any(part.startswith("_") for part in parts):
            continue
        names.append(".".join(parts))
    return names


def api_modules(page: str) -> list[str]:
    """The modules documented on ``api/<page>.md``, in source-tree order."""
    roots = API_PAGES[page][1]
    return [
        name for name in public_modules() if name.count(".") >= 1 and name.split(".")[1] in roots
    ]


def api_page(page: str) -> str:
    """Markdown of one API page: a mkdocstrings block per module (packages: docstring only,
    their members are documented where they are defined)."""
    title = API_PAGES[page][0]
    lines = [f"# {title}", ""]
    for name in api_modules(page):
        is_package = (SOURCE.parent / Path(*name.split(".")) / "__init__.py").is_file()
        lines += [f"::: {name}", "    options:", "      heading_level: 2"]
        if is_package:
            lines += ["      members: false"]
        lines.append("")
    return "\n".join(lines)


def api_index() -> str:
    """Markdown of the API reference's overview page."""
    rows = [
        f"| [{title}]({page}.md) | " + ", ".join(f"`roboctl.{root}`" for root in roots) + " |"
        for page, (title, roots) in API_PAGES.items()
    ]
    return API_INTRO + "\n".join(rows) + "\n"


# ------------------------------------------------------------------------ page code


def run_python(body: str, namespace: dict[str, Any], where: str) -> str:
    """Execute one Python block in ``namespace``; return what it printed."""
    output = io.StringIO()
    with contextlib.redirect_stdout(output):
        exec(compile(body, where, "exec"), namespace)
    return output.getvalue()


def check_scenario(body: str, workdir: Path) -> None:
    """Validate a TOML block as a scenario; write it out if it names a file."""
    import tomllib

    from roboctl.experiments.scenario import Scenario

    Scenario.from_dict(tomllib.loads(body))
    first = body.splitlines()[0] if body.strip() else ""
    if match := re.match(r"#\s*file:\s*(\S+)", first):
        (workdir / match.group(1)).write_text(body)


def run_console(command: str) -> str:
    """Run one ``roboctl ...`` command line in-process; return its output (ValueError if it
    fails)."""
    from roboctl.cli import main

    words = shlex.split(command)
    if not words or words[0] != "roboctl":
        raise ValueError(f"console blocks may only run roboctl commands, got {command!r}")
    output = io.StringIO()
    with contextlib.redirect_stdout(output), contextlib.redirect_stderr(output):
        status = main(words[1:])
    if status != 0:
        raise ValueError(f"`{command}` exited with {status}: {output.getvalue().strip()}")
    return output.getvalue()


def _fence(language: str, body: str, indent: str) -> str:
    text = f"```{language}\n{body.rstrip()}\n```"
    return textwrap.indent(text, indent) if indent else text


def execute_page(markdown: str, source: str, workdir: Path) -> str:
    """Run the page's code blocks (see the module docstring); return the page with outputs.

    Raises:
        RuntimeError: Naming the page and line of the first block that failed.
    """
    namespace: dict[str, Any] = {"__name__": "__docs__"}
    pieces, cursor = [], 0
    for block in code_blocks(markdown):
        where = f"{source}:{block.line}"
        replacement = markdown[block.start : block.end]
        try:
            if block.language == "python" and snippet_path(block) is None:
                printed = run_python(block.body, namespace, where)
                if printed.strip():
                    replacement += "\n\n" + _fence("text", printed, block.indent)
            elif block.language == "toml":
                check_scenario(block.body, workdir)
            elif block.language == "console":
                shown = []
                for command in console_commands(block):
                    shown += [f"$ {command}", run_console(command).rstrip()]
                replacement = _fence("console", "\n".join(shown), block.indent)
        except Exception as e:
            details = traceback.format_exception_only(type(e), e)[-1].strip()
            raise RuntimeError(f"{where}: a {block.language} block failed: {details}") from e
        pieces += [markdown[cursor : block.start], replacement]
        cursor = block.end
    pieces.append(markdown[cursor:])
    return "".join(pieces)


# ------------------------------------------------------------------- MkDocs events

_RESULTS: dict[str, str] = {}
_SPHINX_ROLE = re.compile(r":(?:class|meth|func|attr|data|mod|exc|obj):<code>~?([^<]+)</code>")


def on_files(files: Any, config: Any) -> Any:
    """Run every law example; add its figure to the site as a generated file."""
    from mkdocs.exceptions import PluginError
    from mkdocs.structure.files import File

    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    files.append(File.generated(config, "api/index.md", content=api_index()))
    for page in API_PAGES:
        files.append(File.generated(config, f"api/{page}.md", content=api_page(page)))
    for name in example_names():
        try:
            png, table = run_example(name)
        except Exception as e:
            raise PluginError(f"docs/examples/{name}.py failed: {e!r}") from e
        _RESULTS[name] = table
        files.append(File.generated(config, f"{PLOT_DIR}/{name}.png", content=png))
        log.info("ran docs/examples/%s.py", name)
    return files


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Insert results tables and run the page's code blocks."""
    from mkdocs.exceptions import PluginError

    def table(match: re.Match[str]) -> str:
        name = match.group(1)
        if name not in _RESULTS:
            raise PluginError(f"{page.file.src_uri}: no example docs/examples/{name}.py")
        return _RESULTS[name]

    markdown = RESULTS_MARKER.sub(table, markdown)
    previous = Path.cwd()
    with tempfile.TemporaryDirectory(prefix="roboctl-docs-") as workdir:
        os.chdir(workdir)
        try:
            return execute_page(markdown, f"docs/{page.file.src_uri}", Path(workdir))
        except RuntimeError as e:
            raise PluginError(str(e)) from e
        finally:
            os.chdir(previous)


def on_page_content(html: str, page: Any, config: Any, files: Any) -> str:
    """Render the Sphinx roles of the docstrings (``:class:`X```) as plain code."""
    return _SPHINX_ROLE.sub(lambda m: f"<code>{m.group(1).split('.')[-1]}</code>", html)
