"""Render the README's pictures: the G1 walking then reaching, and a depth-3 reach on the panda.

``MUJOCO_GL=egl python benchmarks/render_frames.py`` writes ``docs/walkreach_g1.png``
(three frames of one expert episode of ``WalkReach-g1-v0``: start, end of the
walk, end of the reach) and ``docs/seqreach_panda.png``. Each frame takes about
0.7 s to render on CPU.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import benchmarks  # noqa: F401 (importing the package drops gymnasium-robotics' notice)

ROOT = Path(__file__).resolve().parents[1]


def expert_frames(env_id: str, seed: int) -> list:
    """Frames at the start, at each subgoal reached, and at the end of one expert episode."""
    import gymnasium as gym

    from policies.expert import EXPERTS

    env = gym.make(env_id, render_mode="rgb_array")
    expert = EXPERTS[env.unwrapped.spec.id.split("-")[0]](env)
    obs, info = env.reset(seed=seed)
    frames, reached = [env.render()], info["active_index"] if "active_index" in info else 0
    while True:
        obs, _, terminated, truncated, info = env.step(expert.predict(obs, deterministic=True)[0])
        index = int(env.unwrapped.active_index)
        if index != reached or terminated or truncated:
            frames.append(env.render())
            reached = index
        if terminated or truncated:
            break
    env.close()
    return frames


def save_strip(frames: list, path: Path, titles: list[str]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(frames), figsize=(4 * len(frames), 3.4))
    for ax, frame, title in zip(axes, frames, titles, strict=True):
        ax.imshow(frame)
        ax.set_title(title, fontsize=10)
        ax.axis("off")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    print(f"wrote {path}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    g1 = expert_frames("WalkReach-g1-v0", args.seed)
    save_strip(g1[:3], args.out / "walkreach_g1.png", ["start", "walk done (subgoal 1)", "reach done (subgoal 2)"])
    panda = expert_frames("SeqReach-panda-K3-v0", args.seed)
    save_strip(
        panda[:4],
        args.out / "seqreach_panda.png",
        ["start", "target 1 reached", "target 2 reached", "target 3 reached"],
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
