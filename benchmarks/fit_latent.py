"""Regenerate the shipped latent codebook (coding V3) from expert demonstrations.

Procedure: for each chosen arm, record ``--episodes`` successful DLS-expert
episodes of ``SeqReach-<arm>-K<depth>-AgentPointer-v0`` (seed ``--seed``), take the
active-target offset of every observation, pool them and run seeded k-means++
into 8 centroids; the temperature is the mean squared distance to the nearest
centroid. The paper fits on five of the six source arms; the default holds out
the last source arm of the arm table (franka_fr3).

    python benchmarks/fit_latent.py                     # rewrites wrappers/latent_centroids.json
    python benchmarks/fit_latent.py --arms panda,sawyer --out my_codebook.json
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

# Run as a script, this folder would come first on sys.path and its modules could shadow the
# standard library; the project root takes its place.
sys.path[0] = str(Path(__file__).resolve().parents[1])

import numpy as np  # noqa: E402

import wrappers  # noqa: E402
from policies.demos import collect_demos  # noqa: E402
from seqreach_gym import SOURCE_ARMS, TaskKey, make  # noqa: E402
from wrappers.coding import DEFAULT_CODEBOOK_FILE, LatentCodebook, fit_latent_codebook, write_codebook  # noqa: E402
from wrappers.layout import get_layout  # noqa: E402

DEFAULT_FIT_ARMS: tuple[str, ...] = SOURCE_ARMS[:-1]  # five of the six: the last source arm is held out
DEFAULT_OUT = Path(wrappers.__file__).with_name(DEFAULT_CODEBOOK_FILE)


def expert_offsets(arms: tuple[str, ...], *, depth: int, episodes: int, seed: int) -> np.ndarray:
    """Active-target offsets (N, 3) of every step of expert AgentPointer demos on ``arms``."""
    offsets = []
    for arm in arms:
        key = TaskKey(arm, depth, "AgentPointer")
        layout = get_layout(make(key))
        for traj in collect_demos(key, episodes, seed=seed):
            offsets.append(np.asarray(traj.obs)[:, layout["active_error"]])
    return np.concatenate(offsets).astype(np.float64)


def fit_default(arms: tuple[str, ...] = DEFAULT_FIT_ARMS, *, depth: int = 2, episodes: int = 20, seed: int = 0) -> LatentCodebook:
    return fit_latent_codebook(expert_offsets(arms, depth=depth, episodes=episodes, seed=seed), seed=seed)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--arms", default=",".join(DEFAULT_FIT_ARMS))
    parser.add_argument("--depth", type=int, default=2)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    arms = tuple(args.arms.split(","))
    codebook = fit_default(arms, depth=args.depth, episodes=args.episodes, seed=args.seed)
    write_codebook(codebook, args.out, arms=list(arms), depth=args.depth, episodes=args.episodes, seed=args.seed)
    print(f"wrote {args.out}: temperature {codebook.temperature:.4g} m^2")


if __name__ == "__main__":
    main()
