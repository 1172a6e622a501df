"""The recurrent gap, answered with RL that learns (beyond the paper; it leaves this route untested, §6).

"A recurrent policy trained by reinforcement learning could in principle
recover progress tracking through exploration." The ``rl`` record asked this
at 100k env steps on a reward that paid agents never to finish, where nothing
learned, the informed control included. This experiment asks it with the
shipped RL Zoo settings, each chosen by the same search on validation episodes
(``benchmarks/rl_search.py``: ``hyperparams/ppo.yml``, ``ppo_lstm.yml``,
``ppo_framestack.yml``; the ``dense`` reward, ``VecNormalize``), at
``--rl-gap-steps``: :data:`BUDGET_MULTIPLE` times the budget where PPO on ``Hint``
meets its K = 2 target in ``rl_targets`` on validation (a test holds the two
equal to the committed rows):

* ``rppo_scratch``: RecurrentPPO (``ppo_lstm.yml``) on ``NoHint``;
* ``rppo_bc``: RecurrentPPO warm-started from the sequence-BC LSTM (the runner's
  100 demos of the cell's seed). Its encoder normalizes with the demos'
  statistics, so ``VecNormalize`` normalizes rewards only;
* ``ppo_stack``: feed-forward PPO on the last four ``NoHint`` observations
  (``ppo_framestack.yml``), the cheapest memory there is;
* ``ppo_nohint``: feed-forward PPO on ``NoHint``, the memoryless control;
* ``ppo_hint``: feed-forward PPO on ``Hint``, the informed control.

All of them run at K = 2 on the first :data:`N_ARMS` source arms; the agents of
:data:`K3_AGENTS` also at K = 3 (the recurrent variant of the higher mean
validation success at the end of the K = 2 runs, with its controls, named there
once those runs are in). Each run records validation success every tenth of its
budget, and test success and the first-subgoal rate (episodes that reach at
least the first target: the reach, before any sequencing) on the protocol's
held-out episodes at a quarter, a half and all of it. Units are runs (arm x
seed); gaps pair runs of the same arm and seed, which are scored on the same
test episodes. A summary may still hold runs of an earlier, shorter budget: the
tables read the largest budget recorded at each depth.

The rule, fixed before the runs (:func:`answer`): a recurrent variant recovers
progress tracking where its gap to PPO-NoHint excludes zero upwards and its gap
to PPO-Hint does not exclude zero downwards; in part where only the first
holds; not where the first does not hold.
"""

from __future__ import annotations

import numpy as np

from benchmarks.experiments import rl_targets
from benchmarks.experiments.base import Experiment, make_cell
from benchmarks.experiments.rl import run_units, scored_run, sequence_bc, steps_label, steps_to
from benchmarks.narrative import Finding, est
from benchmarks.results import Results, estimate, fmt, markdown_table
from benchmarks.stats import paired_difference
from seqreach_gym.keys import TaskKey

DEPTHS = (2, 3)
N_ARMS = 3
BUDGET_MULTIPLE = 4  # --rl-gap-steps over the informed control's K = 2 budget (rl_targets, on validation)
# The agents that also run at K = 3: none until the K = 2 runs name the better recurrent variant (see the docstring).
K3_AGENTS: tuple[str, ...] = ()
N_CURVE = 10
N_VALIDATION = 20
TEST_FRACTIONS = (4, 2, 1)  # test success at budget / 4, budget / 2 and the budget
LEVEL = 0.8  # the validation level whose steps the budget multiple compares
# agent: (Zoo algo, view, hyperparameter file (None: the algo's own))
AGENTS = {
    "rppo_scratch": ("ppo_lstm", "NoHint", None),
    "rppo_bc": ("ppo_lstm", "NoHint", None),
    "ppo_stack": ("ppo", "NoHint", "ppo_framestack.yml"),
    "ppo_nohint": ("ppo", "NoHint", None),
    "ppo_hint": ("ppo", "Hint", None),
}
MEMORIES = ("rppo_scratch", "rppo_bc", "ppo_stack")  # the agents with memory, each read against both controls
GAPS = tuple((a, b) for a in MEMORIES for b in ("ppo_hint", "ppo_nohint"))
STYLES = {
    "rppo_scratch": "tab:purple",
    "rppo_bc": "tab:red",
    "ppo_stack": "tab:orange",
    "ppo_nohint": "tab:gray",
    "ppo_hint": "tab:green",
}


def compute(runner, cell, config) -> dict:
    import torch as th  # lazy: loads torch

    from policies.recurrent import lstm_policy_kwargs  # lazy: loads torch
    from policies.zoo import make_learner  # lazy: loads torch

    th.manual_seed(cell.seed)
    from policies.zoo import HYPERPARAMS  # lazy: loads torch

    algo, view, file = AGENTS[cell.agent]
    key = TaskKey(cell.arm, cell.depth, view)
    overrides, bc = {}, None
    if cell.agent == "rppo_bc":
        bc = sequence_bc(runner, cell, key, config)
        overrides = {"policy_kwargs": lstm_policy_kwargs(bc.hidden_size), "normalize": {"norm_obs": False}}
    path = HYPERPARAMS / file if file else None
    learner = make_learner(
        algo, key, seed=cell.seed, path=path, env_kwargs={"target_sampling": cell.regime}, **overrides
    )
    if bc is not None:
        learner.model.policy.load_state_dict(bc.module.state_dict())
    return scored_run(
        learner,
        key,
        cell,
        n_curve=N_CURVE,
        n_validation=N_VALIDATION,
        tests={max(1, cell.budget // f) for f in TEST_FRACTIONS},
    )


def cells(profile):
    budget = max(1, profile.rl_gap_steps // profile.rl_scale)
    for seed in profile.seeds:
        for arm in profile.arms[:N_ARMS]:
            for agent in AGENTS:
                for depth in DEPTHS:
                    if depth == 2 or agent in K3_AGENTS:
                        yield make_cell(profile, "rl_gap", agent, arm, depth, seed, budget)


def _budget(results: Results, depth: int) -> int | None:
    """The largest budget of the runs recorded at ``depth`` (the one the tables read)."""
    budgets = [
        r["cell"]["budget"]
        for r in results.records
        if r["cell"]["experiment"] == "rl_gap" and r["cell"]["depth"] == depth
    ]
    return max(budgets, default=None)


def _runs(results: Results, agent: str, depth: int) -> dict[tuple[str, int], dict]:
    """``agent``'s runs at ``depth`` and at the depth's largest recorded budget, by (arm, seed)."""
    budget = _budget(results, depth)
    return {
        (r["cell"]["arm"], r["cell"]["seed"]): r
        for r in results.records
        if r["cell"]["experiment"] == "rl_gap"
        and r["cell"]["agent"] == agent
        and r["cell"]["depth"] == depth
        and r["cell"]["budget"] == budget
    }


def first_subgoal(record: dict) -> float:
    """The share of a run's test episodes (at its whole budget) that reach at least the first target."""
    return float(np.mean(np.asarray(record["episodes"]["subgoals_reached"]) >= 1))


def gap(results: Results, a: str, b: str, depth: int):
    """``a - b`` over the runs both have (same arm and seed: the same test episodes), with its bootstrap CI."""
    ra, rb = _runs(results, a, depth), _runs(results, b, depth)
    common = sorted(set(ra) & set(rb))
    if not common:
        return None
    return paired_difference([ra[u]["success"] for u in common], [rb[u]["success"] for u in common])


def budget_multiple(results: Results, agent: str, depth: int) -> str:
    """How many times the informed control's env steps to :data:`LEVEL` on validation ``agent`` needs, as a phrase."""
    control = [steps_to(r["curve"], LEVEL) for r in _runs(results, "ppo_hint", depth).values()]
    mine = list(_runs(results, agent, depth).values())
    if not mine:
        return "n/a (no runs yet)"
    if not control or any(s is None for s in control):
        return (
            f"has no budget multiple to state: the informed control does not reach {LEVEL} on validation in every run"
        )
    reference = float(np.median(control))
    reached = [steps_to(r["curve"], LEVEL) for r in mine]
    if all(s is not None for s in reached):
        return (
            f"needs {np.median(reached) / reference:.1f}x the informed control's env steps to reach {LEVEL} (medians)"
        )
    budget = max(r["cell"]["budget"] for r in mine)
    return (
        f"would need more than {budget / reference:.1f}x the informed control's env steps to reach {LEVEL} "
        f"({sum(s is None for s in reached)} of {len(reached)} runs never do)"
    )


def answer(results: Results, depth: int) -> str:
    """The one-paragraph answer, read off the gaps by a fixed rule."""
    runs = _runs(results, "ppo_hint", depth)
    if not runs:
        return ""
    budget = steps_label(max(r["cell"]["budget"] for r in runs.values()))
    parts = []
    for agent in MEMORIES:
        to_hint, to_nohint = gap(results, agent, "ppo_hint", depth), gap(results, agent, "ppo_nohint", depth)
        if to_hint is None or to_nohint is None:
            continue
        if to_nohint.low > 0 and to_hint.high >= 0:
            verdict = "recovers progress tracking: it beats the memoryless control and does not trail the informed one"
        elif to_nohint.low > 0:
            verdict = "recovers it in part: it beats the memoryless control but trails the informed one"
        else:
            verdict = "does not recover it: it does not beat the memoryless control"
        parts.append(
            f"{agent} {verdict} (vs PPO-Hint {fmt(to_hint, signed=True)}, vs PPO-NoHint "
            f"{fmt(to_nohint, signed=True)}); on validation it {budget_multiple(results, agent, depth)}"
        )
    if not parts:
        return ""
    arms = sorted({arm for arm, _ in runs})
    return (
        f"**The answer at K = {depth}, {budget} env steps per run.** " + "; ".join(parts) + ". "
        f"Its scope: K = {depth}, arms {', '.join(arms)}, {len(runs)} runs of each agent, "
        f"{scope_budget(results, max(r['cell']['budget'] for r in runs.values()))}. "
        "The rule, fixed before the runs: recovers where the gap to PPO-NoHint excludes zero upwards and the gap to "
        "PPO-Hint does not exclude zero downwards; in part where only the first holds."
    )


def scope_budget(results: Results, budget: int) -> str:
    """``budget`` as a multiple of the informed control's K = 2 budget in ``rl_targets`` (read on validation),
    where the results hold those runs."""
    records = rl_targets.rows_records(results, "ppo_hint", 2)
    target = rl_targets.grid("ppo_hint", 2)[1]
    informed = records and rl_targets.smallest_budget(records, rl_targets.record_grid(records), target)
    if not informed:
        return f"{steps_label(budget)} env steps a run"
    return (
        f"{steps_label(budget)} env steps a run, {budget / informed:g}x the {steps_label(informed)} at which PPO on "
        "Hint meets its K = 2 target on validation"
    )


def table(results: Results) -> tuple[str, dict]:
    lines, aggregates = [], {}
    for depth in DEPTHS:
        if not any(_runs(results, a, depth) for a in AGENTS):
            continue
        rows = []
        for agent, (_, view, _) in AGENTS.items():
            runs = _runs(results, agent, depth)
            if not runs:
                continue
            e = estimate(r["success"] for r in runs.values())
            first = estimate(first_subgoal(r) for r in runs.values())
            arms = sorted({arm for arm, _ in runs})
            per_arm = ", ".join(
                f"{arm} {np.mean([r['success'] for (a, _), r in runs.items() if a == arm]):.3f}" for arm in arms
            )
            rows.append((agent, view, run_units(list(runs.values())), fmt(first), fmt(e), per_arm))
            aggregates[f"{agent}/K{depth}"] = e and e.to_dict()
            aggregates[f"{agent}/K{depth}/first_subgoal"] = first and first.to_dict()
        gaps = []
        for a, b in GAPS:
            g = gap(results, a, b, depth)
            aggregates[f"{a}-{b}/K{depth}"] = g and g.to_dict()
            gaps.append(
                (f"{a} − {b}", fmt(g, signed=True), budget_multiple(results, a, depth) if b == "ppo_hint" else "")
            )
        steps = f"the first agent's env steps to {LEVEL} on validation, against PPO-Hint's"
        budget = _budget(results, depth)
        lines += [
            f"K = {depth}, {steps_label(budget)} env steps a run:",
            "",
            markdown_table(
                ("agent", "view", "runs", "first subgoal reached", "test success (all K)", "success per arm"), rows
            ),
            "",
            "Per run (arm, seed: first subgoal / full success on the test episodes):",
            "",
            markdown_table(
                ("agent", "runs"),
                [
                    (
                        agent,
                        "; ".join(
                            f"{arm} s{seed}: {first_subgoal(r):.2f} / {r['success']:.2f}"
                            for (arm, seed), r in sorted(_runs(results, agent, depth).items())
                        ),
                    )
                    for agent in AGENTS
                    if _runs(results, agent, depth)
                ],
            ),
            "",
            markdown_table(("paired gap", "mean [95% CI]", steps), gaps),
            "",
            answer(results, depth),
            "",
        ]
    lines += [
        "Success on the held-out test episodes at the run's whole budget; CIs bootstrap over runs (arm x seed), "
        "gaps over runs paired by arm and seed. Learning curves: fig_rl.png."
    ]
    return "\n".join(lines), aggregates


def findings(results: Results, agg: dict) -> Finding | None:
    """The recurrent gap's section of ``REPORT.md``: the rule-read answer of :func:`answer`, per depth."""
    depths = [d for d in DEPTHS if agg.get(f"ppo_hint/K{d}")]
    if not depths:
        return None
    k = depths[0]
    runs = _runs(results, "ppo_hint", k)
    arms = sorted({arm for arm, _ in runs})
    budget = steps_label(max(r["cell"]["budget"] for r in runs.values()))
    ours = (
        f"At K = {k}, {budget} env steps a run, on {', '.join(arms)} (test success over arm × seed runs): "
        + ", ".join(f"{a} {est(agg.get(f'{a}/K{k}'))}" for a in AGENTS if agg.get(f"{a}/K{k}"))
        + "."
    )
    have = {a: len(_runs(results, a, k)) for a in AGENTS}
    missing = [f"{a} ({n} of {len(runs)} runs)" for a, n in have.items() if n < len(runs)]
    text = answer(results, k).replace(f"**The answer at K = {k}, {budget} env steps per run.** ", "")
    return Finding(
        "Not measured in the paper: it leaves open whether a recurrent policy trained by RL recovers progress "
        "tracking through exploration (§6).",
        ours,
        text,
        (f"Runs still missing: {', '.join(missing)}.",) if missing else (),
    )


def fig_rl(results: Results):
    import matplotlib.pyplot as plt  # lazy: loads matplotlib

    depths = [d for d in DEPTHS if any(_runs(results, a, d) for a in AGENTS)]
    if not depths:
        return None
    fig, axes = plt.subplots(1, len(depths), figsize=(6.5 * len(depths), 4.4), squeeze=False)
    for ax, depth in zip(axes[0], depths, strict=True):
        arms = set()
        for agent, color in STYLES.items():
            runs = list(_runs(results, agent, depth).values())
            if not runs:
                continue
            arms |= {r["cell"]["arm"] for r in runs}
            n = min(len(r["tests"]) for r in runs)
            steps = np.array([s for s, _ in runs[0]["tests"][:n]])
            values = np.array([[v for _, v in r["tests"][:n]] for r in runs])
            ax.plot(steps, values.mean(0), marker="o", color=color, label=f"{agent} ({len(runs)} runs)")
            ax.fill_between(steps, values.min(0), values.max(0), color=color, alpha=0.15)
        deliberative = [
            r["success"]
            for r in results.records
            if r["cell"]["experiment"] == "within"
            and r["cell"]["agent"] == "deliberative"
            and r["cell"]["depth"] == depth
            and r["cell"]["arm"] in arms
        ]
        if deliberative:
            ax.axhline(
                np.mean(deliberative),
                color="tab:blue",
                linestyle="--",
                linewidth=1,
                label=f"BC deliberative (within, {len(deliberative)} cells)",
            )
        ax.set(
            title=f"K = {depth}, arms {', '.join(sorted(arms))}",
            xlabel="env steps",
            ylabel="test success",
            ylim=(-0.02, 1.02),
        )
        ax.xaxis.set_major_formatter(plt.FuncFormatter(lambda x, _: steps_label(int(x))))
        ax.legend(fontsize=8, loc="upper left")
    fig.text(0.01, 0.005, "Lines: mean test success over runs (arm x seed); bands: the range over runs.", fontsize=7)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return fig


RL_GAP = Experiment(
    name="rl_gap",
    title="The recurrent gap, answered with RL that learns (beyond the paper)",
    builders={agent: None for agent in AGENTS},
    cells=cells,
    table=table,
    figures={"fig_rl.png": fig_rl},
    run_order=13,
    compute=compute,
    findings=findings,
    budget_unit="env steps per RL run",
)
