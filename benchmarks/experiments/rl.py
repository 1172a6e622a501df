"""Reinforcement learning for the recurrent gap: the route the paper leaves untested (§6).

"A recurrent policy trained by reinforcement learning could in principle
recover progress tracking through exploration." On the NoHint view at K = 2
and 3, with the env's dense reward (distance to the active target plus a bonus
per reached subgoal) and a fixed env-step budget per run (``--rl-steps``):

* ``rppo_scratch``: sb3-contrib's RecurrentPPO (the suite's LSTM policy) from scratch;
* ``rppo_bc``: the same, warm-started from the sequence-BC LSTM (``to_recurrent_ppo``);
* ``ppo_nohint``: feed-forward PPO on NoHint, the memoryless control;
* ``ppo_hint``: feed-forward PPO on the Hint view, the informed control.

Each run records success (20 episodes) every fifth of its budget, then a final
evaluation on the held-out seed; ``fig_rl_record.png`` draws the curves.

The committed record ran on what is now ``reward_type="cumulative"``, which pays
an agent never to finish (see ``seqreach_gym.subgoal_env``), without observation
normalization: nothing learned. ``rl_targets`` and ``rl_gap`` are its successors,
on the shipped RL Zoo settings; this record stays as it ran.
"""

from __future__ import annotations

import time

import numpy as np

from benchmarks.experiments.base import EVAL_SEED_BASE, VAL_SEED_BASE, Experiment, make_cell
from benchmarks.narrative import Finding
from benchmarks.results import Results, estimate, fmt, markdown_table
from policies.config import AgentConfig
from seqreach_gym.keys import TaskKey

DEPTHS = (2, 3)
# The reward the committed record was computed with; the env's default is now "dense" (seqreach_gym.subgoal_env).
REWARD_TYPE = "cumulative"
N_ENVS = 4
N_CHECKPOINTS = 5
RL_VAL_SEED = VAL_SEED_BASE + 7  # the validation episodes of every RL learning curve (and of benchmarks/rl_search.py)
VIEWS = {"rppo_scratch": "NoHint", "rppo_bc": "NoHint", "ppo_nohint": "NoHint", "ppo_hint": "Hint"}


class SB3Agent:
    """An SB3 model as an evaluation agent (its ``predict`` carries an LSTM's state)."""

    def __init__(self, model, key: TaskKey):
        self.model, self.key = model, key

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        return self.model.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)


def _model(agent: str, key: TaskKey, venv, runner, cell, config: AgentConfig):
    from sb3_contrib import RecurrentPPO  # lazy: loads torch
    from stable_baselines3 import PPO  # lazy: loads torch

    from policies.network import SeqReachPolicy, policy_kwargs  # lazy: loads torch
    from policies.recurrent import LSTMSequencePolicy, lstm_policy_kwargs  # lazy: loads torch
    from policies.rl import to_recurrent_ppo  # lazy: loads torch

    common = {"n_steps": 512, "batch_size": 256, "seed": cell.seed, "verbose": 0, "device": "cpu"}
    if agent.startswith("ppo"):
        return PPO(SeqReachPolicy, venv, policy_kwargs=policy_kwargs(config), **common)
    if agent == "rppo_scratch":
        return RecurrentPPO(LSTMSequencePolicy, venv, policy_kwargs=lstm_policy_kwargs(config.trunk_sizes[0]), **common)
    return to_recurrent_ppo(sequence_bc(runner, cell, key, config), venv, **common)


def sequence_bc(runner, cell, key: TaskKey, config: AgentConfig):
    """The sequence-BC LSTM a warm-started RecurrentPPO starts from: the cell's seed's 100 demos of ``key``."""
    from policies import train_recurrent_bc  # lazy: loads torch

    hidden = config.trunk_sizes[0]
    return runner.cached_training(
        f"lstm-bc-{cell.regime}-{key.arm}-K{key.depth}-n{100}-s{cell.seed}-{runner.tag(config)}",
        lambda resume: train_recurrent_bc(
            key,
            runner.demos(key, 100, cell.seed, cell.regime),
            cell="lstm",
            hidden_size=hidden,
            lr=config.learning_rate,
            epochs=config.n_epochs,
            seed=cell.seed,
            resume=resume,
        ),
    )


def compute(runner, cell, config) -> dict:
    import torch as th  # lazy: loads torch
    from stable_baselines3.common.callbacks import BaseCallback  # lazy: loads torch

    from policies import evaluate, make_vec_env  # lazy: loads torch
    from policies.zoo import silent_logger  # lazy: loads torch

    th.manual_seed(cell.seed)
    steps = cell.budget
    key = TaskKey(cell.arm, cell.depth, VIEWS[cell.agent])
    # The batched vector env: the transitions of a DummyVecEnv of gym.make envs, stepped in one call.
    venv = make_vec_env(key, N_ENVS, monitor=False, target_sampling=cell.regime, reward_type=REWARD_TYPE)
    model = _model(cell.agent, key, venv, runner, cell, config)
    curve: list[tuple[int, float]] = []
    every = max(1, steps // N_CHECKPOINTS)

    class Checkpoints(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps // every > len(curve):
                result = evaluate(
                    SB3Agent(self.model, key),
                    key,
                    n_episodes=20,
                    seed=RL_VAL_SEED,
                    env_kwargs={"target_sampling": cell.regime},
                )
                curve.append((int(self.num_timesteps), result.success_rate))
            return True

    model.set_logger(silent_logger())
    model.learn(total_timesteps=steps, callback=Checkpoints())
    final = evaluate(
        SB3Agent(model, key),
        key,
        n_episodes=cell.n_episodes,
        seed=EVAL_SEED_BASE + cell.seed,
        env_kwargs={"target_sampling": cell.regime},
    )
    venv.close()
    return {
        "success": final.success_rate,
        "curve": curve,
        "env_steps": int(model.num_timesteps),
        "episodes": final.to_dict(),
    }


def scored_run(learner, key: TaskKey, cell, *, n_curve: int, n_validation: int, tests) -> dict:
    """Train a Zoo ``learner`` for ``cell.budget`` env steps, scoring it along the way; a cell record's fields.

    Validation success (``n_validation`` episodes from :data:`RL_VAL_SEED`, at most the cell's episode count) at
    ``n_curve`` evenly spaced points, and success and the first-subgoal rate on the cell's held-out test episodes at
    each of ``tests`` (env steps), the last of which is the cell's ``success``. ``learn_s`` is the training time,
    the scoring left out.
    """

    from policies import evaluate  # lazy: loads torch
    from policies.zoo import learn_with_checkpoints  # lazy: loads torch

    env_kwargs = {**learner.entry.env_kwargs, "target_sampling": cell.regime}
    tests = set(tests)
    points = sorted({max(1, cell.budget * i // n_curve) for i in range(1, n_curve + 1)} | tests)
    n_validation = min(n_validation, cell.n_episodes)
    evaluation_s, pending = [], iter(points)

    def score(learner_) -> dict:  # called once per point, in order
        start = time.perf_counter()
        out = {
            "validation": evaluate(
                learner_, key, n_episodes=n_validation, seed=RL_VAL_SEED, env_kwargs=env_kwargs
            ).success_rate
        }
        if next(pending) in tests:
            out["test"] = evaluate(
                learner_, key, n_episodes=cell.n_episodes, seed=EVAL_SEED_BASE + cell.seed, env_kwargs=env_kwargs
            ).to_dict()
        evaluation_s.append(time.perf_counter() - start)
        return out

    start = time.perf_counter()
    scored = learn_with_checkpoints(learner, cell.budget, points, score)
    learner.venv.close()
    test_points = [(steps, s["test"]) for steps, s in scored if "test" in s]
    return {
        "success": test_points[-1][1]["success_rate"],
        "curve": [(steps, s["validation"]) for steps, s in scored],
        "tests": [(steps, t["success_rate"]) for steps, t in test_points],
        # the test episodes that reach at least the first target, at each test point: the reach before the sequence
        "first_subgoal": [(steps, float(np.mean(np.asarray(t["subgoals_reached"]) >= 1))) for steps, t in test_points],
        "episodes": test_points[-1][1],
        "env_steps": int(learner.model.num_timesteps),
        "hyperparams": learner.entry.source,
        "learn_s": time.perf_counter() - start - sum(evaluation_s),
    }


def steps_to(curve, level: float) -> int | None:
    """The first checkpoint at which a validation curve reaches ``level``."""
    return next((int(steps) for steps, value in curve if value >= level), None)


def steps_label(steps: int) -> str:
    """``250000`` -> ``"250k"``, ``1000000`` -> ``"1M"``: env-step counts as tables and ticks show them."""
    if steps >= 1_000_000 and steps % 100_000 == 0:
        return f"{steps / 1_000_000:g}M"
    return f"{steps / 1000:g}k" if steps >= 1000 else str(steps)


def run_units(records: list[dict]) -> str:
    """``"9 (3 arms x 3 seeds)"``: how many independent RL runs a row rests on."""
    arms, seeds = {r["cell"]["arm"] for r in records}, {r["cell"]["seed"] for r in records}
    return f"{len(records)} ({len(arms)} arms x {len(seeds)} seeds)"


def cells(profile):
    for seed in profile.seeds:
        for arm in profile.arms[:1]:  # one arm: RL runs are the expensive part; the arm is the profile's first
            for agent in VIEWS:
                for depth in DEPTHS:
                    yield make_cell(profile, "rl", agent, arm, depth, seed, profile.rl_steps)


def table(results: Results) -> tuple[str, dict]:
    rows, aggregates = [], {}
    for agent, view in VIEWS.items():
        cells_ = [agent, view]
        for k in DEPTHS:
            values = [
                r["success"]
                for r in results.records
                if r["cell"]["experiment"] == "rl" and r["cell"]["agent"] == agent and r["cell"]["depth"] == k
            ]
            e = estimate(values) if values else None
            cells_.append(f"{fmt(e)} (n={len(values)} seeds)" if e else "n/a")
            aggregates[f"{agent}/K{k}"] = e and e.to_dict()
        rows.append(cells_)
    lines = [markdown_table(("agent", "view", *(f"K={k}" for k in DEPTHS)), rows)]
    budgets = sorted({r["cell"]["budget"] for r in results.records if r["cell"]["experiment"] == "rl"})
    arms = sorted({r["cell"]["arm"] for r in results.records if r["cell"]["experiment"] == "rl"})
    lines += [
        "",
        f"Env-step budget per run: {', '.join(map(str, budgets))} (reward_type={REWARD_TYPE!r}; {N_ENVS} envs; "
        f"arm {', '.join(arms)}). CIs bootstrap over seeds. The paper has no RL row: it leaves this route untested.",
    ]
    return "\n".join(lines), aggregates


def findings(agg: dict) -> Finding | None:
    """The superseded RL record's section of ``REPORT.md``: what it could and could not say."""
    values = {k: v["mean"] for k, v in agg.items() if v}
    if not values:
        return None
    best = max(values.values())
    informed = max((v for k, v in values.items() if k.startswith("ppo_hint/")), default=None)
    learned = informed is not None and informed >= 0.5
    return Finding(
        "The paper leaves RL untested: a recurrent policy trained by RL could in principle recover progress "
        "tracking through exploration (§6).",
        f"At 100k env steps on reward_type={REWARD_TYPE!r}, the best learner scores {best:.3f} ("
        + ", ".join(f"{k} {v:.3f}" for k, v in values.items())
        + ").",
        (
            "The informed PPO-Hint control learns, so the record can be read against it."
            if learned
            else "Since the informed PPO-Hint control does not learn either, this record cannot answer the question."
        )
        + f" reward_type={REWARD_TYPE!r} pays an agent to stall before the last target from K = 2 on; the record is "
        "superseded by the rl_targets and rl_gap sections.",
    )


def fig_rl(results: Results):
    import matplotlib.pyplot as plt  # lazy: loads matplotlib

    records = [r for r in results.records if r["cell"]["experiment"] == "rl" and r.get("curve")]
    if not records:
        return None
    fig, axes = plt.subplots(1, len(DEPTHS), figsize=(5 * len(DEPTHS), 4), squeeze=False)
    colors = {"rppo_scratch": "tab:purple", "rppo_bc": "tab:red", "ppo_nohint": "tab:gray", "ppo_hint": "tab:green"}
    for ax, k in zip(axes[0], DEPTHS, strict=True):
        for agent, color in colors.items():
            runs = [np.array(r["curve"]) for r in records if r["cell"]["agent"] == agent and r["cell"]["depth"] == k]
            if not runs:
                continue
            n = min(len(c) for c in runs)
            steps, success = runs[0][:n, 0], np.mean([c[:n, 1] for c in runs], axis=0)
            ax.plot(steps, success, marker="o", color=color, label=agent)
        ax.set(title=f"K = {k}", xlabel="env steps", ylabel="validation success", ylim=(-0.02, 1.02))
        ax.legend(fontsize=8)
    fig.suptitle("RL on the recurrent gap")
    fig.tight_layout()
    return fig


RL = Experiment(
    name="rl",
    title="RL for the recurrent gap at 100k env steps on the cumulative reward "
    "(beyond the paper; superseded by rl_gap)",
    builders={agent: None for agent in VIEWS},
    cells=cells,
    table=table,
    figures={"fig_rl_record.png": fig_rl},
    run_order=9,
    compute=compute,
    findings=lambda results, agg: findings(agg),
    budget_unit="env steps per RL run",
)
