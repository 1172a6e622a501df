"""Data efficiency (paper §4.4): Table 3 and Figure 2, depth-3 success by expert-rollout budget."""

from __future__ import annotations

from benchmarks.experiments.base import Experiment, make_cell
from benchmarks.experiments.within import AGENTS
from benchmarks.results import Results, diff, estimate, fmt, paper_value, plot_series

BUDGET_DEPTH = 3

PAPER = {
    "budgets": (3, 10, 30, 100),
    "deliberative": (0.067, 0.444, 0.558, 0.556),
    "oracle": (0.003, 0.047, 0.281, 0.519),
    "reactive": (0.000, 0.000, 0.000, 0.003),
    "delib-oracle": ("+0.064 [+0.039, +0.094]", "+0.397 [+0.236, +0.564]", "+0.278 [+0.122, +0.428]", "+0.036 [-0.006, +0.092]"),
}


def cells(profile):
    for seed in profile.seeds:
        for arm in profile.arms:
            for budget in profile.budgets:
                for agent in AGENTS:
                    yield make_cell(profile, "budget", agent, arm, BUDGET_DEPTH, seed, budget)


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
    return "\n".join(lines), aggregates


def fig2(results: Results):
    import matplotlib.pyplot as plt

    budgets = results.budgets("budget")
    fig, ax = plt.subplots(figsize=(5, 4))
    best_oracle = None
    for agent in AGENTS:
        points = [(b, estimate(results.units("budget", agent, BUDGET_DEPTH, b).values())) for b in budgets]
        points = [(b, e) for b, e in points if e is not None]
        if not points:
            continue
        plot_series(ax, [b for b, _ in points], [e for _, e in points], agent)
        if agent == "oracle":
            best_oracle = max(e.mean for _, e in points)
    if not ax.lines:
        plt.close(fig)
        return None
    if best_oracle is not None:
        ax.axhline(best_oracle, color="tab:green", linestyle="--", linewidth=1, label="oracle best")
    ax.set(xscale="log", xlabel="expert rollouts", ylabel=f"success at K = {BUDGET_DEPTH}", title="Fig. 2: data efficiency", ylim=(-0.02, 1.02))
    ax.set_xticks(budgets, [str(b) for b in budgets])
    ax.legend()
    fig.tight_layout()
    return fig


BUDGET = Experiment(
    name="budget",
    title="Table 3: depth-3 success by expert-rollout budget",
    note=(
        "Depth accounting: the deliberative skill's segments come from depth-4 rollouts, the flat agents "
        "train on depth-3 rollouts, so a matched rollout count gives the skill about 4/3 the reach supervisions."
    ),
    builders=AGENTS,
    cells=cells,
    table=table3,
    figures={"fig2.png": fig2},
    paper=PAPER,
    run_order=3,
)
