"""What a tuning study leaves for people: the best gains, ready to run, and a report.

:func:`write_outputs` writes into the study folder:

* ``tuned.toml`` — the study's scenario with the best gains in ``[controller.gains]``: ready
  for ``roboctl run tuned.toml``;
* ``gains.toml`` — just the ``[controller]`` table (name and gains), to paste into another
  scenario;
* ``report.html`` (self-contained, the house report's stylesheet and content policy) with
  ``history.png`` (every trial's objective and the best so far), ``importance.png`` (Optuna's
  PED-ANOVA parameter importances), ``pareto.png`` (two or more objectives: the feasible trials
  and their front) and ``held_out.png`` (the tuned law against its defaults on held-out
  draws), and tables of the best gains, the held-out comparison and every trial.

:func:`summary_lines` gives the lines the CLI prints.
"""

from __future__ import annotations

import html
import logging
import math
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
import tomli_w
from matplotlib.figure import Figure

from roboctl.experiments.metrics import METRIC_LABELS
from roboctl.experiments.plots import FIGURE_WIDTH_IN, PLOT_STYLE, color_of, save_figure
from roboctl.experiments.report import CONTENT_SECURITY_POLICY, STYLESHEET, embedded_png
from roboctl.experiments.tune import (
    JOURNAL_FILE,
    STUDY_NAME,
    HeldOutComparison,
    TrialOutcome,
    TuneResult,
)

_log = logging.getLogger(__name__)


def tuned_scenario_overrides(result: TuneResult) -> dict[str, Any]:
    """The best gains as scenario overrides (``controller.gains.<field>``); empty if none."""
    if result.best is None:
        return {}
    return {f"controller.gains.{k}": v for k, v in result.best.gains.items()}


def write_outputs(
    result: TuneResult, comparison: HeldOutComparison | None, *, report: bool = True
) -> dict[str, Path]:
    """Write the tuned scenario, the gains fragment and (``report``) the report.

    Returns:
        The paths by role: ``scenario``, ``fragment``, and ``report`` plus one per figure.
    """
    folder = result.folder
    files: dict[str, Path] = {}
    if result.best is not None:
        tuned = result.spec.scenario.with_overrides(tuned_scenario_overrides(result))
        files["scenario"] = tuned.save(folder / "tuned.toml")
        controller = tuned.to_dict()["controller"]
        fragment = {"controller": {"name": tuned.law, "gains": controller["gains"]}}
        files["fragment"] = folder / "gains.toml"
        files["fragment"].write_text(tomli_w.dumps(fragment), encoding="utf-8")
    if report:
        files.update(_write_report(result, comparison))
    return files


def summary_lines(result: TuneResult, comparison: HeldOutComparison | None) -> list[str]:
    """What ``roboctl tune`` prints: the best gains and how they compare with the defaults."""
    spec = result.spec
    complete = sum(t.state == "complete" for t in result.trials)
    pruned = sum(t.state == "pruned" for t in result.trials)
    feasible = sum(t.feasible for t in result.trials)
    lines = [
        f"tuned {spec.scenario.law}: {len(result.trials)} trials ({complete} complete, "
        f"{pruned} pruned, {feasible} feasible), {spec.draws} draw(s) each, "
        f"{spec.objective.statistic.value} of {', '.join(spec.objective.metrics)}",
    ]
    if result.best is not None:
        best = result.best
        values = ", ".join(
            f"{m} = {v:.4g}" for m, v in zip(spec.objective.metrics, best.values, strict=True)
        )
        lines.append(f"best: trial {best.position} ({values})")
        for name, value in best.gains.items():
            lines.append(f"  {name} = {_short(value)}")
        if spec.objective.multi:
            lines.append(f"Pareto front: {len(result.pareto)} trials (see the report)")
    if comparison is not None:
        lines.append(f"held-out draws ({len(comparison.draws)}):")
        for metric, d, t in zip(
            spec.objective.metrics, comparison.default_values, comparison.tuned_values, strict=True
        ):
            lines.append(f"  {metric}: defaults {d:.4g} -> tuned {t:.4g}")
        for c, d, t in zip(
            spec.objective.constraints,
            comparison.default_worst,
            comparison.tuned_worst,
            strict=True,
        ):
            ok = "met" if not c.violation(t) else "BROKEN"
            lines.append(f"  {c.text}: defaults {d:.4g}, tuned {t:.4g} (worst draw; {ok})")
    lines.append(f"wrote {result.folder}")
    return lines


# ----------------------------------------------------------------------------- internals


def _write_report(result: TuneResult, comparison: HeldOutComparison | None) -> dict[str, Path]:
    folder = result.folder
    figures: list[tuple[str, Path, str]] = []
    with mpl.rc_context(PLOT_STYLE):
        figures.append(("history", _history(result, folder / "history.png"), _history_caption()))
        importance = _importance(result, folder / "importance.png")
        if importance is not None:
            figures.append(
                (
                    "importance",
                    importance,
                    "How much each gain explains the objective (Optuna's PED-ANOVA over the "
                    "complete trials: which gains set the best 10 % apart).",
                )
            )
        if result.spec.objective.multi:
            figures.append(
                ("pareto", _pareto(result, folder / "pareto.png"),
                 "Feasible trials (dots) and the Pareto front (line): no gain set beats a "
                 "front point on every objective.")
            )  # fmt: skip
        if comparison is not None:
            figures.append(
                ("held_out", _held_out(result, comparison, folder / "held_out.png"),
                 "Defaults against tuned gains on each held-out draw (never seen by the study).")
            )  # fmt: skip
    page = folder / "report.html"
    page.write_text(_html(result, comparison, figures))
    return {"report": page, **{role: path for role, path, _ in figures}}


def _history_caption() -> str:
    return (
        "Each trial's objective (feasible: dots; infeasible: crosses; pruned trials are not "
        "drawn) and the best feasible value so far."
    )


def _figure(height: float = 3.2) -> Figure:
    return Figure(figsize=(FIGURE_WIDTH_IN, height))


def _label(metric: str) -> str:
    return METRIC_LABELS.get(metric, metric)


def _history(result: TuneResult, path: Path) -> Path:
    spec = result.spec
    figure = _figure(2.6 * len(spec.objective.metrics) + 0.6)
    axes = figure.subplots(len(spec.objective.metrics), 1, squeeze=False)[:, 0]
    complete = [t for t in result.trials if t.state == "complete"]
    for i, (ax, metric) in enumerate(zip(axes, spec.objective.metrics, strict=True)):
        ok = [t for t in complete if t.feasible]
        bad = [t for t in complete if not t.feasible]
        ax.plot([t.position for t in ok], [t.values[i] for t in ok], "o", color=color_of(0),
                label="feasible", markersize=4)  # fmt: skip
        if bad:
            ax.plot([t.position for t in bad], [_clip(t.values[i]) for t in bad], "x",
                    color=color_of(3), label="infeasible", markersize=5)  # fmt: skip
        if ok and not spec.objective.multi:
            order = sorted(ok, key=lambda t: t.position)
            best = np.minimum.accumulate([t.values[i] for t in order])
            ax.step([t.position for t in order], best, where="post", color=color_of(2),
                    label="best so far")  # fmt: skip
        ax.set_ylabel(_label(metric))
        if _positive([t.values[i] for t in ok]):
            ax.set_yscale("log")
        ax.legend(loc="upper right")
    axes[-1].set_xlabel("trial [-]")
    figure.tight_layout()
    return save_figure(figure, path)


def _importance(result: TuneResult, path: Path) -> Path | None:
    import optuna
    from optuna.storages.journal import JournalFileBackend

    parameters = result.spec.space.parameters
    complete = [t for t in result.trials if t.state == "complete"]
    if len(parameters) < 2 or len(complete) < 2:
        return None  # one gain explains everything; fewer than two trials explain nothing
    storage = optuna.storages.JournalStorage(JournalFileBackend(str(result.folder / JOURNAL_FILE)))
    study = optuna.load_study(study_name=STUDY_NAME, storage=storage)
    figure = _figure(0.4 * len(parameters) * len(result.spec.objective.metrics) + 1.2)
    ax = figure.subplots()
    labels: list[str] = []
    scores: list[float] = []
    for i, metric in enumerate(result.spec.objective.metrics):
        try:
            with warnings.catch_warnings():
                # Its reminder that low targets are what it explains: they are (we minimise).
                warnings.simplefilter("ignore", UserWarning)
                found = optuna.importance.get_param_importances(
                    study,
                    target=_objective_target(i),
                    evaluator=optuna.importance.PedAnovaImportanceEvaluator(),
                )
        except (ValueError, RuntimeError) as e:  # too few distinct trials
            _log.info("no parameter importances: %s", e)
            return None
        for name, score in found.items():
            labels.append(f"{name} ({metric})" if result.spec.objective.multi else name)
            scores.append(score)
    ax.barh(labels[::-1], scores[::-1], color=color_of(0))
    ax.set_xlabel("importance [-] (PED-ANOVA, normalised to sum 1)")
    figure.tight_layout()
    return save_figure(figure, path)


def _objective_target(i: int) -> Callable[[Any], float]:
    def target(trial: Any) -> float:
        return float(trial.values[i])

    return target


def _pareto(result: TuneResult, path: Path) -> Path:
    metrics = result.spec.objective.metrics
    figure = _figure(4.0)
    ax = figure.subplots()
    feasible = [t for t in result.trials if t.feasible]
    ax.plot([t.values[0] for t in feasible], [t.values[1] for t in feasible], "o",
            color=color_of(7), markersize=4, label="feasible trials")  # fmt: skip
    front = sorted(result.pareto, key=lambda t: t.values)
    ax.plot([t.values[0] for t in front], [t.values[1] for t in front], "o-",
            color=color_of(3), label="Pareto front")  # fmt: skip
    ax.set_xlabel(_label(metrics[0]))
    ax.set_ylabel(_label(metrics[1]))
    ax.legend()
    figure.tight_layout()
    return save_figure(figure, path)


def _held_out(result: TuneResult, comparison: HeldOutComparison, path: Path) -> Path:
    from roboctl.experiments.tune_objective import metric_value

    metrics = result.spec.objective.metrics
    figure = _figure(2.6 * len(metrics) + 0.6)
    axes = figure.subplots(len(metrics), 1, squeeze=False)[:, 0]
    draws = np.arange(len(comparison.draws))
    for ax, metric in zip(axes, metrics, strict=True):
        for k, (name, runs) in enumerate(
            (("defaults", comparison.default_runs), ("tuned", comparison.tuned_runs))
        ):
            values = [_clip(metric_value(r, metric)) for r in runs]
            ax.bar(draws + (k - 0.5) * 0.4, values, width=0.4, color=color_of(k), label=name)
        ax.set_ylabel(_label(metric))
        ax.legend(loc="upper right")
    axes[-1].set_xlabel("held-out draw [-]")
    figure.tight_layout()
    return save_figure(figure, path)


def _html(
    result: TuneResult,
    comparison: HeldOutComparison | None,
    figures: Sequence[tuple[str, Path, str]],
) -> str:
    esc = html.escape
    spec = result.spec
    lines = summary_lines(result, comparison)
    sections = [
        f"<section><h2>Study</h2><p class='note'>{'<br>'.join(esc(x) for x in lines)}</p>"
        f"{_spec_table(result)}</section>"
    ]
    if comparison is not None:
        sections.append(
            f"<section><h2>Held-out draws</h2>{_comparison_table(result, comparison)}</section>"
        )
    for _, path, caption in figures:
        sections.append(
            f"<section><figure><img alt='{esc(path.stem)}' src='data:image/png;base64,"
            f"{embedded_png(path)}'><figcaption>{esc(caption)}</figcaption></figure></section>"
        )
    sections.append(f"<section><h2>Every trial</h2>{_trials_table(result.trials, spec)}</section>")
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{CONTENT_SECURITY_POLICY}">
<title>roboctl tune: {esc(spec.scenario.law)}</title>
<style>{STYLESHEET}</style></head>
<body><main><h1>Tuning {esc(spec.scenario.law)}</h1>
<p class="sub">{esc(", ".join(spec.objective.metrics))}; {len(result.trials)} trials</p>
{"".join(sections)}
<footer>roboctl tune — study folder {esc(str(result.folder))}</footer></main></body></html>
"""


def _spec_table(result: TuneResult) -> str:
    esc = html.escape
    spec = result.spec
    rows = [
        ("sampler", spec.sampler.value),
        ("seed", str(spec.seed)),
        ("statistic over draws", spec.objective.statistic.value),
        ("draws per trial", str(spec.draws)),
        ("constraints (every draw)",
         "; ".join(c.text for c in spec.objective.constraints) or "—"),
        ("perturbations",
         "; ".join(f"{p} {d.to_dict()}" for p, d in spec.perturbations.items()) or "nominal"),
        ("search space", "; ".join(
            f"{p.name} in [{p.low:.4g}, {p.high:.4g}]{' log' if p.log else ''}"
            for p in spec.space.parameters
        )),
    ]  # fmt: skip
    body = "".join(f"<tr><th scope='row'>{esc(k)}</th><td>{esc(v)}</td></tr>" for k, v in rows)
    return f"<div class='table-wrap'><table><tbody>{body}</tbody></table></div>"


def _comparison_table(result: TuneResult, comparison: HeldOutComparison) -> str:
    esc = html.escape
    spec = result.spec
    rows = [
        (f"{m} ({spec.objective.statistic.value})", d, t)
        for m, d, t in zip(
            spec.objective.metrics, comparison.default_values, comparison.tuned_values, strict=True
        )
    ]
    rows += [
        (f"{c.text} (worst draw)", d, t)
        for c, d, t in zip(
            spec.objective.constraints,
            comparison.default_worst,
            comparison.tuned_worst,
            strict=True,
        )
    ]
    body = "".join(
        f"<tr><th scope='row'>{esc(name)}</th><td>{d:.4g}</td><td>{t:.4g}</td></tr>"
        for name, d, t in rows
    )
    return (
        "<div class='table-wrap'><table><thead><tr><th>figure</th><th>defaults</th>"
        f"<th>tuned</th></tr></thead><tbody>{body}</tbody></table></div>"
    )


def _trials_table(trials: Sequence[TrialOutcome], spec: Any) -> str:
    esc = html.escape
    names = [p.name for p in spec.space.parameters]
    head = "".join(f"<th>{esc(n)}</th>" for n in [*names, *spec.objective.metrics])
    rows = []
    for t in trials:
        params = "".join(f"<td>{t.params.get(n, math.nan):.4g}</td>" for n in names)
        values = "".join(f"<td>{v:.4g}</td>" for v in t.values) or "".join(
            "<td>—</td>" for _ in spec.objective.metrics
        )
        status = "feasible" if t.feasible else (t.reason or t.state)
        rows.append(
            f"<tr><th scope='row'>{t.position}</th>{params}{values}<td>{esc(status)}</td></tr>"
        )
    return (
        f"<div class='table-wrap'><table><thead><tr><th>trial</th>{head}<th>status</th></tr>"
        f"</thead><tbody>{''.join(rows)}</tbody></table></div>"
    )


def _short(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    array = np.asarray(value, dtype=float)
    return np.array2string(array, precision=5, separator=", ", max_line_width=90)


def _clip(value: float) -> float:
    return value if math.isfinite(value) else math.nan


def _positive(values: Sequence[float]) -> bool:
    finite = [v for v in values if math.isfinite(v)]
    return bool(finite) and min(finite) > 0 and max(finite) / min(finite) > 20
