"""How much of a cell's success is its training seed: views trained on one cell's demonstrations from several seeds.

A cell trains each agent once, from its own seed, on that seed's rollouts. This
tool holds the rollouts fixed (those of ``--demo-seed``, read from or recorded
into ``--out``'s demo cache, so they are the cell's own) and retrains each view
from every ``--train-seeds`` seed, with the profile's shared budget, then
evaluates every model on the same held-out episodes (the cell's evaluation
seeds, extended to ``--episodes``). The spread across training seeds is what a
one-seed comparison of two agents carries on top of the episodes' binomial noise.

    python benchmarks/init_spread.py --profile paper --regime workspace --arm panda --depth 1 \\
        --views AgentPointer,NoHint --train-seeds 0,1,2,3 --episodes 200 --out results/paper-workspace
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from pathlib import Path

import benchmarks  # noqa: F401 (importing the package drops gymnasium-robotics' notice)

# isort: split

import numpy as np
import torch as th

from benchmarks.cells import CellStore
from benchmarks.experiments.base import EVAL_SEED_BASE
from benchmarks.profiles import PROFILES
from benchmarks.runner import CellRunner
from policies import AgentConfig, DeliberativeAgent, evaluate, train_bc
from seqreach_gym.errors import InvalidArgumentError
from seqreach_gym.keys import TARGET_SAMPLINGS, TaskKey
from wrappers.table import WRAPPERS, get_wrapper_spec


@dataclass(frozen=True)
class Spread:
    """One view's success from each training seed, on the same demonstrations and the same test episodes.

    Attributes:
        view: The agent view trained.
        train_seeds: The training seeds, in order.
        success: (n_seeds,) success rate of each seed's model.
        episodes: (n_seeds, n_episodes) per-episode success, episode ``i`` with seed ``EVAL_SEED_BASE + demo_seed + i``.
    """

    view: str
    train_seeds: tuple[int, ...]
    success: np.ndarray
    episodes: np.ndarray

    @property
    def mean(self) -> float:
        return float(self.success.mean())

    @property
    def seed_sd(self) -> float:
        """Standard deviation across training seeds (ddof 1; 0 for one seed)."""
        return float(self.success.std(ddof=1)) if len(self.success) > 1 else 0.0

    @property
    def binomial_sd(self) -> float:
        """The standard deviation one model's rate has from its episodes alone, at this mean and episode count."""
        n = self.episodes.shape[1]
        return math.sqrt(self.mean * (1 - self.mean) / n)


def init_spread(
    runner: CellRunner,
    *,
    arm: str,
    depth: int,
    views: tuple[str, ...],
    demo_seed: int,
    train_seeds: tuple[int, ...],
    n_demos: int,
    n_episodes: int,
    regime: str,
    config: AgentConfig,
) -> list[Spread]:
    """Each view of ``(arm, depth)`` trained from every seed on ``demo_seed``'s ``n_demos`` rollouts,
    evaluated alike."""
    for view in views:
        if view not in WRAPPERS:
            raise InvalidArgumentError(f"unknown view {view!r}; accepted: {', '.join(WRAPPERS)}")
    if regime not in TARGET_SAMPLINGS:
        raise InvalidArgumentError(f"regime must be one of {TARGET_SAMPLINGS}, got {regime!r}")
    if not train_seeds:
        raise InvalidArgumentError("train_seeds must name at least one seed")
    th.set_num_threads(1)  # as a cell trains
    out = []
    for view in views:
        key = TaskKey(arm, depth, view)
        demos = runner.demos(key, n_demos, demo_seed, regime)
        rates, episodes = [], []
        for seed in train_seeds:
            agent = train_bc(key, demos, seed=seed, config=config, progress=False)
            if get_wrapper_spec(view).plan_driven:
                agent = DeliberativeAgent(agent)
            result = evaluate(
                agent,
                key,
                n_episodes=n_episodes,
                seed=EVAL_SEED_BASE + demo_seed,
                env_kwargs={"target_sampling": regime},
                progress=False,
            )
            rates.append(result.success_rate)
            episodes.append(result.success)
        out.append(Spread(view, tuple(train_seeds), np.array(rates), np.array(episodes, dtype=bool)))
    return out


def spread_table(spreads: list[Spread]) -> str:
    """A Markdown table: each view's per-seed success, mean, spread across seeds and the episodes' own noise."""
    lines = [
        "| view | success per training seed | mean | sd across seeds | binomial sd of one model | range |",
        "|---|---|---|---|---|---|",
    ]
    for s in spreads:
        per_seed = " / ".join(f"{v:.3f}" for v in s.success)
        lines.append(
            f"| {s.view} | {per_seed} | {s.mean:.3f} | {s.seed_sd:.3f} | {s.binomial_sd:.3f} | "
            f"{s.success.min():.3f}–{s.success.max():.3f} |"
        )
    return "\n".join(lines)


def _ints(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--profile", choices=sorted(PROFILES), default="paper", help="whose shared budget and demo count"
    )
    parser.add_argument("--regime", choices=TARGET_SAMPLINGS, default="near_home")
    parser.add_argument("--arm", default="panda")
    parser.add_argument("--depth", type=int, default=1)
    parser.add_argument("--views", default="AgentPointer,NoHint", help=f"comma-separated, from {', '.join(WRAPPERS)}")
    parser.add_argument("--demo-seed", type=int, default=0)
    parser.add_argument("--train-seeds", type=_ints, default=(0, 1, 2, 3))
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument(
        "--out", type=Path, default=None, help="a run folder whose demo cache to use (default: results/<profile>)"
    )
    args = parser.parse_args(argv)
    profile = PROFILES[args.profile]
    out = args.out or Path("results") / args.profile
    start = time.perf_counter()
    spreads = init_spread(
        CellRunner(CellStore(out)),
        arm=args.arm,
        depth=args.depth,
        views=tuple(args.views.split(",")),
        demo_seed=args.demo_seed,
        train_seeds=args.train_seeds,
        n_demos=profile.n_demos,
        n_episodes=args.episodes,
        regime=args.regime,
        config=profile.config,
    )
    print(
        f"{args.arm} K={args.depth}, {args.regime} regime, the {profile.n_demos} rollouts of demo seed "
        f"{args.demo_seed}, "
        f"{args.profile} budget, {args.episodes} test episodes per model"
    )
    print(spread_table(spreads))
    print(f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
