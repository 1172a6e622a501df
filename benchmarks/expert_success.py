"""Expert success per arm and depth: how good the demonstrations can possibly be.

python benchmarks/expert_success.py --arms all --episodes 100
"""

from __future__ import annotations

import argparse
import time

import benchmarks  # noqa: F401 (importing the package drops gymnasium-robotics' notice)

# isort: split

from policies.evaluation import evaluate
from policies.expert import DLSExpert
from seqreach_gym import ARMS, REGISTERED_DEPTHS, SOURCE_ARMS, env_id


def expert_success(arm: str, depth: int, n_episodes: int, seed: int = 0, target_sampling: str = "near_home") -> float:
    """Fraction of ``n_episodes`` (seeds ``seed``, ``seed + 1``, ...) the expert solves."""
    return evaluate(
        DLSExpert, env_id(arm, depth), n_episodes=n_episodes, seed=seed, env_kwargs={"target_sampling": target_sampling}
    ).success_rate


def expert_success_table(
    arms: list[str], depths: tuple[int, ...], n_episodes: int, seed: int = 0, target_sampling: str = "near_home"
) -> str:
    """A Markdown table of expert success, one row per arm."""
    header = "| arm | source | " + " | ".join(f"K={k}" for k in depths) + " |"
    lines = [header, "|" + "---|" * (len(depths) + 2)]
    for arm in arms:
        cells = [f"{expert_success(arm, k, n_episodes, seed, target_sampling):.2f}" for k in depths]
        lines.append(f"| {arm} | {'yes' if ARMS[arm].source else 'no'} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--arms", default="source", help="'source', 'all' or a comma-separated list")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--target-sampling", choices=("near_home", "workspace"), default="near_home")
    args = parser.parse_args(argv)
    arms = {"source": list(SOURCE_ARMS), "all": list(ARMS)}.get(args.arms, args.arms.split(","))
    start = time.perf_counter()
    print(
        f"Expert (DLS IK) success over {args.episodes} episodes per cell, seeds {args.seed}.., "
        f"target sampling {args.target_sampling!r}"
    )
    print(expert_success_table(arms, REGISTERED_DEPTHS, args.episodes, args.seed, args.target_sampling))
    print(f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
