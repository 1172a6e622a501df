"""Tables, gate rows, summary and figures, rebuilt from saved cells alone.

A loop over the experiment registry: each record that has cells in this run
contributes its table, its figures and its gate rows; all read the cell
records and nothing else.
"""

from __future__ import annotations

from pathlib import Path

from benchmarks.cost import spent_seconds
from benchmarks.experiments import EXPERIMENTS
from benchmarks.experiments.base import EVAL_SEED_BASE
from benchmarks.leaderboard import leaderboard_markdown, plugin_sections
from benchmarks.math_noise import noise_line
from benchmarks.narrative import Finding, report_markdown
from benchmarks.provenance import provenance_spans, spans_sentence
from benchmarks.results import Results, fmt, fmt_p, plural
from benchmarks.stats import CONTROL_MARGIN, MIN_GATE_UNITS
from benchmarks.summary import SummaryError, read_summary, records_from_summary, summary_record  # noqa: F401 (public here too)
from policies.io import atomic_path, write_json_atomic, write_text_atomic

GATE_HEADER = [
    "# Acceptance gate",
    "",
    "A claim passes only if it beats its strongest baseline with a paired bootstrap 95% CI excluding zero",
    f"over independent arms (at least {MIN_GATE_UNITS}), and its pre-registered control holds.",
    "",
    "The controls are our pre-registration, fixed before any run (the paper reports a depth-1 control gap",
    f"but states no margin): the cross row's depth-1 gap must lie within ±{CONTROL_MARGIN}, "
    "and the coding row's V2 must",
    "clear the cross reactive floor with a CI excluding zero. Each control's own paired bootstrap CI is shown",
    "beside its value (the verdict reads the value, as pre-registered): a CI wider than the margin means the",
    "control cannot tell a gap of that size from noise.",
    "",
    "| claim | claim mean | strongest baseline | baseline mean | gap [95% CI] | exact sign-flip p | control | "
    "control value [95% CI] | result |",
    "|---|---|---|---|---|---|---|---|---|",
]


BROKEN_INSTALL = (
    "A FAIL here is a verdict on the data, not an error. A broken install looks different: it stops before any "
    "table with an import or model-loading error, or every agent scores 0 at every depth. Here the first claim "
    "({claim}) scores {mean:.3f}, against its baseline's {base:.3f}."
)


def budget_line(records: list[dict]) -> str:
    """What the run trained with, read off its cells (a run may mix configurations only on purpose).

    Each experiment says what its cells' ``budget`` counts (``Experiment.budget_unit``); sweeps
    (the budget and composition records) list theirs in their own tables.
    """
    cells = [r["cell"] for r in records]
    epochs = sorted({c["config"]["n_epochs"] for c in cells})
    floors = sorted({c["config"].get("min_gradient_steps", 0) for c in cells})
    episodes = sorted({c["n_episodes"] for c in cells})
    regimes = sorted({c.get("regime", "near_home") for c in cells})
    units: dict[str, set] = {}
    for c in cells:
        unit = EXPERIMENTS[c["experiment"]].budget_unit if c["experiment"] in EXPERIMENTS else None
        if unit is not None:
            units.setdefault(unit, set()).add(c["budget"])
    budgets = (
        "; ".join(f"{', '.join(map(str, sorted(v)))} {unit}" for unit, v in units.items()) or "budget-sweep rollouts"
    )
    return (
        f"Training budget: {', '.join(map(str, epochs))} epochs with a floor of {', '.join(map(str, floors))} gradient "
        f"steps; {budgets}; {', '.join(map(str, episodes))} evaluation episodes per cell; target sampling "
        f"{', '.join(regimes)}."
    )


def run_preamble(records: list[dict], gates) -> list[str]:
    """What the run is (its cells, arms, seeds, episodes, CPU time) and the gate's verdicts, for ``REPORT.md``."""
    cells = [r["cell"] for r in records]
    arms = sorted({c["arm"] for c in cells})
    seeds = sorted({c["seed"] for c in cells})
    cpu_h = sum(spent_seconds(r) for r in records) / 3600
    wall_only = [r for r in records if "cpu_seconds" not in r]
    lines = [
        f"The run: {len(records)} cells of {plural(len({c['experiment'] for c in cells}), 'experiment')} over "
        f"{len(arms)} bodies, training seeds {', '.join(map(str, seeds))}, "
        f"{', '.join(map(str, sorted({c['n_episodes'] for c in cells})))} held-out episodes a cell; "
        f"{cpu_h:.1f} CPU-hours inside the cells"
        + (
            f" ({len(wall_only)} older records hold wall seconds only, counted as CPU: "
            f"{sum(spent_seconds(r) for r in wall_only) / 3600:.1f} of those hours)."
            if wall_only
            else "."
        ),
        "",
        "**Provenance:** " + spans_sentence(provenance_spans(records)),
        "",
    ]
    if gates:
        lines += ["**Acceptance gate** (`gate.md`):", ""]
        lines += [
            f"- {g.claim}: {g.claim_mean:.3f} against {g.baseline} {g.baseline_mean:.3f}, gap {fmt(g.gap, True)}: "
            f"**{g.verdict}**, because {g.reason}."
            for g in gates
        ]
        lines.append("")
    return lines


def shared_episodes_line(records: list[dict]) -> str | None:
    """What the seeds vary, said beside every table whose CI a reader might take for seed variation too: the
    training seeds share most held-out episodes (None where the records have one seed)."""
    cells = [r["cell"] for r in records]
    seeds = sorted({c["seed"] for c in cells})
    episodes = max((c["n_episodes"] for c in cells), default=0)
    if len(seeds) < 2 or not episodes:
        return None
    spread = seeds[-1] - seeds[0]
    return (
        f"Seed s evaluates the held-out episodes {EVAL_SEED_BASE:,} + s onwards, so training seeds "
        f"{', '.join(map(str, seeds))} share {episodes - spread} to {episodes - 1} of their {episodes} test "
        "episodes: the seeds vary the training (demos, initialisation, batches), hardly the test. The CIs are over "
        "arms, the independent units, not seed variation."
    )


def run_closing(records: list[dict]) -> list[str]:
    """The caveats every section shares: what the seeds vary, and the training budget."""
    lines = ["## What every section shares", ""]
    if (shared := shared_episodes_line(records)) is not None:
        lines.append(f"- {shared}")
    spent: dict[str, float] = {}
    for r in records:
        spent[r["cell"]["experiment"]] = spent.get(r["cell"]["experiment"], 0.0) + spent_seconds(r)
    lines.append(
        "- CPU-hours inside the cells, by experiment (`--cost` adds what is left): "
        + ", ".join(f"{name} {s / 3600:.2f}" for name, s in sorted(spent.items(), key=lambda kv: -kv[1]))
        + "."
    )
    if (noise := noise_line()) is not None:  # measured once, committed: what an unpinned host should expect
        lines.append(noise)
    lines += [f"- {budget_line(records)}", ""]
    return lines


def gate_markdown(rows, readings: list[str] = (), shared: str | None = None) -> str:
    lines = list(GATE_HEADER)
    if shared:  # before the table: the gate's CIs are over arms
        lines[lines.index("") + 1 : lines.index("") + 1] = [shared, ""]
    for r in rows:
        cv = (
            "n/a" if r.control_value is None else fmt(r.control_ci, True) if r.control_ci else f"{r.control_value:+.3f}"
        )
        lines.append(
            f"| {r.claim} | {r.claim_mean:.3f} | {r.baseline} | {r.baseline_mean:.3f} | {fmt(r.gap, True)} | "
            f"{fmt_p(r.p_sign_flip, r.gap.n_units)} | {r.control} ({'holds' if r.control_holds else 'fails'}) | {cv} | "
            f"**{r.verdict}** |"
        )
    if not rows:
        lines.append("| (no cross or coding cells in this run) | | | | | | | | |")
    else:
        lines += ["", "Why each verdict:", ""]
        lines += [f"- {r.claim}: **{r.verdict}**, because {r.reason}." for r in rows]
        if not all(r.passed for r in rows):
            first = rows[0]
            lines += ["", BROKEN_INSTALL.format(claim=first.claim, mean=first.claim_mean, base=first.baseline_mean)]
    quoted = [f"{e.name}: {e.paper['gate']}" for e in EXPERIMENTS.values() if e.gate and "gate" in e.paper]
    lines += ["", "Paper: " + "; ".join(quoted)]
    if readings:
        lines += [
            "",
            "## Diagnostic readings (not gate rows)",
            "",
            "Each prediction was fixed in code before its row's cells ran; the verdict reads the mean, as stated.",
            "",
            *[f"- {line}" for line in readings],
        ]
    return "\n".join(lines) + "\n"


def save_figure(fig, path: Path) -> None:
    import matplotlib.pyplot as plt  # lazy: loads matplotlib

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format=path.suffix.lstrip("."))
    plt.close(fig)


def build_report(records: list[dict], out: Path) -> dict:
    """Write ``tables.md``, ``gate.md``, ``REPORT.md``, ``leaderboard.md``, ``summary.json`` and the figures."""
    import matplotlib  # lazy: loads matplotlib

    matplotlib.use("Agg")
    out.mkdir(parents=True, exist_ok=True)
    results = Results(records)
    shared = shared_episodes_line(records)
    sections = ["# SeqReach results (ours beside the paper's)", "", *([shared, ""] if shared else [])]
    aggregates, gates, written = {}, [], []
    readings: list[str] = []
    findings: list[tuple[str, Finding, list[str]]] = []
    for experiment in EXPERIMENTS.values():
        if not results.has(experiment.name):
            continue
        text, aggregates[experiment.name] = experiment.table(results)
        sections += [f"## {experiment.title}", ""]
        if experiment.note:
            sections += [experiment.note, ""]
        sections += [text, ""]
        if experiment.gate:
            gates += experiment.gate(results)
        if experiment.readings:
            readings += [f"{experiment.name}: {line}" for line in experiment.readings(results)]
        drawn = []
        for name, draw in experiment.figures.items():
            fig = draw(results)
            if fig is not None:  # never an empty figure
                save_figure(fig, out / name)
                drawn.append(name)
        written += drawn
        if experiment.findings is not None and (found := experiment.findings(results, aggregates[experiment.name])):
            findings.append((experiment.title, found, drawn))
    sections += plugin_sections(records)
    sections += [
        "Cells are means over arms (each arm: mean over seeds) with percentile-bootstrap 95% CIs over arms; "
        "Δ columns are paired over arms. Paper columns are the paper's reported values.",
        "",
        budget_line(records),
        "",
    ]
    write_text_atomic(out / "tables.md", "\n".join(sections))
    write_text_atomic(out / "gate.md", gate_markdown(gates, readings, shared))
    write_text_atomic(out / "leaderboard.md", leaderboard_markdown(records))
    write_text_atomic(out / "REPORT.md", report_markdown(findings, run_preamble(records, gates), run_closing(records)))
    summary = {
        "cells": [summary_record(r) for r in records],
        "aggregates": aggregates,
        "gate": [g.to_dict() for g in gates],
        "figures": written,
        "provenance": provenance_spans(records),
    }
    write_json_atomic(out / "summary.json", summary)
    return summary
