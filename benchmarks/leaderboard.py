"""The leaderboard, and each outside agent's section of the tables: rows beside the paper's agents, from the records.

``python -m benchmarks.leaderboard`` writes ``results/leaderboard.md`` from the
committed ``results/paper/summary.json``; every report also writes its own
``<out>/leaderboard.md``. One row per agent of the within, cross and budget
experiments (the paper's agents, our extra rows, each plugin row): success at
K = 1..4 within, cross pooled over K = 2..4, and the budget sweep at 10 and 30
rollouts, each a mean over arms (each arm: mean over seeds) with its bootstrap
95% CI over arms, and whether the row was trained under the protocol.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from benchmarks.experiments import EXPERIMENTS
from benchmarks.experiments.base import EVAL_SEED_BASE
from benchmarks.results import Results, diff, estimate, fmt, plural
from benchmarks.summary import SummaryError, records_from_summary
from policies.io import write_text_atomic

PAPER_AGENTS = ("deliberative", "oracle", "reactive")  # the rows a plugin's gaps are paired against
BUDGETS = (10, 30)
DEPTHS = (1, 2, 3, 4)
_PROTOCOL = {"expert": "the demonstrator"}


def plugin_rows(records: list[dict]) -> dict[str, dict]:
    """Each plugin row's identity (``trained``, ``plugin``, ``digest``, ``view``), by name, from its cells, with
    ``flags`` (what its records were flagged for, see :mod:`benchmarks.plugins`) and ``unreported`` (its cells that
    record no training budget)."""
    rows: dict[str, dict] = {}
    for r in records:
        tuning = r["cell"].get("tuning", {})
        if "plugin" in tuning:
            row = rows.setdefault(r["cell"]["agent"], {**tuning, "flags": [], "unreported": 0})
            row["flags"] += [f for f in r.get("plugin", {}).get("flags", []) if f not in row["flags"]]
            row["unreported"] += "train" not in r
    return rows


def view_of(agent: str, records: list[dict]) -> str:
    """The view an agent's row acts in: a paper agent's from its builder, a plugin's from its cells."""

    plugins = plugin_rows(records)
    if agent in plugins:
        return plugins[agent].get("view") or "bare"
    for name in ("within", "cross", "budget"):
        builder = EXPERIMENTS[name].builders.get(agent)
        if builder is not None:
            return getattr(builder, "view", None) or "env state"
    return "n/a"


def protocol_text(agent: str, plugins: dict[str, dict]) -> str:
    """The leaderboard's "trained under the protocol" entry of a row."""
    if agent not in plugins:
        return _PROTOCOL.get(agent, "yes")
    row = plugins[agent]
    text = "yes (plugin)" if row["trained"] else "no: evaluation only"
    if row["trained"] and row["unreported"]:
        text += f"; budget unreported in {plural(row['unreported'], 'cell')}"
    if row["flags"]:
        text += "; **flagged**: " + "; ".join(row["flags"])
    return text


def _agents(results: Results, experiments=("within", "cross", "budget")) -> list[str]:
    seen: list[str] = []
    for r in results.records:
        c = r["cell"]
        if c["experiment"] in experiments and c["agent"] not in seen:
            seen.append(c["agent"])
    return seen


def _budget_depth(results: Results) -> int | None:
    depths = results.depths("budget")
    return depths[0] if depths else None


def leaderboard_markdown(records: list[dict]) -> str:
    """The leaderboard table of ``records`` (see the module docstring)."""
    results = Results(records)
    plugins = plugin_rows(records)
    depth = _budget_depth(results)
    header = [f"within K={k}" for k in DEPTHS] + ["cross K=2..4 pooled"] + [f"budget {b} rollouts" for b in BUDGETS]
    lines = [
        "# Leaderboard",
        "",
        "Success rates: the mean over arms (each arm: the mean over seeds) [bootstrap 95% CI over arms], on the "
        "paper protocol's held-out episodes. Generated from the run's summary.json by `benchmarks/leaderboard.py`; "
        "add a row with `python benchmarks/run.py --profile paper --experiments within,cross,budget "
        "--agent-plugin MODULE:FUNC --agent-name NAME`. The seeds of a row share most of their test episodes "
        f"(seed s starts at episode {EVAL_SEED_BASE:,} + s), so its CIs are over arms, not seeds. A row is fairly "
        "compared with the rows of its own view: NoHint sees what the reactive agent sees, Hint adds the active target "
        "(the oracle's), AgentPointer is the plan's skill view. A plugin is trusted code; a row is flagged where "
        "its source names the expert or the held-out seeds, or its code ran the simulator itself "
        "(`benchmarks/plugins.py`).",
        "",
        "| agent | view | " + " | ".join(header) + " | trained under the protocol |",
        "|---|---|" + "---|" * (len(header) + 1),
    ]
    for agent in _agents(results):
        within = [fmt(estimate(results.units("within", agent, k).values())) for k in DEPTHS]
        cross = fmt(estimate(results.pooled("cross", agent).values()))
        budget = [
            fmt(estimate(results.units("budget", agent, depth, b).values())) if depth is not None else "n/a"
            for b in BUDGETS
        ]
        view = view_of(agent, records)
        lines.append(
            f"| {agent} | {view} | " + " | ".join([*within, cross, *budget]) + f" | {protocol_text(agent, plugins)} |"
        )
    return "\n".join(lines) + "\n"


def _gaps(results: Results, series: tuple, against: str) -> str:
    experiment, agent, *rest = series
    a, b = results.paired(series, (experiment, against, *rest))
    return fmt(diff(a, b), signed=True)


def plugin_sections(records: list[dict]) -> list[str]:
    """``tables.md``'s section of each plugin row: its success and its gaps to each paper agent, paired over arms."""
    results = Results(records)
    lines: list[str] = []
    for name, identity in plugin_rows(records).items():
        trained = (
            "trained under the protocol: each cell's own demonstrations, seed and held-out episodes"
            if identity["trained"]
            else "evaluation only: not trained under the protocol"
        )
        vs = " | ".join(f"Δ vs {a}" for a in PAPER_AGENTS)
        lines += [
            f"## Your agent: {name}",
            "",
            f"`{identity['plugin']}` (view {identity['view']}, source sha256 {identity['digest'][:12]}); {trained}. "
            "Δ columns are paired over arms with bootstrap 95% CIs, on the same test episodes.",
            "",
        ]
        if identity["flags"]:
            lines += [
                "**Flagged** (a plugin is trusted code; see `benchmarks/plugins.py`): "
                + "; ".join(identity["flags"])
                + ".",
                "",
            ]
        if identity["trained"] and identity["unreported"]:
            lines += [
                f"Its agent reports no training budget (`train_stats`) in {plural(identity['unreported'], 'cell')}: "
                "whether it trained on the shared config is unknown.",
                "",
            ]
        for experiment, title in (("within", "within morphology"), ("cross", "cross morphology")):
            depths = [k for k in results.depths(experiment) if results.units(experiment, name, k)]
            if not depths:
                continue
            lines += [f"{title}:", "", f"| K | {name} | {vs} |", "|---|---|" + "---|" * len(PAPER_AGENTS)]
            for k in depths:
                gaps = " | ".join(_gaps(results, (experiment, name, k), a) for a in PAPER_AGENTS)
                lines.append(f"| {k} | {fmt(estimate(results.units(experiment, name, k).values()))} | {gaps} |")
            pooled = results.pooled(experiment, name)
            if pooled:
                cells = []
                for a in PAPER_AGENTS:
                    other = results.pooled(experiment, a)
                    arms = sorted(set(pooled) & set(other))
                    cells.append(fmt(diff([pooled[x] for x in arms], [other[x] for x in arms]), signed=True))
                lines.append(f"| 2..4 pooled | {fmt(estimate(pooled.values()))} | {' | '.join(cells)} |")
            lines.append("")
        depth = _budget_depth(results)
        budgets = [
            b for b in results.budgets("budget") if depth is not None and results.units("budget", name, depth, b)
        ]
        if budgets:
            lines += [f"budget (K = {depth}):", "", f"| rollouts | {name} | {vs} |", "|---|---|" + "---|" * 3]
            for b in budgets:
                gaps = " | ".join(_gaps(results, ("budget", name, depth, b), a) for a in PAPER_AGENTS)
                lines.append(f"| {b} | {fmt(estimate(results.units('budget', name, depth, b).values()))} | {gaps} |")
            lines.append("")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Write the leaderboard from a run's summary.json.")
    parser.add_argument("--summary", type=Path, default=Path("results/paper/summary.json"))
    parser.add_argument("--out", type=Path, default=Path("results/leaderboard.md"))
    args = parser.parse_args(argv)

    try:
        records = records_from_summary(args.summary)
    except SummaryError as exc:
        print(f"error: --summary: {exc}", file=sys.stderr)
        return 2
    write_text_atomic(args.out, leaderboard_markdown(records))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
