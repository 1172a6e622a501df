"""Tables, gate rows, summary and figures, rebuilt from saved cells alone.

A loop over the experiment registry: each record that has cells in this run
contributes its table, its figures and its gate rows; all read the cell
records and nothing else.
"""

from __future__ import annotations

from pathlib import Path

from benchmarks.experiments import EXPERIMENTS
from benchmarks.results import Results, fmt
from policies.io import atomic_path, write_json_atomic, write_text_atomic

GATE_HEADER = [
    "# Acceptance gate",
    "",
    "A claim passes only if it beats its strongest baseline with a paired bootstrap 95% CI excluding zero",
    "over independent arms, and its pre-registered control holds.",
    "",
    "| claim | claim mean | strongest baseline | baseline mean | gap [95% CI] | exact sign-flip p | control | control value | result |",
    "|---|---|---|---|---|---|---|---|---|",
]


def gate_markdown(rows) -> str:
    lines = list(GATE_HEADER)
    for r in rows:
        cv = "n/a" if r.control_value is None else f"{r.control_value:+.3f}"
        lines.append(
            f"| {r.claim} | {r.claim_mean:.3f} | {r.baseline} | {r.baseline_mean:.3f} | {fmt(r.gap, True)} | "
            f"{r.p_sign_flip:.4f} | {r.control} ({'holds' if r.control_holds else 'fails'}) | {cv} | "
            f"**{'PASS' if r.passed else 'FAIL'}** |"
        )
    if not rows:
        lines.append("| (no cross or coding cells in this run) | | | | | | | | |")
    quoted = [f"{e.name}: {e.paper['gate']}" for e in EXPERIMENTS.values() if e.gate and "gate" in e.paper]
    lines += ["", "Paper: " + "; ".join(quoted)]
    return "\n".join(lines) + "\n"


def save_figure(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format=path.suffix.lstrip("."))
    plt.close(fig)


def build_report(records: list[dict], out: Path) -> dict:
    """Write ``tables.md``, ``gate.md``, ``summary.json`` and the figures into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    out.mkdir(parents=True, exist_ok=True)
    results = Results(records)
    sections, aggregates, gates, written = ["# SeqReach results (ours beside the paper's)", ""], {}, [], []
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
        for name, draw in experiment.figures.items():
            fig = draw(results)
            if fig is not None:  # never an empty figure
                save_figure(fig, out / name)
                written.append(name)
    sections += [
        "Cells are means over arms (each arm: mean over seeds) with percentile-bootstrap 95% CIs over arms; "
        "Δ columns are paired over arms. Paper columns are the paper's reported values.", "",
    ]
    write_text_atomic(out / "tables.md", "\n".join(sections))
    write_text_atomic(out / "gate.md", gate_markdown(gates))
    summary = {
        "cells": [
            {**{k: r["cell"][k] for k in ("experiment", "agent", "arm", "depth", "seed", "budget", "source")},
             "success": r["success"], "n_episodes": r["n_episodes"]}
            for r in records
        ],
        "aggregates": aggregates,
        "gate": [g.to_dict() for g in gates],
        "figures": written,
    }
    write_json_atomic(out / "summary.json", summary)
    return summary
