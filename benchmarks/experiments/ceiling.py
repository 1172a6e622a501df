"""Is the workspace regime's ceiling data? A demo sweep at K = 1 (beyond the paper; issue 32, item 4).

In the paper's harder regime (targets over the arms' full joint ranges) every
agent sits far below its expert: at K = 1 the deliberative agent reaches about
a third of the expert's success on 100 demos. This sweep trains the three
agents at K = 1 on 1, 3 and 10 times the profile's demos (100, 300 and 1,000
expert rollouts in the paper profile), on the profile's first three arms at each
of its seeds (the first seed alone until issue 52), and scores each against the
expert on the same held-out episodes: an agent/expert ratio per point. The
reading comes with its uncertainty: the ratio's bootstrap CI over arms, and an
exact McNemar test, episode by episode (pooled over arms and seeds, each seed's
test episodes the same at every budget), between consecutive budgets.

The reading is fixed here, before any of these cells ran: the ceiling is
**data** if the deliberative agent's ratio at the largest budget reaches
:data:`DATA_RATIO` and rose from the smallest by at least :data:`DATA_GAIN`;
otherwise it is **not data alone**, and the candidates named in the issue (the
demos keep only the expert's successes, so they favour easy targets; the
observation's scale) are what to test next.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from benchmarks.experiments.base import Experiment, deliberative, expert, flat, make_cell
from benchmarks.experiments.within import PAPER as WITHIN_PAPER
from benchmarks.narrative import Finding, est, series
from benchmarks.results import Results, estimate, fmt, markdown_table

DEPTH = 1
REGIME = "workspace"
MULTIPLES = (1, 3, 10)  # rollouts, in multiples of the profile's demos: 100, 300 and 1,000 in the paper profile
N_ARMS = 3
DATA_RATIO = 0.8  # the deliberative agent / expert ratio at the largest budget that reads "the ceiling is data"
DATA_GAIN = 0.2  # ... together with at least this rise in that ratio from the smallest budget
AGENTS = {
    "deliberative": deliberative("AgentPointer"),
    "oracle": flat("Hint"),
    "reactive": flat("NoHint"),
    "expert": expert,
}


def cells(profile):
    sweep = dataclasses.replace(profile, regime=REGIME)
    for arm in profile.arms[:N_ARMS]:
        for agent in AGENTS:
            for budget in (profile.n_demos * m for m in (MULTIPLES[:1] if agent == "expert" else MULTIPLES)):
                for seed in profile.seeds:
                    yield make_cell(sweep, "ceiling", agent, arm, DEPTH, seed, budget)


def episode_successes(results: Results, agent: str, budget: int) -> dict[tuple[str, int], np.ndarray]:
    """Each (arm, seed) cell's per-episode successes (its held-out episodes, in order; what summary.json keeps:
    each episode's subgoals reached)."""
    return {
        (r["cell"]["arm"], r["cell"]["seed"]): np.asarray(r["episodes"]["subgoals_reached"]) >= r["cell"]["depth"]
        for r in results.records
        if r["cell"]["experiment"] == "ceiling" and r["cell"]["agent"] == agent and r["cell"]["budget"] == budget
    }


def mcnemar(results: Results, agent: str, before: int, after: int) -> dict | None:
    """The exact McNemar test of ``agent``'s episodes at ``before`` against ``after`` rollouts, paired episode by
    episode over the cells both budgets have: successes at each, the discordant pairs and the two-sided p."""
    from scipy.stats import binomtest  # lazy: only the report reads it

    a, b = episode_successes(results, agent, before), episode_successes(results, agent, after)
    common = sorted(set(a) & set(b))
    if not common:
        return None
    x, y = np.concatenate([a[u] for u in common]), np.concatenate([b[u] for u in common])
    gained, lost = int(np.sum(~x & y)), int(np.sum(x & ~y))
    p = binomtest(min(gained, lost), gained + lost, 0.5).pvalue if gained + lost else 1.0
    return {"episodes": len(x), "before": int(x.sum()), "after": int(y.sum()), "gained": gained, "lost": lost, "p": p}


def ratios(results: Results, agent: str, budget: int) -> dict[str, float]:
    """Per arm, the agent's success over the expert's (arms where the expert succeeds at all)."""
    mine = results.units("ceiling", agent, DEPTH, budget)
    bound = results.units("ceiling", "expert", DEPTH, min(results.budgets("ceiling")))
    return {arm: mine[arm] / bound[arm] for arm in mine if bound.get(arm, 0) > 0}


def table(results: Results) -> tuple[str, dict]:
    budgets = [b for b in results.budgets("ceiling") if results.units("ceiling", "deliberative", DEPTH, b)]
    if not budgets:
        return "", {}
    bound = estimate(results.units("ceiling", "expert", DEPTH, min(results.budgets("ceiling"))).values())
    if bound is None:
        return "The expert's cells are not in this run (`--agents` must name `expert`): no ratio to give.", {}
    lines = [
        f"Targets over the full joint range (`{REGIME}`), K = {DEPTH}; the expert scores {fmt(bound)} on the same "
        "held-out episodes.",
        "",
    ]
    rows, aggregates = [], {"expert": bound and bound.to_dict()}
    for b in budgets:
        row = [str(b)]
        for agent in (a for a in AGENTS if a != "expert"):
            e = estimate(results.units("ceiling", agent, DEPTH, b).values())
            r = ratios(results, agent, b)
            ratio_ci = estimate(r.values()) if r else None
            row += [fmt(e), fmt(ratio_ci) if r else "–"]
            aggregates[f"{agent}/n{b}"] = {
                "success": e and e.to_dict(),
                "ratio": float(np.mean(list(r.values()))) if r else None,
                "ratio_ci": ratio_ci and ratio_ci.to_dict(),
            }
        rows.append(row)
    header = ("rollouts", *(c for a in AGENTS if a != "expert" for c in (a, f"{a} / expert")))
    lines += [
        markdown_table(header, rows),
        "",
        "Ratios are each arm's agent success over its expert's (each a mean over seeds), averaged over arms with a "
        f"bootstrap 95% CI over arms (deliberative: {results.coverage('ceiling', 'deliberative')}; oracle: "
        f"{results.coverage('ceiling', 'oracle')}; reactive: {results.coverage('ceiling', 'reactive')}).",
        "",
    ]
    tests = []
    for before, after in zip(budgets[:-1], budgets[1:], strict=True):
        m = mcnemar(results, "deliberative", before, after)
        if m:
            aggregates[f"deliberative/mcnemar/{before}-{after}"] = m
            tests.append(
                f"{before} → {after}: {m['before']}/{m['episodes']} → {m['after']}/{m['episodes']} episodes "
                f"({m['gained']} gained, {m['lost']} lost; exact McNemar p = {m['p']:.3g})"
            )
    if tests:
        lines += [
            "The deliberative agent, episode by episode over the cells both budgets have: " + "; ".join(tests) + ".",
            "",
        ]
    lines.append(reading(aggregates, budgets))
    return "\n".join(lines), aggregates


def reading(aggregates: dict, budgets: list[int]) -> str:
    """The pre-registered reading of the sweep, from the deliberative agent's ratios."""
    first, last = (aggregates[f"deliberative/n{b}"]["ratio"] for b in (budgets[0], budgets[-1]))
    if first is None or last is None or len(budgets) < 2:
        return "Reading: waits for the sweep's smallest and largest budgets."
    data = last >= DATA_RATIO and last - first >= DATA_GAIN
    cis = [est(aggregates[f"deliberative/n{b}"].get("ratio_ci")) for b in (budgets[0], budgets[-1])]
    return (
        f"Reading (fixed before the cells ran: data if the deliberative ratio reaches {DATA_RATIO} at "
        f"{budgets[-1]} rollouts and rises by {DATA_GAIN} from {budgets[0]}): the ratio goes from {cis[0]} to "
        f"{cis[1]} (means over arms, 95% CIs over arms), so the ceiling is **{'data' if data else 'not data alone'}**"
        + (
            f"; the rule reads means, and the CI at {budgets[-1]} reaches below {DATA_RATIO}."
            if data and (aggregates[f"deliberative/n{budgets[-1]}"].get("ratio_ci") or {}).get("low", 1) < DATA_RATIO
            else "."
        )
    )


def findings(results: Results, agg: dict) -> Finding | None:
    budgets = [b for b in results.budgets("ceiling") if agg.get(f"deliberative/n{b}")]
    if not budgets or not agg.get("expert"):
        return None
    ratio = lambda a: series([agg[f"{a}/n{b}"]["ratio"] for b in budgets], digits=2)  # noqa: E731
    return Finding(
        "Not measured in the paper, which reports no expert success rate: it says absolute success tracks "
        "per-arm expert quality (§4.1) and gives the deliberative agent "
        f"{WITHIN_PAPER['deliberative'][0]} at K = 1, within morphology.",
        f"At K = 1 over {', '.join(map(str, budgets))} rollouts, the agent/expert ratios are: deliberative "
        f"{ratio('deliberative')}, oracle {ratio('oracle')}, reactive {ratio('reactive')} (expert "
        f"{agg['expert']['mean']:.3f}).",
        reading(agg, budgets).removeprefix("Reading ")
        + "".join(
            f" From {a} to {b} rollouts the deliberative agent goes {m['before']}/{m['episodes']} → "
            f"{m['after']}/{m['episodes']} episodes (exact McNemar p = {m['p']:.3g})."
            for a, b in zip(budgets[:-1], budgets[1:], strict=True)
            if (m := agg.get(f"deliberative/mcnemar/{a}-{b}"))
        ),
    )


CEILING = Experiment(
    name="ceiling",
    title="Is the workspace regime's ceiling data? A demo sweep at K = 1 (beyond the paper)",
    builders=AGENTS,
    cells=cells,
    table=table,
    run_order=11,
    budget_unit=None,
    findings=findings,
)
