"""Data efficiency (paper §4.4): Table 3 and Figure 2, depth-3 success by expert-rollout budget.

The deliberative skill trains on the reach segments of depth-4 rollouts (the
paper's accounting for this experiment: a matched rollout count gives it about
4/3 the flat agents' reach supervisions, divided out in the corrected ratio);
the flat agents train on depth-3 rollouts. Past 100 rollouts only the
deliberative and oracle agents run: the sweep there tests the paper's "the
oracle-flat agent catches up at 100 rollouts", and the reactive agent is at
its floor at every budget up to 100.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from benchmarks.experiments.base import SKILL_DEPTH, Experiment, deliberative, flat, make_cell
from benchmarks.results import Results, diff, estimate, finish_figure, fmt, paper_value, plot_paper, plot_series

BUDGET_DEPTH = 3
REACTIVE_UP_TO = 100
DEPTH_CORRECTION = SKILL_DEPTH / BUDGET_DEPTH  # the skill's reach supervisions per rollout, relative
AGENTS = {"deliberative": deliberative("AgentPointer", SKILL_DEPTH), "oracle": flat("Hint"), "reactive": flat("NoHint")}

PAPER = {
    "budgets": (3, 10, 30, 100),
    "deliberative": (0.067, 0.444, 0.558, 0.556),
    "oracle": (0.003, 0.047, 0.281, 0.519),
    "reactive": (0.000, 0.000, 0.000, 0.003),
    "delib-oracle": (
        "+0.064 [+0.039, +0.094]",
        "+0.397 [+0.236, +0.564]",
        "+0.278 [+0.122, +0.428]",
        "+0.036 [-0.006, +0.092]",
    ),
    "ratios": {"raw": 3.3, "corrected": 2.5, "at10": 9.4},
}


def cells(profile):
    for seed in profile.seeds:
        for arm in profile.arms:
            for budget in profile.budgets:
                for agent in AGENTS:
                    if agent == "reactive" and budget > REACTIVE_UP_TO:
                        continue
                    yield make_cell(profile, "budget", agent, arm, BUDGET_DEPTH, seed, budget)


def twin(cell):
    """The within experiment's cell built the same way: a flat agent's depth-3 cell is within's cell of
    that agent, task and budget, and the deliberative one (the depth-4 skill) is within's
    ``deliberative_k4`` row."""
    if cell.depth != BUDGET_DEPTH or cell.agent not in AGENTS:
        return None
    return dataclasses.replace(
        cell, experiment="within", agent="deliberative_k4" if cell.agent == "deliberative" else cell.agent
    )


def paired_means(results: Results) -> tuple[dict[int, float], dict[int, float]]:
    """Per budget, the deliberative and oracle means over the arms both have there (a partial run mixes arms)."""
    delib, oracle = {}, {}
    for b in results.budgets("budget"):
        ud, uo = (results.units("budget", a, BUDGET_DEPTH, b) for a in ("deliberative", "oracle"))
        arms = sorted(set(ud) & set(uo))
        if arms:
            delib[b], oracle[b] = float(np.mean([ud[a] for a in arms])), float(np.mean([uo[a] for a in arms]))
    return delib, oracle


def ratios(results: Results) -> dict:
    """The paper's budget ratios, from our cells: peak matching and the success ratio at 10 rollouts."""
    delib, oracle = paired_means(results)
    if not delib or not oracle:
        return {}
    best_budget = max(oracle, key=lambda b: (oracle[b], -b))
    best = oracle[best_budget]
    reach = [b for b in sorted(delib) if delib[b] >= best]
    out = {"oracle_best": best, "oracle_best_budget": best_budget}
    if reach:
        out.update(
            delib_budget=reach[0], raw=best_budget / reach[0], corrected=best_budget / reach[0] / DEPTH_CORRECTION
        )
    if 10 in delib and 10 in oracle:
        out["at10"] = delib[10] / oracle[10] if oracle[10] > 0 else None  # undefined: the oracle scores 0
        out["at10_values"] = (delib[10], oracle[10])
    return out


def table3(results: Results) -> tuple[str, dict]:
    lines = [
        "| rollouts | Delib. | paper | Oracle | paper | Reactive | paper | Δ delib−oracle | paper |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    aggregates = {}
    k = BUDGET_DEPTH
    for b in results.budgets("budget"):
        est = {a: estimate(results.units("budget", a, k, b).values()) for a in AGENTS}
        d = diff(*results.paired(("budget", "deliberative", k, b), ("budget", "oracle", k, b)))
        i = PAPER["budgets"].index(b) if b in PAPER["budgets"] else None
        lines.append(
            f"| {b} | {fmt(est['deliberative'])} | {paper_value(PAPER['deliberative'], i)} | {fmt(est['oracle'])} | "
            f"{paper_value(PAPER['oracle'], i)} | {fmt(est['reactive'])} | {paper_value(PAPER['reactive'], i)} | "
            f"{fmt(d, True)} | {paper_value(PAPER['delib-oracle'], i)} |"
        )
        aggregates[f"n{b}"] = {**{a: e and e.to_dict() for a, e in est.items()}, "delib-oracle": d and d.to_dict()}
    if results.has("budget"):
        lines += ["", "; ".join(f"{a}: {results.coverage('budget', a)}" for a in AGENTS) + "."]
    r = ratios(results)
    if r:
        lines += [
            "",
            f"On the arms both agents have at each budget, the oracle's best mean is {r['oracle_best']:.3f}, "
            f"at {r['oracle_best_budget']} rollouts.",
        ]
        if "raw" in r:
            lines.append(
                f"The deliberative agent first reaches it at {r['delib_budget']} rollouts: a factor of "
                f"{r['raw']:.1f} in raw "
                f"rollouts (paper {PAPER['ratios']['raw']}) and {r['corrected']:.1f} after dividing out the "
                f"{DEPTH_CORRECTION:.2f} depth accounting (paper {PAPER['ratios']['corrected']}); budgets are "
                f"the tested grid, "
                "not interpolated."
            )
        else:
            lines.append("The deliberative agent reaches it at no tested budget.")
        if "at10" in r:
            lines.append(
                f"At 10 rollouts: deliberative {r['at10_values'][0]:.3f} vs oracle {r['at10_values'][1]:.3f}, "
                + (
                    f"a success ratio of {r['at10']:.1f}"
                    if r["at10"] is not None
                    else "no success ratio, since the oracle scores 0"
                )
                + f" (paper 0.444 / 0.047 = {PAPER['ratios']['at10']})."
            )
        aggregates["ratios"] = r
    return "\n".join(lines), aggregates


def fig2(results: Results):
    import matplotlib.pyplot as plt

    budgets = results.budgets("budget")
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    best_oracle = None
    for agent in [*AGENTS, *results.plugin_agents("budget")]:
        points = [(b, estimate(results.units("budget", agent, BUDGET_DEPTH, b).values())) for b in budgets]
        points = [(b, e) for b, e in points if e is not None]
        if not points:
            continue
        plot_series(ax, [b for b, _ in points], [e for _, e in points], agent)
        if agent in PAPER:
            plot_paper(ax, PAPER["budgets"], PAPER[agent], agent)
        if agent == "oracle":
            best_oracle = max(e.mean for _, e in points)
    if not ax.lines:
        plt.close(fig)
        return None
    if best_oracle is not None:
        ax.axhline(best_oracle, color="tab:green", linestyle="--", linewidth=1, label="oracle best")
    ax.set(
        xscale="log",
        xlabel="expert rollouts",
        ylabel=f"success at K = {BUDGET_DEPTH}",
        title="Fig. 2: data efficiency",
        ylim=(-0.02, 1.02),
    )
    ticks = sorted(set(budgets) | set(PAPER["budgets"]))
    ax.set_xticks(ticks, [str(b) for b in ticks])
    ax.minorticks_off()
    finish_figure(fig, ax, results, "budget")
    return fig


BUDGET = Experiment(
    name="budget",
    title="Table 3: depth-3 success by expert-rollout budget",
    note=(
        "Depth accounting: the deliberative skill's segments come from depth-4 rollouts, the flat agents "
        "train on depth-3 rollouts, so a matched rollout count gives the skill about 4/3 the reach supervisions. "
        f"The reactive agent runs up to {REACTIVE_UP_TO} rollouts."
    ),
    builders=AGENTS,
    cells=cells,
    table=table3,
    figures={"fig2.png": fig2},
    paper=PAPER,
    run_order=10,
    budget_unit=None,
    twin=twin,
)
