"""Env step throughput against raw physics, measured side by side in one run.

Raw physics is the same ``frame_skip`` substeps as one env step, done by one
``mujoco.mj_step(model, data, nstep=frame_skip)`` call (a C loop), replaying the
actuator commands the env sent, so both do the same physics work. The env numbers include everything an agent pays per control step:
action checks, the actuator command, the physics, forward kinematics and the
observation dict.

    python benchmarks/throughput.py --steps 3000
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

# Run as a script, this folder would come first on sys.path and its modules could shadow the
# standard library; the project root takes its place.
sys.path[0] = str(Path(__file__).resolve().parents[1])

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from seqreach_gym import SOURCE_ARMS, SeqReachEnv, env_id  # noqa: E402
from wrappers import WRAPPERS, make_wrapped_env  # noqa: E402


def _random_actions(env: gym.Env, n_steps: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.5, 0.5, (n_steps, *env.action_space.shape)).astype(np.float32)


def _record_commands(env: SeqReachEnv, actions: np.ndarray) -> np.ndarray:
    """The ``ctrl`` vectors the env sends for ``actions`` (reset at episode ends)."""
    env.reset(seed=0)
    commands = np.empty((len(actions), env.model.nu))
    for i, action in enumerate(actions):
        _, _, terminated, truncated, _ = env.step(action)
        commands[i] = env.data.ctrl
        if terminated or truncated:
            env.reset()
    return commands


def _raw_physics_rate(env: SeqReachEnv, commands: np.ndarray) -> float:
    model, data = env.model, mujoco.MjData(env.model)
    data.qpos[:] = env.arm_model.home_qpos
    start = time.perf_counter()
    for command in commands:
        data.ctrl[:] = command
        mujoco.mj_step(model, data, nstep=env.frame_skip)
    return len(commands) / (time.perf_counter() - start)


def _env_rate(env: gym.Env, actions: np.ndarray) -> float:
    env.reset(seed=0)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return len(actions) / (time.perf_counter() - start)


def throughput_table(arms: list[str], depth: int, n_steps: int, repeats: int = 5) -> str:
    """Markdown table: control steps/s of raw physics, bare env and ``gym.make`` env; best of ``repeats``."""
    lines = [
        "| arm | frame_skip | raw physics (steps/s) | env.step (steps/s) | ratio | gym.make env (steps/s) | ratio |",
        "|---|---|---|---|---|---|---|",
    ]
    for arm in arms:
        bare = SeqReachEnv(arm, depth)
        made = gym.make(env_id(arm, depth))
        actions = _random_actions(bare, n_steps)
        commands = _record_commands(bare, actions)
        raw = env = wrapped = 0.0
        for _ in range(repeats):  # interleaved so that machine noise hits all three alike
            raw = max(raw, _raw_physics_rate(bare, commands))
            env = max(env, _env_rate(bare, actions))
            wrapped = max(wrapped, _env_rate(made, actions))
        lines.append(
            f"| {arm} | {bare.frame_skip} | {raw:,.0f} | {env:,.0f} | {env / raw:.2f} | {wrapped:,.0f} | {wrapped / raw:.2f} |"
        )
    return "\n".join(lines)


def _record_bare_observations(env: SeqReachEnv, actions: np.ndarray) -> list[dict]:
    env.reset(seed=0)
    observations = []
    for action in actions:
        obs, _, terminated, truncated, _ = env.step(action)
        observations.append(obs)
        if terminated or truncated:
            env.reset()
    return observations


def wrapper_overhead_table(arms: list[str], depth: int, n_steps: int, repeats: int = 5) -> str:
    """Markdown table: each agent wrapper's own work per step relative to the bare env step.

    A wrapper's work (plan update, coding, the flat float32 vector) is timed on
    observations recorded from the bare env, in the same run as the bare env
    step; subtracting two noisy env timings instead would drown a few
    microseconds in physics jitter.
    """
    lines = ["| arm | bare env step (us) | " + " | ".join(WRAPPERS) + " |", "|---" * (len(WRAPPERS) + 2) + "|"]
    for arm in arms:
        bare = SeqReachEnv(arm, depth)
        actions = _random_actions(bare, n_steps)
        recorded = _record_bare_observations(bare, actions)
        step_time = 1.0 / max(_env_rate(bare, actions) for _ in range(repeats))
        cells = []
        for name in WRAPPERS:
            wrapper = make_wrapped_env(arm, depth, name)
            wrapper.reset(seed=0)
            work = getattr(wrapper, "advance_and_observe", None) or wrapper.observation
            best = np.inf
            for _ in range(repeats):
                start = time.perf_counter()
                for obs in recorded:
                    work(obs)
                best = min(best, (time.perf_counter() - start) / len(recorded))
            cells.append(f"{best * 1e6:.1f} us ({best / step_time:.1%})")
        lines.append(f"| {arm} | {step_time * 1e6:.0f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--arms", default=",".join(SOURCE_ARMS))
    parser.add_argument("--depth", type=int, default=3)
    parser.add_argument("--steps", type=int, default=3000)
    args = parser.parse_args(argv)
    print(f"Control steps per second, K={args.depth}, {args.steps} steps, best of 5:")
    print(throughput_table(args.arms.split(","), args.depth, args.steps))
    print(f"\nAgent-wrapper overhead per step relative to the bare env step (K={args.depth}):")
    print(wrapper_overhead_table(args.arms.split(","), args.depth, args.steps))


if __name__ == "__main__":
    main()
