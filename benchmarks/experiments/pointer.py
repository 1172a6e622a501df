"""The pointer check (paper §3.3): the deliberative agent with its own pointer against the env's.

The same trained skill (the within experiment's, on each cell's own depth-K
demonstrations) is evaluated twice on the same episodes: agent-side, where
the plan advances its pointer from the agent's own observation and the public
threshold, and env-side, where the view reads the env's active subgoal. If
completion detection is right on both sides, every cell is identical.
"""

from __future__ import annotations

import dataclasses

from benchmarks.experiments.base import Experiment, agent_sweep, deliberative
from benchmarks.narrative import Finding, series
from benchmarks.results import Results, estimate, fmt, markdown_table, paper_value

AGENTS = {"agent_side": deliberative("AgentPointer"), "env_side": deliberative("AgentPointer", pointer="env")}
PAPER = {"identical": "72 of 72", "means": (0.631, 0.608, 0.586, 0.574)}


def twin(cell):
    """The agent-side cell is the within experiment's deliberative cell (the same skill, the same episodes)."""
    return dataclasses.replace(cell, experiment="within", agent="deliberative") if cell.agent == "agent_side" else None


def table(results: Results) -> tuple[str, dict]:
    episodes = {}
    for r in results.records:
        c = r["cell"]
        if c["experiment"] == "pointer":
            episodes[(c["agent"], c["arm"], c["depth"], c["seed"])] = (
                r["success"],
                r.get("episodes", {}).get("lengths"),
            )
    pairs = [
        (k, episodes[("env_side", *k[1:])])
        for k in episodes
        if k[0] == "agent_side" and ("env_side", *k[1:]) in episodes
    ]
    identical = sum(episodes[k] == v for k, v in pairs)
    lines = [
        f"Identical cells (same success and the same length for every episode): **{identical} of {len(pairs)}** "
        f"(paper: {PAPER['identical']}).",
        "",
    ]
    rows, aggregates = [], {"identical": identical, "cells": len(pairs)}
    for k in results.depths("pointer"):
        est = {a: estimate(results.units("pointer", a, k).values()) for a in AGENTS}
        rows.append((k, fmt(est["agent_side"]), fmt(est["env_side"]), paper_value(PAPER["means"], k - 1)))
        aggregates[f"K{k}"] = {a: e and e.to_dict() for a, e in est.items()}
    lines.append(markdown_table(("K", "agent-side pointer", "env-side pointer", "paper (both)"), rows))
    differing = [k[1:] for k, v in pairs if episodes[k] != v]
    if differing:
        lines += ["", "Cells that differ (arm, K, seed): " + ", ".join(map(str, differing[:12]))]
    return "\n".join(lines), aggregates


def findings(agg: dict) -> Finding | None:
    """The pointer check's section of ``REPORT.md``."""
    if not agg.get("cells"):
        return None
    depths = sorted(int(k[1:]) for k in agg if k.startswith("K"))
    means = [agg[f"K{k}"]["agent_side"]["mean"] for k in depths]
    return Finding(
        f"Completion detected by the agent's own pointer and by the env's active subgoal give identical episodes "
        f"({PAPER['identical']} cells).",
        f"{agg['identical']} of {agg['cells']} cells identical, episode by episode; the skill scores {series(means)} "
        "on both sides.",
        "The plan's own pointer is as good as the env's privileged one: the check reproduces."
        if agg["identical"] == agg["cells"]
        else f"{agg['cells'] - agg['identical']} cells differ: the agent's pointer is not the env's.",
    )


POINTER = Experiment(
    name="pointer",
    title="Pointer check (§3.3): agent-side against env-side completion detection",
    builders=AGENTS,
    cells=lambda profile: agent_sweep(profile, "pointer", tuple(AGENTS), transfer=False),
    table=table,
    findings=lambda results, agg: findings(agg),
    paper=PAPER,
    run_order=6,
    twin=twin,
)
