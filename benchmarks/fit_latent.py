"""Regenerate the shipped latent codebook (coding V3) from expert demonstrations, and measure it.

Procedure, fixed before any V3 agent was trained: for each chosen arm, record
``--episodes`` successful DLS-expert episodes of
``SeqReach-<arm>-K<depth>-AgentPointer-v0`` with seed ``--seed`` (fit) and as
many with seed ``--seed + 1`` (held out); pool the active-target offsets of
every observation; seeded k-means++ on the fit offsets gives 8 centroids; the
temperature is the softest one whose code has a mean top-centroid probability
of 0.9 on the held-out offsets (:func:`wrappers.coding.temperature_for_confidence`).
The paper fits on five of the six source arms; the default holds out the last
source arm of the arm table (franka_fr3).

The script also reports what the code carries: its mean top probability and
entropy, and how well a linear probe (scikit-learn, fit on the fit offsets)
recovers the offset from it on the held-out offsets (R^2).

    python benchmarks/fit_latent.py                     # rewrites wrappers/latent_centroids.json
    python benchmarks/fit_latent.py --arms panda,sawyer --out my_codebook.json
"""

from __future__ import annotations

import argparse
from pathlib import Path

import benchmarks  # noqa: F401 (importing the package drops gymnasium-robotics' notice)

# isort: split

import numpy as np

import wrappers
from policies.demos import collect_demos
from seqreach_gym import SOURCE_ARMS, TaskKey, make
from wrappers.coding import (
    DEFAULT_CODEBOOK_FILE,
    TARGET_CONFIDENCE,
    LatentCodebook,
    fit_latent_codebook,
    mean_top_probability,
    write_codebook,
)
from wrappers.layout import get_layout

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


def code_information(codebook: LatentCodebook, fit: np.ndarray, held_out: np.ndarray) -> dict:
    """What the code carries about the offset, measured on held-out offsets."""
    from sklearn.linear_model import LinearRegression  # lazy: loads scikit-learn

    codes_fit = np.stack([codebook.encode(o) for o in fit]).astype(np.float64)
    codes = np.stack([codebook.encode(o) for o in held_out]).astype(np.float64)
    probe = LinearRegression().fit(codes_fit, fit)
    entropy = -np.sum(codes * np.log2(np.clip(codes, 1e-12, None)), axis=1)
    return {
        "mean_top_probability": mean_top_probability(codebook.centroids, codebook.temperature, held_out),
        "mean_entropy_bits": float(entropy.mean()),
        "linear_probe_r2": float(probe.score(codes, held_out)),
    }


def fit_default(arms: tuple[str, ...] = DEFAULT_FIT_ARMS, *, depth: int = 2, episodes: int = 20, seed: int = 0):
    """``(codebook, fit offsets, held-out offsets)`` by the procedure above."""
    fit = expert_offsets(arms, depth=depth, episodes=episodes, seed=seed)
    held_out = expert_offsets(arms, depth=depth, episodes=episodes, seed=seed + 1)
    return fit_latent_codebook(fit, held_out, seed=seed), fit, held_out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--arms", default=",".join(DEFAULT_FIT_ARMS))
    parser.add_argument("--depth", type=int, default=2)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    arms = tuple(args.arms.split(","))
    codebook, fit, held_out = fit_default(arms, depth=args.depth, episodes=args.episodes, seed=args.seed)
    info = code_information(codebook, fit, held_out)
    write_codebook(
        codebook,
        args.out,
        arms=list(arms),
        depth=args.depth,
        episodes=args.episodes,
        seed=args.seed,
        held_out_seed=args.seed + 1,
        rule=f"softest temperature with mean top-centroid probability >= {TARGET_CONFIDENCE} on held-out offsets",
        measured=info,
    )
    print(f"wrote {args.out}: temperature {codebook.temperature:.4g} m^2")
    for name, value in info.items():
        print(f"  {name}: {value:.3f}")


if __name__ == "__main__":
    main()
