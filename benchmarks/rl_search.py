"""The search that chose the shipped RL settings (``hyperparams/*.yml``), on validation episodes only.

The search, stated before any of its runs:

1. Task and seed. One arm (panda), training seed 0, the near-home regime. PPO is
   searched where the target is hardest of those it must meet (the ``Hint`` view
   at K = 2); the off-policy learners on the K = 1 goal view (``SeqReach-panda-K1-v0``),
   where HER applies.
2. Candidates. PPO: the RL Zoo's usual set-up (``MlpPolicy``, 4 envs, ``n_steps`` 512,
   ``batch_size`` 256, gamma 0.99), with and without ``VecNormalize``, on the
   ``cumulative`` reward (the rl record's) and the ``dense`` one, plus the same with
   16 envs of 128 steps (the same 2048 transitions a rollout, cheaper per step on
   the batched envs). Off-policy: the Zoo's FetchReach/PandaReach settings (HER
   ``future`` with 4 goals, gamma 0.95, lr 1e-3, ``[64, 64]``, ``VecNormalize``, the
   ``sparse`` reward) for TQC and for SAC. Added later, for the recurrent gap
   (issue 51), searched the same way on ``NoHint`` at K = 2, where the memory is
   tested, with PPO's budget and checkpoints and five configurations each:
   RecurrentPPO (``ppo_lstm``, the ``dense`` reward, ``VecNormalize``): sb3-contrib's
   ``MlpLstmPolicy`` network (LSTMs of 256 for actor and critic) in 16 envs of 128
   steps and in 4 envs of 512, one LSTM shared by actor and critic, and LSTMs of
   128 and of 64; and PPO on the last four observations (``frame_stack: 4``, the
   Zoo's ``VecFrameStack``), the cheapest memory there is, with PPO's own five
   candidates. Nothing else is tried.
3. Score. Success on ``N_VALIDATION`` validation episodes (seeds
   ``VALIDATION_SEED`` on; never a test seed) at checkpoints through a fixed
   budget; a candidate's score is its mean over the last three checkpoints.
4. Choice. Per group, the fastest candidate (env steps per second, measured in the
   run) among those within ``TIE`` of the group's best score.

The shipped files follow the choices: ``ppo.yml`` (group ``ppo``), ``sac.yml``
(``off-policy``), ``ppo_lstm.yml`` (``recurrent``) and ``ppo_framestack.yml``
(``frame-stack``). ``tqc.yml`` is the candidate the search did not choose.

    python benchmarks/rl_search.py              # writes results/rl-search/{search.md,search.json}
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import benchmarks  # noqa: F401 (importing the package drops gymnasium-robotics' notice)

# isort: split

import numpy as np

from benchmarks.experiments.rl import RL_VAL_SEED
from benchmarks.workers import run_saved
from policies.io import write_json_atomic, write_text_atomic
from seqreach_gym.keys import TaskKey

ARM, TRAIN_SEED = "panda", 0
VALIDATION_SEED, N_VALIDATION = RL_VAL_SEED, 30
TIE = 0.05
PPO_STEPS, PPO_EVERY = 300_000, 50_000
OFF_STEPS, OFF_EVERY = 30_000, 5_000
# name: (group, algo, view (None: the goal view), depth, overrides of the shipped entry, env kwargs); every PPO
# candidate states its rollout and normalization, so it stays the same candidate whatever ppo.yml now ships.
FOUR = {"n_envs": 4, "n_steps": 512}  # the Zoo's usual PPO rollout: 4 envs of 512 steps
CANDIDATES = {
    "ppo-raw-cumulative": ("ppo", "ppo", "Hint", 2, {**FOUR, "normalize": False}, {"reward_type": "cumulative"}),
    "ppo-norm-cumulative": ("ppo", "ppo", "Hint", 2, {**FOUR, "normalize": True}, {"reward_type": "cumulative"}),
    "ppo-raw-dense": ("ppo", "ppo", "Hint", 2, {**FOUR, "normalize": False}, {"reward_type": "dense"}),
    "ppo-norm-dense": ("ppo", "ppo", "Hint", 2, {**FOUR, "normalize": True}, {"reward_type": "dense"}),
    "ppo-norm-dense-16x128": (
        "ppo",
        "ppo",
        "Hint",
        2,
        {"n_envs": 16, "n_steps": 128, "normalize": True},
        {"reward_type": "dense"},
    ),
    "tqc-her": ("off-policy", "tqc", None, 1, {}, {}),
    "sac-her": ("off-policy", "sac", None, 1, {}, {}),
}
# The recurrent learner and the frame-stacked control (issue 51), each stating what it runs.
SIXTEEN = {"n_envs": 16, "n_steps": 128, "normalize": True}
DENSE = {"reward_type": "dense"}
CANDIDATES.update(
    {
        "rppo-stock-16x128": ("recurrent", "ppo_lstm", "NoHint", 2, {**SIXTEEN, "policy_kwargs": {}}, DENSE),
        "rppo-stock-4x512": (
            "recurrent",
            "ppo_lstm",
            "NoHint",
            2,
            {**FOUR, "normalize": True, "policy_kwargs": {}},
            DENSE,
        ),
        "rppo-shared-16x128": (
            "recurrent",
            "ppo_lstm",
            "NoHint",
            2,
            {**SIXTEEN, "policy_kwargs": {"shared_lstm": True, "enable_critic_lstm": False}},
            DENSE,
        ),
        "rppo-h128-16x128": (
            "recurrent",
            "ppo_lstm",
            "NoHint",
            2,
            {**SIXTEEN, "policy_kwargs": {"lstm_hidden_size": 128}},
            DENSE,
        ),
        "rppo-h64-16x128": (
            "recurrent",
            "ppo_lstm",
            "NoHint",
            2,
            {**SIXTEEN, "policy_kwargs": {"lstm_hidden_size": 64}},
            DENSE,
        ),
    }
)
CANDIDATES.update(
    {
        name.replace("ppo-", "stack4-"): ("frame-stack", "ppo", "NoHint", 2, {**overrides, "frame_stack": 4}, env)
        for name, (group, _, _, _, overrides, env) in list(CANDIDATES.items())
        if group == "ppo"
    }
)
SEARCHED_LIKE_PPO = frozenset({"ppo", "recurrent", "frame-stack"})  # PPO's budget and checkpoints


def run_candidate(name: str) -> dict:
    """Train one candidate and score it on the validation episodes at each checkpoint."""
    import torch as th  # lazy: loads torch

    from policies import evaluate  # lazy: loads torch
    from policies.zoo import learn_with_checkpoints, make_learner  # lazy: loads torch

    th.set_num_threads(1)
    group, algo, view, depth, overrides, env_kwargs = CANDIDATES[name]
    key = TaskKey(ARM, depth, view)
    steps, every = (PPO_STEPS, PPO_EVERY) if group in SEARCHED_LIKE_PPO else (OFF_STEPS, OFF_EVERY)
    learner = make_learner(algo, key, seed=TRAIN_SEED, env_kwargs=env_kwargs, **overrides)
    scored_kwargs = {**learner.entry.env_kwargs, **env_kwargs}
    evaluation_s = []

    def score(learner_) -> float:
        start = time.perf_counter()
        result = evaluate(learner_, key, n_episodes=N_VALIDATION, seed=VALIDATION_SEED, env_kwargs=scored_kwargs)
        evaluation_s.append(time.perf_counter() - start)
        return float(result.success_rate)

    start = time.perf_counter()
    curve = learn_with_checkpoints(learner, steps, range(every, steps + 1, every), score)
    train_s = time.perf_counter() - start - sum(evaluation_s)
    return {
        "name": name,
        "group": group,
        "algo": algo,
        "env_id": key.env_id(),
        "overrides": overrides,
        "env_kwargs": scored_kwargs,
        "source": learner.entry.source,
        "curve": curve,
        "score": float(np.mean([s for _, s in curve[-3:]])),
        "train_s": train_s,
        "steps_per_s": steps / train_s,
    }


def choose(results: list[dict]) -> dict[str, str]:
    """Per group, the fastest candidate within :data:`TIE` of the group's best score."""
    chosen = {}
    for group in dict.fromkeys(r["group"] for r in results):
        runs = [r for r in results if r["group"] == group]
        best = max(r["score"] for r in runs)
        chosen[group] = max((r for r in runs if r["score"] >= best - TIE), key=lambda r: r["steps_per_s"])["name"]
    return chosen


def report(results: list[dict], chosen: dict[str, str]) -> str:
    rule = __doc__.split("The search, stated before any of its runs:")[1].split("The shipped files follow")[0].strip()
    for name, value in (("N_VALIDATION", N_VALIDATION), ("VALIDATION_SEED", VALIDATION_SEED), ("TIE", TIE)):
        rule = rule.replace(f"``{name}``", str(value))
    lines = [
        "# The RL hyperparameter search",
        "",
        rule,
        "",
        f"Validation: {N_VALIDATION} episodes from seed {VALIDATION_SEED}; arm {ARM}; training seed {TRAIN_SEED}.",
        "",
    ]
    for group in chosen:
        runs = [r for r in results if r["group"] == group]
        points = [s for s, _ in runs[0]["curve"]]
        lines += [
            f"## {group} ({runs[0]['env_id']})",
            "",
            "| candidate | " + " | ".join(f"{s // 1000}k" for s in points) + " | score | env steps/s | chosen |",
            "|---" * (len(points) + 4) + "|",
        ]
        for r in runs:
            lines.append(
                f"| {r['name']} | "
                + " | ".join(f"{v:.2f}" for _, v in r["curve"])
                + f" | {r['score']:.3f} | {r['steps_per_s']:.0f} | {'yes' if chosen[group] == r['name'] else ''} |"
            )
        lines.append("")
    lines.append(
        "Steps per second exclude the validation evaluations; both processes of the search ran side by side. "
        f"Cost: {sum(r['train_s'] for r in results) / 60:.0f} CPU-minutes of training, evaluations excluded."
    )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("results/rl-search"))
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    args = parser.parse_args(argv)
    runs_dir = args.out / "runs"
    run_saved(
        {name: (name,) for name in CANDIDATES},
        run_candidate,
        runs_dir,
        args.workers,
        lambda r: print(f"{r['name']}: score {r['score']:.3f}, {r['steps_per_s']:.0f} env steps/s", flush=True),
    )
    results = [json.loads((runs_dir / f"{name}.json").read_text()) for name in CANDIDATES]
    chosen = choose(results)
    write_json_atomic(args.out / "search.json", {"candidates": results, "chosen": chosen})
    write_text_atomic(args.out / "search.md", report(results, chosen))
    print(f"chosen: {chosen}; wrote {args.out}/search.md, search.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
