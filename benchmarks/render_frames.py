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
    import gymnasium as gym  # lazy: loads gymnasium-robotics

    from policies.expert import EXPERTS  # lazy: loads torch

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


def grounding_sheet(path: Path, seed: int = 0, per_class: int = 3) -> None:
    """The grounding experiment's frames to look at: clear near cases on top, clear far cases below, each at full
    size (camera 0, what the probes see) and at 16x16, from the frames the experiment stages."""
    from policies.grounding import downsample, render_frame, stage_frames  # lazy: loads MuJoCo's renderer

    staged = stage_frames(seed)
    chosen = [f for f in staged if f.near and f.clear][:per_class] + [f for f in staged if not f.near and f.clear][
        :per_class
    ]
    images = [render_frame(f, 0) for f in chosen]
    small = [(downsample(im, 16).reshape(16, 16, 3) * 255).astype("uint8") for im in images]
    titles = [f"{'near' if f.near else 'far'}, {f.distance:.3f} m (frame {f.index})" for f in chosen]
    save_strip(images, path, titles, rows=2)
    save_strip(small, path.with_name(path.stem + "_16x16.png"), titles, rows=2)


def save_strip(frames: list, path: Path, titles: list[str], rows: int = 1) -> None:
    import matplotlib  # lazy: loads matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: loads matplotlib

    columns = -(-len(frames) // rows)
    fig, axes = plt.subplots(rows, columns, figsize=(4 * columns, 3.4 * rows), squeeze=False)
    for ax, frame, title in zip(axes.ravel(), frames, titles, strict=True):
        ax.imshow(frame, interpolation="nearest")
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
    parser.add_argument("--grounding-only", action="store_true", help="only the grounding frames' contact sheet")
    args = parser.parse_args(argv)
    grounding_sheet(args.out / "grounding_frames.png")
    if args.grounding_only:
        return 0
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
