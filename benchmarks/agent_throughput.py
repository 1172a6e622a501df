"""BC training and evaluation throughput, against raw physics at 60 parallel episodes.

* BC training: transitions processed per second by imitation's BC (samples/s).
* Evaluation: control steps per second of ``policies.evaluate`` (60 episodes
  side by side, one batched policy call per step), beside raw physics: 60
  ``MjData`` stepped ``frame_skip`` substeps per control step by
  ``mj_step(model, data, nstep)`` for the same number of control steps.
* One Table-1 cell end to end: demos, BC, and a 60-episode evaluation.

    python benchmarks/agent_throughput.py --arm panda --depth 3
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

# Run as a script, this folder would come first on sys.path and its modules could shadow the
# standard library; the project root takes its place.
sys.path[0] = str(Path(__file__).resolve().parents[1])

import mujoco  # noqa: E402

from policies import AgentConfig, collect_demos, evaluate, train_bc  # noqa: E402
from seqreach_gym import SeqReachEnv, env_id  # noqa: E402


def raw_physics_rate(arm: str, depth: int, n_envs: int, n_control_steps: int) -> float:
    """Control steps/s of bare ``mj_step`` over ``n_envs`` datas, round robin like a vector env."""
    env = SeqReachEnv(arm, depth)
    datas = [mujoco.MjData(env.model) for _ in range(n_envs)]
    for data in datas:
        data.qpos[:] = env.arm_model.home_qpos
        data.ctrl[:] = env.arm_model.home_ctrl
    rounds = max(1, n_control_steps // n_envs)
    start = time.perf_counter()
    for _ in range(rounds):
        for data in datas:
            mujoco.mj_step(env.model, data, nstep=env.frame_skip)
    return rounds * n_envs / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--arm", default="panda")
    parser.add_argument("--depth", type=int, default=3)
    parser.add_argument("--demos", type=int, default=100)
    parser.add_argument("--episodes", type=int, default=60)
    args = parser.parse_args(argv)
    config = AgentConfig()
    rows = []
    for wrapper in ("NoHint", "Hint", "AgentPointer"):
        name = env_id(args.arm, args.depth, wrapper)
        t0 = time.perf_counter()
        demos = collect_demos(name, args.demos, seed=0)
        t1 = time.perf_counter()
        agent = train_bc(name, demos, seed=0, config=config)
        t2 = time.perf_counter()
        result = evaluate(agent, name, n_episodes=args.episodes, seed=10_000)
        t3 = time.perf_counter()
        n_samples = sum(len(d) for d in demos)
        eval_steps = args.episodes * int(result.lengths.max())  # every env steps until the last episode ends
        raw = raw_physics_rate(args.arm, args.depth, args.episodes, eval_steps)
        rows.append(
            f"| {wrapper} | {n_samples} | {n_samples * config.n_epochs / (t2 - t1):,.0f} | "
            f"{eval_steps / (t3 - t2):,.0f} | {raw:,.0f} | {eval_steps / (t3 - t2) / raw:.2f} | "
            f"{t1 - t0:.1f} + {t2 - t1:.1f} + {t3 - t2:.1f} s | {result.success_rate:.2f} |"
        )
    print(f"{args.arm}, K={args.depth}, {args.demos} demos, {config.n_epochs} epochs, {args.episodes} eval episodes")
    print("| agent view | BC samples | BC samples/s | eval steps/s | raw physics steps/s | ratio | cell time (demos + BC + eval) | success |")
    print("|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
