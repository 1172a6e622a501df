"""Is the workspace regime's ceiling data? A demo sweep at K = 1 (beyond the paper; issue 32, item 4).

In the paper's harder regime (targets over the arms' full joint ranges) every
agent sits far below its expert: at K = 1 the deliberative agent reaches about
a third of the expert's success on 100 demos. This sweep trains the three
agents at K = 1 on 1, 3 and 10 times the profile's demos (100, 300 and 1,000
expert rollouts in the paper profile), on the profile's first three arms at its
first seed, and scores each against the expert on the same held-out episodes:
an agent/expert ratio per point.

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
from benchmarks.narrative import Finding, series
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
                yield make_cell(sweep, "ceiling", agent, arm, DEPTH, profile.seeds[0], budget)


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
            row += [fmt(e), f"{np.mean(list(r.values())):.2f}" if r else "–"]
            aggregates[f"{agent}/n{b}"] = {
                "success": e and e.to_dict(),
                "ratio": float(np.mean(list(r.values()))) if r else None,
            }
        rows.append(row)
    header = ("rollouts", *(c for a in AGENTS if a != "expert" for c in (a, f"{a} / expert")))
    lines += [
        markdown_table(header, rows),
        "",
        "Ratios are each arm's agent success over its expert's, averaged over arms "
        f"({results.coverage('ceiling', 'deliberative')}).",
        "",
        reading(aggregates, budgets),
    ]
    return "\n".join(lines), aggregates


def reading(aggregates: dict, budgets: list[int]) -> str:
    """The pre-registered reading of the sweep, from the deliberative agent's ratios."""
    first, last = (aggregates[f"deliberative/n{b}"]["ratio"] for b in (budgets[0], budgets[-1]))
    if first is None or last is None or len(budgets) < 2:
        return "Reading: waits for the sweep's smallest and largest budgets."
    data = last >= DATA_RATIO and last - first >= DATA_GAIN
    return (
        f"Reading (fixed before the cells ran: data if the deliberative ratio reaches {DATA_RATIO} at "
        f"{budgets[-1]} rollouts and rises by {DATA_GAIN} from {budgets[0]}): the ratio goes from {first:.2f} to "
        f"{last:.2f}, so the ceiling is **{'data' if data else 'not data alone'}**."
    )


def findings(results: Results, agg: dict) -> Finding | None:
    budgets = [b for b in results.budgets("ceiling") if agg.get(f"deliberative/n{b}")]
    if not budgets or not agg.get("expert"):
        return None
    ratio = lambda a: series([agg[f"{a}/n{b}"]["ratio"] for b in budgets], digits=2)  # noqa: E731
    return Finding(
        "Not measured in the paper, whose agents sit near their expert at K = 1 (the deliberative agent "
        f"{WITHIN_PAPER['deliberative'][0]}).",
        f"At K = 1 over {', '.join(map(str, budgets))} rollouts, the agent/expert ratios are: deliberative "
        f"{ratio('deliberative')}, oracle {ratio('oracle')}, reactive {ratio('reactive')} (expert "
        f"{agg['expert']['mean']:.3f}).",
        reading(agg, budgets).removeprefix("Reading ").capitalize(),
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
