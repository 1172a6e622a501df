"""RL that learns on the suite: the shipped RL Zoo settings against stated targets (beyond the paper).

Each run trains one learner from ``hyperparams/<algo>.yml`` exactly as
:func:`policies.zoo.make_learner` builds it (the settings
``benchmarks/rl_search.py`` chose on validation episodes), on the cell's arm,
depth and seed, in the cell's target regime. Along the way it records

* a learning curve: success on ``N_VALIDATION`` validation episodes every
  ``budget / N_CURVE`` env steps (:data:`~benchmarks.experiments.rl.RL_VAL_SEED`, never a test seed);
* success on the cell's held-out test episodes (the protocol's: seed
  ``EVAL_SEED_BASE + seed``) at each budget of its grid, the last of which is the
  cell's ``success``.

The targets, over three seeds on the profile's first three arms:

* ``ppo_hint`` (PPO on ``Hint``): K = 1 >= 0.95 within 200k env steps; K = 2 >= 0.9
  within 1M, at the smallest budget of the grid 0.25M / 0.5M / 1M; K = 3 and 4 at
  their own smallest budgets of that grid;
* the off-policy learner with HER on the goal view (the bare ids, their ``sparse``
  reward): K = 1 >= 0.9 within 100k env steps (grid 25k / 50k / 100k); K = 2 >= 0.8
  within 300k (grid 75k / 150k / 300k).

A target is met at the smallest budget of its grid where the runs' mean
*validation* success reaches it; the test success there is what the table
reports (validation chooses, test reports).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from benchmarks.experiments.base import Experiment, make_cell
from benchmarks.experiments.rl import run_units, scored_run, steps_label, steps_to
from benchmarks.narrative import Finding, est
from benchmarks.results import Results, estimate, fmt
from seqreach_gym.keys import TaskKey

N_ARMS = 3
N_CURVE = 20
N_VALIDATION = 20
LEVELS = (0.8, 0.9)  # the validation levels whose first crossing the table reports
OFF_POLICY = "sac"  # the search's choice (results/rl-search/search.md)
# agent: (Zoo algo, view (None: the goal view), {depth: (budget grid, target)})
AGENTS = {
    "ppo_hint": (
        "ppo",
        "Hint",
        {1: ((50_000, 100_000, 200_000), 0.95), **{k: ((250_000, 500_000, 1_000_000), 0.9) for k in (2, 3, 4)}},
    ),
    f"{OFF_POLICY}_her": (
        OFF_POLICY,
        None,
        {1: ((25_000, 50_000, 100_000), 0.9), 2: ((75_000, 150_000, 300_000), 0.8)},
    ),
}


def grid(agent: str, depth: int) -> tuple[tuple[int, ...], float]:
    return AGENTS[agent][2][depth]


def cell_grid(cell) -> tuple[int, ...]:
    """The cell's grid: :func:`grid`'s budgets, scaled down as the cell's budget is (``--rl-scale``)."""
    budgets, _ = grid(cell.agent, cell.depth)
    return tuple(max(1, b * cell.budget // budgets[-1]) for b in budgets)


def compute(runner, cell, config) -> dict:
    import torch as th  # lazy: loads torch

    from policies.zoo import make_learner  # lazy: loads torch

    th.manual_seed(cell.seed)
    algo, view, _ = AGENTS[cell.agent]
    budgets = cell_grid(cell)
    key = TaskKey(cell.arm, cell.depth, view)
    learner = make_learner(algo, key, seed=cell.seed, env_kwargs={"target_sampling": cell.regime})
    record = scored_run(learner, key, cell, n_curve=N_CURVE, n_validation=N_VALIDATION, tests=budgets)
    record["grid"] = record.pop("tests")  # test success at each budget of the cell's grid
    return record


class Cellish(NamedTuple):
    """What :func:`cell_grid` reads of a cell, for a record's cell dict."""

    agent: str
    depth: int
    budget: int


def cells(profile):
    for seed in profile.seeds:
        for arm in profile.arms[:N_ARMS]:
            for agent, (_, _, depths) in AGENTS.items():
                for depth in profile.depths:
                    if depth in depths:
                        yield make_cell(
                            profile,
                            "rl_targets",
                            agent,
                            arm,
                            depth,
                            seed,
                            max(1, grid(agent, depth)[0][-1] // profile.rl_scale),
                        )


def _all_records(results: Results, agent: str, depth: int) -> list[dict]:
    return [
        r
        for r in results.records
        if r["cell"]["experiment"] == "rl_targets" and r["cell"]["agent"] == agent and r["cell"]["depth"] == depth
    ]


def rows_records(results: Results, agent: str, depth: int) -> list[dict]:
    """The runs a row rests on: those of the largest budget recorded for ``agent`` at ``depth`` (one grid per row,
    read as the runs recorded it, :func:`record_grid`)."""
    records = _all_records(results, agent, depth)
    if not records:
        return []
    top = max(r["cell"]["budget"] for r in records)
    return [r for r in records if r["cell"]["budget"] == top]


def record_grid(records: list[dict]) -> tuple[int, ...]:
    """The budgets the runs were scored at (their own grid, as recorded: a checkpoint's true step count)."""
    return tuple(int(steps) for steps, _ in records[0]["grid"])


def validation_at(record: dict, budget: int) -> float | None:
    """A run's validation success at ``budget`` env steps: its curve's first point on or past it (None: the curve
    stops short of it). The grid's budgets are points of every curve (:func:`~benchmarks.experiments.rl.scored_run`)."""
    return next((float(value) for steps, value in record["curve"] if steps >= budget), None)


def smallest_budget(records: list[dict], budgets, target: float) -> int | None:
    """The smallest grid budget at which the runs' mean *validation* success reaches ``target`` (None: none does).

    Validation episodes (:data:`~benchmarks.experiments.rl.RL_VAL_SEED`) choose the budget, and every budget derived
    from it (``--rl-gap-steps``); the held-out test episodes are only reported at it, never read to pick it."""
    for budget in budgets:
        values = [validation_at(r, budget) for r in records]
        if values and None not in values and _reaches(float(np.mean(values)), target):
            return budget
    return None


def _reaches(mean: float, target: float) -> bool:
    """``mean >= target``, a mean of success fractions that equals the target in exact arithmetic included."""
    return mean >= target or math.isclose(mean, target, rel_tol=1e-12)


def table(results: Results) -> tuple[str, dict]:
    lines = [
        "| agent | K | runs | validation success (mean) at each budget of the grid | test success at each budget | "
        "target | smallest budget meeting it on validation | validation env steps to 0.8 / 0.9 (median over runs) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    aggregates = {}
    for agent in AGENTS:
        for depth in AGENTS[agent][2]:
            records = rows_records(results, agent, depth)
            if not records:
                if results.has("rl_targets"):  # a partial run says what it lacks
                    lines.append(f"| {agent} | {depth} | 0 | not run yet | | {grid(agent, depth)[1]} | | |")
                continue
            _, target = grid(agent, depth)
            budgets = record_grid(records)
            at, val = [], []
            for i, budget in enumerate(budgets):
                on_validation = [validation_at(r, budget) for r in records]
                if None not in on_validation:
                    val.append(f"{steps_label(budget)}: {np.mean(on_validation):.3f}")
                    aggregates[f"{agent}/K{depth}/{budget}/validation"] = float(np.mean(on_validation))
                values = [r["grid"][i][1] for r in records if len(r["grid"]) > i]
                e = estimate(values)
                at.append(f"{steps_label(budget)}: {fmt(e)}")
                aggregates[f"{agent}/K{depth}/{budget}"] = e and e.to_dict()
            best = smallest_budget(records, budgets, target)
            medians = []
            for level in LEVELS:
                reached = [steps_to(r["curve"], level) for r in records]
                done = [s for s in reached if s is not None]
                aggregates[f"{agent}/K{depth}/steps_to_{level}"] = (
                    int(np.median(done)) if len(done) == len(reached) else None
                )
                medians.append(
                    steps_label(int(np.median(done)))
                    if len(done) == len(reached)
                    else f"{len(done)} of {len(reached)} runs reach it"
                )
            aggregates[f"{agent}/K{depth}/smallest_budget"] = best
            lines.append(
                f"| {agent} | {depth} | {run_units(records)} | {'; '.join(val)} | {'; '.join(at)} | "
                f"{target} | {steps_label(best) if best else 'not met'} | {' / '.join(medians)} |"
            )
    lines += [
        "",
        f"Validation: {N_VALIDATION} episodes per run, never the test seeds; test: each run's held-out episodes, "
        "CIs bootstrap over runs (arm x seed). A target is met at the smallest budget where the runs' mean "
        "validation success reaches it; the test success there is reported, never read to choose it. "
        "Curves: fig_rl_targets.png (validation episodes).",
    ]
    return "\n".join(lines), aggregates


def findings(results: Results, agg: dict) -> Finding | None:
    """The RL targets' section of ``REPORT.md``: each target, met or not, at the smallest budget of its grid."""
    rows, missing, partial = [], [], []
    seeds = {r["cell"]["seed"] for r in results.records if r["cell"]["experiment"] == "rl_targets"}
    arms = {r["cell"]["arm"] for r in results.records if r["cell"]["experiment"] == "rl_targets"}
    expected = min(N_ARMS, len(arms)) * len(seeds)  # the runs a target rests on: the run's arms x seeds
    for agent, (_, _, depths) in AGENTS.items():
        for depth, (_, target) in depths.items():
            records = rows_records(results, agent, depth)
            if not records:
                missing.append(f"{agent} at K = {depth}")
                continue
            if len(records) < expected:  # a target is read on all of its runs, never on the first ones in
                partial.append(f"{agent} at K = {depth} ({len(records)} of {expected} runs so far)")
            scaled = record_grid(records)
            best = agg.get(f"{agent}/K{depth}/smallest_budget")
            last = agg.get(f"{agent}/K{depth}/{scaled[-1]}")
            to = agg.get(f"{agent}/K{depth}/steps_to_0.9")
            verdict = "met" if len(records) >= expected else "reached so far"
            rows.append(
                f"{agent} at K = {depth}, runs {run_units(records)}: "
                + (
                    f"target {target} {verdict} on validation at {steps_label(best)} env steps (test there: "
                    f"{est(agg.get(f'{agent}/K{depth}/{best}'))})"
                    if best
                    else f"target {target} not met within {steps_label(scaled[-1])} ({est(last)} there)"
                )
                + (f", 0.9 on validation at {steps_label(to)} (median)" if to else "")
            )
    if not rows:
        return None
    met = sum("met on validation at" in r for r in rows)
    targets = "; ".join(
        f"{agent} ≥ {target} at K = {depth} within {steps_label(budgets[-1])} env steps"
        for agent, (_, _, depths) in AGENTS.items()
        for depth, (budgets, target) in depths.items()
    )
    return Finding(
        f"Not in the paper (beyond it): the suite's shipped RL settings must learn, against targets fixed before the "
        f"runs, over 3 seeds on the first {N_ARMS} source arms: {targets}.",
        "; ".join(rows) + ".",
        f"{met} of {len(rows) - len(partial)} targets with all their runs are met, with the shipped `hyperparams/` "
        "settings" + (f"; {len(partial)} {'is' if len(partial) == 1 else 'are'} not read yet." if partial else "."),
        tuple(
            note
            for note in (
                f"Runs still to come: {', '.join(partial)}." if partial else None,
                f"Not run yet: {', '.join(missing)}." if missing else None,
            )
            if note
        ),
    )


def fig_rl_targets(results: Results):
    import matplotlib.pyplot as plt  # lazy: loads matplotlib

    panels = [(a, k) for a in AGENTS for k in AGENTS[a][2] if rows_records(results, a, k)]
    if not panels:
        return None
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.6), squeeze=False)
    for ax, (agent, depth) in zip(axes[0], panels, strict=True):
        records = rows_records(results, agent, depth)
        for r in records:
            steps, values = np.array(r["curve"]).T
            ax.plot(steps, values, color="tab:gray", alpha=0.35, linewidth=0.8)
        n = min(len(r["curve"]) for r in records)
        steps = np.array(records[0]["curve"])[:n, 0]
        ax.plot(
            steps,
            np.mean([np.array(r["curve"])[:n, 1] for r in records], axis=0),
            color="tab:blue",
            label="validation, mean",
        )
        _, target = grid(agent, depth)
        budgets = record_grid(records)
        for i, budget in enumerate(budgets):
            values = [r["grid"][i][1] for r in records if len(r["grid"]) > i]
            if values:
                ax.errorbar(
                    [budget],
                    [np.mean(values)],
                    yerr=[[np.mean(values) - min(values)], [max(values) - np.mean(values)]],
                    fmt="s",
                    color="tab:green",
                    capsize=3,
                    label="test (range over runs)" if i == 0 else None,
                )
        ax.axhline(target, color="black", linestyle=":", linewidth=0.8, label=f"target {target}")
        ax.set(title=f"{agent}, K = {depth}", xlabel="env steps", ylim=(-0.02, 1.02))
        ax.xaxis.set_major_formatter(plt.FuncFormatter(lambda x, _: steps_label(int(x))))
        ax.legend(fontsize=7, loc="lower right")
    axes[0][0].set_ylabel("success")
    fig.text(
        0.01,
        0.005,
        "Gray: each run's validation curve; blue: their mean; green: test success at the grid's budgets.",
        fontsize=7,
    )
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return fig


RL_TARGETS = Experiment(
    name="rl_targets",
    title="RL that learns: the shipped settings against their targets (beyond the paper)",
    builders={agent: None for agent in AGENTS},
    cells=cells,
    table=table,
    figures={"fig_rl_targets.png": fig_rl_targets},
    run_order=12,
    compute=compute,
    findings=findings,
    budget_unit="env steps per RL run (the last of its grid)",
)
