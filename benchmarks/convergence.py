"""The shared epoch budget, fixed by a rule on held-out demonstrations (never on test success).

The rule, stated before the paper profile's re-run:

1. Runs. Every agent of Tables 1, 2 and 4 (the deliberative skill on each
   coding, AgentPointer / Token / Latent; the oracle-flat agent, Hint; the
   reactive agent, NoHint; the Hint-without-targets diagnostic; the matched GRU)
   on each source arm at K = 1 and K = 4 trains on seed 0's 100 rollouts for
   ``MAX_EPOCHS`` epochs with the shared architecture, optimizer and batch.
2. Validation. Every ``EVERY`` epochs its error is measured on 20 held-out
   rollouts recorded with seed ``VALIDATION_SEED``, which no cell trains or
   tests on: the mean squared error between the policy's mean action (what
   evaluation executes) and the expert's action. The BC loss itself (imitation's
   Gaussian negative log-likelihood) is recorded too, but it cannot mark
   convergence: with a learned state-independent log-std it keeps falling,
   linearly in gradient steps, as the std shrinks towards the residual error,
   long after the mean action has settled (measured: from 5.8 at epoch 10 to
   -11.3 at epoch 300 for panda at K = 1, still falling).
3. Stopped improving. A run has stopped improving at the first checkpoint ``e``
   after which its validation error never falls by more than ``TOLERANCE`` (1%)
   of its total fall: ``L(e) - min_{e' >= e} L(e') <= 0.01 (L(EVERY) - min L)``.
4. Budget. ``n_epochs`` is the largest such ``e`` over every run. The
   gradient-step floor ``min_gradient_steps`` is what that budget gives the
   smallest 100-rollout K = 1 dataset of the six arms, so that an agent on a
   smaller dataset (the budget sweep's 3, 10 and 30 rollouts) still gets as
   many minibatch steps as a 100-rollout depth-1 agent.

    python benchmarks/convergence.py                 # writes results/convergence/{budget.md,curves.json,curves.png}

The chosen budget becomes :class:`policies.config.AgentConfig`'s default; a
test holds the two equal.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import benchmarks  # noqa: F401 (importing the package drops gymnasium-robotics' notice)

# isort: split

import numpy as np

from benchmarks.workers import run_saved
from policies.io import atomic_path, write_json_atomic, write_text_atomic
from seqreach_gym.arms import SOURCE_ARMS
from seqreach_gym.keys import TaskKey
from seqreach_gym.registration import make

MAX_EPOCHS = 300
EVERY = 10
TOLERANCE = 0.01
N_TRAIN, N_VALIDATION = 100, 20
TRAIN_SEED, VALIDATION_SEED = 0, 3_000_000
DEPTHS = (1, 4)
BC_VIEWS = ("AgentPointer", "Token", "Latent", "Hint", "NoHint", "HintNoTargets")
RUNS = tuple((arm, depth, view) for arm in SOURCE_ARMS for depth in DEPTHS for view in (*BC_VIEWS, "GRU"))


def validation_curve(arm: str, depth: int, view: str, max_epochs: int = MAX_EPOCHS, every: int = EVERY) -> dict:
    """Train one run and record its validation loss every ``every`` epochs."""
    import torch as th  # lazy: loads torch

    from policies import AgentConfig, collect_demos, train_recurrent_bc  # lazy: loads torch
    from policies.bc import bc_loss, fit_bc, training_trajectories  # lazy: loads torch
    from policies.network import build_policy  # lazy: loads torch
    from policies.recurrent import pad_sequences  # lazy: loads torch

    th.set_num_threads(1)
    config = AgentConfig(n_epochs=max_epochs, min_gradient_steps=0)
    key = TaskKey(arm, depth, "NoHint" if view == "GRU" else view)
    train = collect_demos(key, N_TRAIN, seed=TRAIN_SEED)
    held_out = collect_demos(key, N_VALIDATION, seed=VALIDATION_SEED)
    epochs, losses, nll = [], [], []
    if view == "GRU":
        obs, acts, mask = pad_sequences(held_out)

        def record(epoch, agent):
            if (epoch + 1) % every == 0:
                with th.no_grad():
                    nll.append(-agent.module.sequence_log_prob(obs, acts, mask).item())
                    means, _ = agent.module.forward_sequence(obs, th.zeros(1, len(obs), agent.hidden_size))
                    error = ((means - acts) ** 2).mean(-1)
                    losses.append(((error * mask).sum() / mask.sum()).item())
                epochs.append(epoch + 1)

        agent = train_recurrent_bc(
            key,
            train,
            cell="gru",
            hidden_size=config.trunk_sizes[0],
            lr=config.learning_rate,
            epochs=max_epochs,
            seed=TRAIN_SEED,
            on_epoch=record,
        )
        stats = agent.train_stats
    else:
        segments = training_trajectories(view, held_out)
        val_obs = th.as_tensor(np.concatenate([t.obs[:-1] for t in segments]), dtype=th.float32)
        val_acts = th.as_tensor(np.concatenate([t.acts for t in segments]), dtype=th.float32)
        env = make(key)
        policy = build_policy(env.observation_space, env.action_space, config, seed=TRAIN_SEED)

        def record(epoch):
            if (epoch + 1) % every == 0:
                with th.no_grad():
                    nll.append(bc_loss(policy, val_obs, val_acts, config.ent_weight, config.l2_weight).item())
                    mean, _, _ = policy.forward(val_obs, deterministic=True)
                    losses.append(((mean - val_acts) ** 2).mean().item())
                epochs.append(epoch + 1)

        stats = fit_bc(policy, env, training_trajectories(view, train), config, seed=TRAIN_SEED, on_epoch=record)
    return {
        "arm": arm,
        "depth": depth,
        "view": view,
        "epochs": epochs,
        "losses": losses,
        "nll": nll,
        "n_samples": stats.n_samples,
        "steps_per_epoch": stats.n_gradient_steps // max(1, stats.n_epochs),
    }


def stopped_improving(epochs: list[int], losses: list[float], tolerance: float = TOLERANCE) -> int:
    """The first checkpoint after which the loss never falls by more than ``tolerance`` of its total fall."""
    losses = np.asarray(losses, dtype=np.float64)
    fall = losses[0] - losses.min()
    later_min = np.minimum.accumulate(losses[::-1])[::-1]
    for epoch, loss, best_after in zip(epochs, losses, later_min, strict=True):
        if loss - best_after <= tolerance * fall:
            return int(epoch)
    return int(epochs[-1])


def choose_budget(runs: list[dict]) -> dict:
    """The shared budget by the rule in the module docstring."""
    per_run = {f"{r['arm']}/K{r['depth']}/{r['view']}": stopped_improving(r["epochs"], r["losses"]) for r in runs}
    n_epochs = int(math.ceil(max(per_run.values()) / EVERY) * EVERY)
    smallest = min(
        (r for r in runs if r["depth"] == 1 and r["view"] in ("Hint", "NoHint")), key=lambda r: r["n_samples"]
    )
    floor = n_epochs * smallest["steps_per_epoch"]
    binding = max(per_run, key=per_run.get)
    return {
        "n_epochs": n_epochs,
        "min_gradient_steps": floor,
        "per_run": per_run,
        "binding_run": binding,
        "floor_from": f"{smallest['arm']} K=1 ({smallest['n_samples']} samples, "
        f"{smallest['steps_per_epoch']} steps a pass)",
    }


def _figure(runs: list[dict], path: Path) -> None:
    import matplotlib  # lazy: loads matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: loads matplotlib

    views = (*BC_VIEWS, "GRU")
    fig, axes = plt.subplots(2, len(views), figsize=(3 * len(views), 6.4), squeeze=False)
    for r in runs:
        ax = axes[DEPTHS.index(r["depth"])][views.index(r["view"])]
        losses = np.asarray(r["losses"])
        # Scaled to the run's own range: a curve that only rises after its first point (NoHint at K = 4 overfits
        # from the start) stays on the axes, where scaling by the first point's drop sent it off them.
        span = max(losses.max() - losses.min(), 1e-12)
        line = ax.plot(r["epochs"], (losses - losses.min()) / span, linewidth=1, label=r["arm"])[0]
        ax.axvline(stopped_improving(r["epochs"], r["losses"]), color=line.get_color(), linewidth=0.6, alpha=0.5)
        ax.set(title=f"{r['view']}, K={r['depth']}", xlabel="epoch", ylim=(-0.05, 1.05))
    fig.supylabel("held-out action loss, scaled per run (0 = its minimum, 1 = its maximum)", fontsize=9)
    axes[0][0].legend(fontsize=6)
    fig.text(
        0.01,
        0.005,
        "Vertical lines: the epoch at which each run (same colour) last improved by more than "
        f"{TOLERANCE:.0%} of its total fall, the budget rule's reading.",
        fontsize=8,
    )
    fig.tight_layout(rect=(0.01, 0.03, 1, 1))
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("results/convergence"))
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument("--figure-only", action="store_true", help="redraw curves.png from curves.json, train nothing")
    args = parser.parse_args(argv)
    if args.figure_only:
        _figure(json.loads((args.out / "curves.json").read_text())["runs"], args.out / "curves.png")
        return 0
    runs_dir = args.out / "runs"
    run_saved(
        {f"{a}-K{k}-{v}": (a, k, v) for a, k, v in RUNS},
        validation_curve,
        runs_dir,
        args.workers,
        lambda r: print(
            f"{r['arm']} K={r['depth']} {r['view']}: stopped improving at "
            f"{stopped_improving(r['epochs'], r['losses'])}",
            flush=True,
        ),
    )
    runs = [json.loads((runs_dir / f"{a}-K{k}-{v}.json").read_text()) for a, k, v in RUNS]
    budget = choose_budget(runs)
    write_json_atomic(args.out / "curves.json", {"runs": runs, "budget": budget})
    _figure(runs, args.out / "curves.png")
    lines = [
        "# The shared epoch budget",
        "",
        __doc__.split("The rule, stated before the paper profile's re-run:")[1].split("    python")[0].strip(),
        "",
        f"**Chosen: n_epochs = {budget['n_epochs']}, min_gradient_steps = {budget['min_gradient_steps']}** "
        f"(binding run: {budget['binding_run']}; floor from {budget['floor_from']}).",
        "",
        "| run | stopped improving at epoch |",
        "|---|---|",
    ]
    lines += [f"| {name} | {epoch} |" for name, epoch in sorted(budget["per_run"].items())]
    write_text_atomic(args.out / "budget.md", "\n".join(lines) + "\n")
    print(
        f"n_epochs = {budget['n_epochs']}, min_gradient_steps = {budget['min_gradient_steps']} "
        f"(binding: {budget['binding_run']}); wrote {args.out}/budget.md, curves.json, curves.png"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
