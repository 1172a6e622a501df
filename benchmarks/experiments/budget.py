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
from benchmarks.narrative import DIFFERENT, EQUIVALENT, Finding, equivalence, est, excludes_zero, mean, series
from benchmarks.results import (
    Results,
    beside_paper,
    diff,
    estimate,
    finish_figure,
    fmt,
    markdown_table,
    paper_value,
    plot_paper,
    plot_series,
)
from benchmarks.stats import CONTROL_MARGIN

BUDGET_DEPTH = 3
REACTIVE_UP_TO = 100
REACH_TOLERANCE = 0.01  # "reaches the oracle's best": its mean comes within this of it (fixed, stated in the table)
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


def _reach(delib: dict[int, float], target: float) -> tuple[int, float] | None:
    """The first grid budget whose deliberative mean comes within :data:`REACH_TOLERANCE` of ``target``, and the
    budget where the line between it and the grid point before it does, interpolated in log rollouts."""
    grid = sorted(delib)
    level = target - REACH_TOLERANCE
    for i, b in enumerate(grid):
        if delib[b] >= level:
            if i == 0:
                return b, float(b)
            a = grid[i - 1]
            frac = (level - delib[a]) / (delib[b] - delib[a])
            return b, float(np.exp(np.log(a) + frac * (np.log(b) - np.log(a))))
    return None


def _matching(delib: dict[int, float], oracle: dict[int, float], budgets: list[int]) -> dict:
    """Peak matching over ``budgets``: the oracle's best mean, and the rollouts the deliberative agent needs for it."""
    o, d = {b: oracle[b] for b in budgets if b in oracle}, {b: delib[b] for b in budgets if b in delib}
    if not o or not d:
        return {}
    best_budget = max(o, key=lambda b: (o[b], -b))
    out = {"oracle_best": o[best_budget], "oracle_best_budget": best_budget}
    reach = _reach(d, o[best_budget])
    if reach is not None:
        grid, interpolated = reach
        out.update(
            delib_budget=grid,
            raw=best_budget / grid,
            corrected=best_budget / grid / DEPTH_CORRECTION,
            delib_budget_interpolated=interpolated,
            raw_interpolated=best_budget / interpolated,
            corrected_interpolated=best_budget / interpolated / DEPTH_CORRECTION,
        )
    return out


def ratios(results: Results) -> dict:
    """The paper's budget ratios, from our cells: peak matching (on every budget run, and on the paper's own grid
    up to its largest budget) and the success ratio at 10 rollouts with the successes it rests on."""
    delib, oracle = paired_means(results)
    if not delib or not oracle:
        return {}
    budgets = sorted(set(delib) & set(oracle))
    out = _matching(delib, oracle, budgets)
    paper_grid = [b for b in budgets if b <= max(PAPER["budgets"])]
    if paper_grid and paper_grid != budgets:
        out["paper_grid"] = _matching(delib, oracle, paper_grid)
    if 10 in delib and 10 in oracle:
        out["at10"] = delib[10] / oracle[10] if oracle[10] > 0 else None  # undefined: the oracle scores 0
        out["at10_values"] = (delib[10], oracle[10])
        out["at10_successes"] = {a: successes(results, a, 10) for a in ("deliberative", "oracle")}
    return out


def successes(results: Results, agent: str, budget: int) -> tuple[int, int]:
    """(successful episodes, episodes) over ``agent``'s depth-3 cells at ``budget``."""
    cells = [
        (r["success"], r.get("n_episodes", r["cell"].get("n_episodes", 0)))
        for r in results.records
        if r["cell"]["experiment"] == "budget" and r["cell"]["agent"] == agent and r["cell"]["budget"] == budget
    ]
    return int(round(sum(s * n for s, n in cells))), sum(n for _, n in cells)


def matching_text(r: dict, lead: str) -> str:
    """How many rollouts the deliberative agent needs for the oracle's best, on the grid and interpolated."""
    return (
        f"{lead}The deliberative agent comes within {REACH_TOLERANCE} of it at {r['delib_budget']} rollouts on the "
        f"grid, {r['delib_budget_interpolated']:.1f} interpolated in log rollouts: a factor of {r['raw']:.1f} "
        f"({r['raw_interpolated']:.1f} interpolated) in raw rollouts (paper {PAPER['ratios']['raw']}), "
        f"{r['corrected']:.1f} ({r['corrected_interpolated']:.1f}) after dividing out the {DEPTH_CORRECTION:.2f} "
        f"depth accounting (paper {PAPER['ratios']['corrected']})."
    )


def table3(results: Results) -> tuple[str, dict]:
    header = ("rollouts", "Delib.", "paper", "Oracle", "paper", "Reactive", "paper", "Δ delib−oracle", "paper")
    rows, aggregates = [], {}
    k = BUDGET_DEPTH
    for b in results.budgets("budget"):
        est = {a: estimate(results.units("budget", a, k, b).values()) for a in AGENTS}
        d = diff(*results.paired(("budget", "deliberative", k, b), ("budget", "oracle", k, b)))
        i = PAPER["budgets"].index(b) if b in PAPER["budgets"] else None
        ours = (fmt(est["deliberative"]), fmt(est["oracle"]), fmt(est["reactive"]), fmt(d, True))
        theirs = (paper_value(PAPER[c], i) for c in ("deliberative", "oracle", "reactive", "delib-oracle"))
        rows.append((b, *beside_paper(ours, theirs)))
        aggregates[f"n{b}"] = {**{a: e and e.to_dict() for a, e in est.items()}, "delib-oracle": d and d.to_dict()}
    lines = [markdown_table(header, rows)]
    if results.has("budget"):
        lines += ["", "; ".join(f"{a}: {results.coverage('budget', a)}" for a in AGENTS) + "."]
    r = ratios(results)
    if r:
        lines += [
            "",
            f"On the arms both agents have at each budget, the oracle's best mean is {r['oracle_best']:.3f}, "
            f"at {r['oracle_best_budget']} rollouts.",
        ]
        lines += [matching_text(r, "")] if "raw" in r else ["The deliberative agent reaches it at no tested budget."]
        if r.get("paper_grid"):
            g = r["paper_grid"]
            lines.append(
                f"On the paper's grid alone (up to {max(PAPER['budgets'])} rollouts) the oracle's best is "
                f"{g['oracle_best']:.3f}, at {g['oracle_best_budget']} rollouts. "
                + (matching_text(g, "") if "raw" in g else "The deliberative agent reaches it at no budget there.")
            )
        if "at10" in r:
            lines.append(
                f"At 10 rollouts: deliberative {r['at10_values'][0]:.3f} vs oracle {r['at10_values'][1]:.3f}, "
                + (
                    f"a success ratio of {r['at10']:.1f}"
                    if r["at10"] is not None
                    else "no success ratio, since the oracle scores 0"
                )
                + f" (paper 0.444 / 0.047 = {PAPER['ratios']['at10']}); it rests on "
                + " and ".join(
                    f"{n:,} {a} successes in {total:,} episodes" for a, (n, total) in r["at10_successes"].items()
                )
                + "."
            )
        aggregates["ratios"] = r
    return "\n".join(lines), aggregates


FLOOR = 0.05  # success at most this is the floor: a gap between two agents there says nothing of catching up


def catch_up_readings(agg: dict, budgets: list[int]) -> list[str]:
    """Whether the oracle-flat agent catches up, read only at budgets where either agent is off the floor
    (:data:`FLOOR`), and only where the deliberative − oracle CI lies inside ``± CONTROL_MARGIN``."""
    swept = [b for b in budgets if agg[f"n{b}"].get("delib-oracle") and agg[f"n{b}"].get("oracle")]
    off = [b for b in swept if max(mean(agg[f"n{b}"].get("deliberative")) or 0, mean(agg[f"n{b}"]["oracle"])) > FLOOR]
    floor = [b for b in swept if b not in off]
    lines = []
    caught = [b for b in off if equivalence(agg[f"n{b}"]["delib-oracle"], CONTROL_MARGIN) == EQUIVALENT]
    if caught:
        lines.append(
            f"The oracle-flat agent catches up at {caught[0]} rollouts: deliberative − oracle "
            f"{est(agg[f'n{caught[0]}']['delib-oracle'], True)}, its CI inside ±{CONTROL_MARGIN} (paper: at "
            f"{PAPER['budgets'][-1]})."
        )
    elif off:
        last = off[-1]
        lines.append(
            f"The oracle-flat agent does not catch up at any budget off the floor ({', '.join(map(str, off))} "
            f"rollouts): at {last}, deliberative − oracle is {est(agg[f'n{last}']['delib-oracle'], True)} (paper: "
            f"it catches up at {PAPER['budgets'][-1]})."
        )
    if floor:
        lines.append(
            f"At {', '.join(map(str, floor))} rollouts both agents sit at the floor (success ≤ {FLOOR}), where a gap "
            "cannot show catching up."
        )
    return lines


def findings(results: Results, agg: dict) -> Finding | None:
    """Table 3's section of ``REPORT.md``."""
    grid = [b for b in PAPER["budgets"] if f"n{b}" in agg and agg[f"n{b}"].get("deliberative")]
    if not grid:
        return None
    at = lambda agent, b: mean(agg[f"n{b}"].get(agent))  # noqa: E731
    paper = {a: [PAPER[a][PAPER["budgets"].index(b)] for b in grid] for a in ("deliberative", "oracle")}
    claim = (
        f"At K = {BUDGET_DEPTH}, over {', '.join(map(str, grid))} expert rollouts, the deliberative agent reaches "
        f"{series(paper['deliberative'])} and the oracle-flat agent {series(paper['oracle'])}: the plan-plus-skill "
        f"agent needs {PAPER['ratios']['raw']} times fewer rollouts for the oracle's best "
        f"({PAPER['ratios']['corrected']} after the depth accounting), and is {PAPER['ratios']['at10']} times as "
        "successful at 10."
    )
    ours = (
        f"Deliberative {series([at('deliberative', b) for b in grid])}, oracle-flat "
        f"{series([at('oracle', b) for b in grid])}, reactive {series([at('reactive', b) for b in grid])}."
    )
    beyond = [b for b in results.budgets("budget") if b > max(PAPER["budgets"]) and f"n{b}" in agg]
    if beyond:
        ours += (
            f" Past the paper's grid, at {', '.join(map(str, beyond))} rollouts: deliberative "
            f"{series([at('deliberative', b) for b in beyond])}, oracle-flat "
            f"{series([at('oracle', b) for b in beyond])}."
        )
    r = agg.get("ratios", {})
    readings = []
    g = r.get("paper_grid", r)
    if "raw" in g:
        readings.append(
            f"On the paper's grid the deliberative agent needs {g['raw']:.1f} times fewer rollouts "
            f"({g['raw_interpolated']:.1f} interpolated in log rollouts; {g['corrected']:.1f} after the depth "
            f"accounting) for the oracle's best there, {g['oracle_best']:.3f}."
        )
    if "paper_grid" in r and "raw" in r:
        readings.append(
            f"The oracle-flat agent keeps learning past that grid: its best is {r['oracle_best']:.3f} at "
            f"{r['oracle_best_budget']} rollouts, which the deliberative agent reaches within {REACH_TOLERANCE} at "
            f"{r['delib_budget']} ({r['raw']:.1f} times fewer)."
        )
    readings += catch_up_readings(agg, [b for b in results.budgets("budget") if f"n{b}" in agg])
    if r.get("at10") is not None:
        (nd, total_d), (no, total_o) = r["at10_successes"]["deliberative"], r["at10_successes"]["oracle"]
        readings.append(
            f"At 10 rollouts the success ratio is {r['at10']:.1f}, resting on {no} oracle successes in {total_o:,} "
            f"episodes (deliberative {nd} in {total_d:,}): a ratio of small counts."
        )
    return Finding(claim, ours, " ".join(readings), differs=tuple(budget_differs(agg, grid)))


def budget_differs(agg: dict, grid: list[int]) -> list[str]:
    """Table 3's claims our sweep reverses: the deliberative lead at the smallest budget, and the catch-up at 100."""
    lines = []
    first = grid[0]
    gap = agg[f"n{first}"].get("delib-oracle")
    paper_gap = PAPER["deliberative"][0] - PAPER["oracle"][0]
    if gap and paper_gap > CONTROL_MARGIN and not (excludes_zero(gap) and gap["mean"] > 0):
        floor = max(mean(agg[f"n{first}"].get("deliberative")) or 0, mean(agg[f"n{first}"].get("oracle")) or 0)
        lines.append(
            f"The lead at {first} rollouts: the paper's deliberative agent leads the oracle-flat one by "
            f"{paper_gap:+.3f}; ours, deliberative − oracle {est(gap, True)}, has no clear lead. "
            + (
                f"Measured beside it: both of ours sit at the floor there (success ≤ {FLOOR}), so no agent learns "
                f"from {first} rollouts."
                if floor <= FLOOR
                else "Not explained."
            )
        )
    last = PAPER["budgets"][-1]
    at_last = agg.get(f"n{last}", {}).get("delib-oracle")
    if at_last and equivalence(at_last, CONTROL_MARGIN) == DIFFERENT:
        later = sorted(
            int(k[1:])
            for k in agg
            if k.startswith("n")
            and int(k[1:]) > last
            and agg[k].get("delib-oracle")
            and equivalence(agg[k]["delib-oracle"], CONTROL_MARGIN) == EQUIVALENT
        )
        lines.append(
            f"The catch-up at {last} rollouts: the paper's oracle-flat agent catches up there; ours does not, "
            f"deliberative − oracle {est(at_last, True)}, its CI excluding 0. "
            + (
                f"Measured beside it: ours catches up at {later[0]} rollouts (CI inside ±{CONTROL_MARGIN})."
                if later
                else "Not explained."
            )
        )
    return lines


def fig2(results: Results):
    import matplotlib.pyplot as plt  # lazy: loads matplotlib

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
        ours = f"our oracle's best ({best_oracle:.3f})"
        ax.axhline(best_oracle, color="tab:green", linestyle="--", linewidth=1, label=ours)
        paper_best = max(PAPER["oracle"])
        ax.axhline(
            paper_best, color="tab:green", linestyle=":", linewidth=1, label=f"the paper's oracle best ({paper_best})"
        )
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
    findings=findings,
)
