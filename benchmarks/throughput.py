"""Throughput of every phase against its limit, measured side by side in one run.

* Env step vs raw physics: raw physics is the same ``frame_skip`` substeps as
  one env step, done by one ``mujoco.mj_step(model, data, nstep=frame_skip)``
  call (a C loop), replaying the actuator commands the env sent. The env
  numbers include everything an agent pays per control step: action checks,
  the actuator command, the physics, forward kinematics and the observation.
* Agent-wrapper overhead per step, timed on recorded bare observations.
* Evaluation vs raw physics: 60 episodes of a trained deliberative agent side
  by side on the batched step path (``wrappers.batch.ViewBatch``), counting only
  steps of unfinished episodes (the useful work), beside bare ``mj_step``
  replaying those episodes' own commands; the per-env path (``gym.make`` envs
  stepped one by one) beside it; then where a useful step's time goes
  (physics, the rest of the batched step, the policy), each part timed inside
  an instrumented copy of the loop.
* Demo collection vs raw physics: the batched DLS expert, and the per-env path.
* BC samples/s: ``train_bc`` (lean engine) and imitation's ``bc.BC`` against a
  plain torch loop with the same network widths, Gaussian log-likelihood and
  entropy terms (the lean limit); one thread, two threads, and two one-thread
  processes side by side (what the benchmark's two workers do).
* GRU sequence BC samples/s (matched budget, hidden 256).
* RL env steps/s of ``learn`` (4 envs, the rl record's settings) against the
  4 envs stepped alone (batched and per-env): PPO and RecurrentPPO as the rl
  record runs them, each as it ran before this path, and RecurrentPPO with
  sb3-contrib's stock ``MlpLstmPolicy`` as a user drops it in.
* Two worker processes against one: evaluation and PPO, each process on one
  thread, started together.

    python benchmarks/throughput.py                 # every table, one run
    python benchmarks/throughput.py --only env      # env, wrapper
    python benchmarks/throughput.py --only agents   # evaluation, demos, BC, GRU
    python benchmarks/throughput.py --only rl       # PPO and RecurrentPPO
    python benchmarks/throughput.py --only scaling  # 2 processes against 1
"""

from __future__ import annotations

import argparse
import contextlib
import os
import time
from pathlib import Path

import benchmarks  # noqa: F401 (importing the package drops gymnasium-robotics' notice)

# isort: split

import functools
import json
import subprocess
import sys
import tempfile
import warnings
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import gymnasium as gym
import mujoco
import numpy as np

import wrappers.batch
from benchmarks.floor import PEAK_SIZE, bc_flops_per_sample, matmul_peak, raw_physics_rate
from policies.compute import pin_math
from seqreach_gym import SOURCE_ARMS, SeqReachEnv, TaskKey, env_id
from seqreach_gym.keys import ARM_VIEWS
from seqreach_gym.registration import make
from wrappers import PlanObservation, make_wrapped_env
from wrappers.batch import ViewBatch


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
            raw = max(raw, raw_physics_rate(bare, commands))
            env = max(env, _env_rate(bare, actions))
            wrapped = max(wrapped, _env_rate(made, actions))
        lines.append(
            f"| {arm} | {bare.frame_skip} | {raw:,.0f} | {env:,.0f} | {env / raw:.2f} | {wrapped:,.0f} | "
            f"{wrapped / raw:.2f} |"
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
    lines = ["| arm | bare env step (us) | " + " | ".join(ARM_VIEWS) + " |", "|---" * (len(ARM_VIEWS) + 2) + "|"]
    for arm in arms:
        bare = SeqReachEnv(arm, depth)
        actions = _random_actions(bare, n_steps)
        recorded = _record_bare_observations(bare, actions)
        step_time = 1.0 / max(_env_rate(bare, actions) for _ in range(repeats))
        cells = []
        for name in ARM_VIEWS:
            wrapper = make_wrapped_env(arm, depth, name)
            wrapper.reset(seed=0)
            work = wrapper.advance_and_observe if isinstance(wrapper, PlanObservation) else wrapper.observation
            best = np.inf
            for _ in range(repeats):
                start = time.perf_counter()
                for obs in recorded:
                    work(obs)
                best = min(best, (time.perf_counter() - start) / len(recorded))
            cells.append(f"{best * 1e6:.1f} us ({best / step_time:.1%})")
        lines.append(f"| {arm} | {step_time * 1e6:.0f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def raw_rate_many(arm: str, depth: int, n_envs: int, n_control_steps: int) -> float:
    """Control steps/s of bare ``mj_step`` over ``n_envs`` datas, round robin like the evaluation loop."""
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


def _episode_commands(
    agent, key: TaskKey, n_episodes: int, seed: int
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Each episode's start state and the ``ctrl`` the env sent at every step: ``(qpos, qvel, commands)``."""

    env = make(key)
    episodes = []
    for i in range(n_episodes):
        obs, _ = env.reset(seed=seed + i)
        data = env.unwrapped.data
        qpos, qvel, commands, done, state, start = data.qpos.copy(), data.qvel.copy(), [], False, None, np.ones(1, bool)
        while not done:
            action, state = agent.predict(obs[None], state=state, episode_start=start, deterministic=True)
            obs, _, terminated, truncated, _ = env.step(action[0])
            commands.append(data.ctrl.copy())
            done, start = terminated or truncated, np.zeros(1, bool)
        episodes.append((qpos, qvel, np.array(commands)))
    env.close()
    return episodes


def _replayed_rate(arm: str, depth: int, episodes) -> float:
    """Control steps/s of bare ``mj_step`` replaying the episodes' own commands side by side, finished ones dropped."""
    env = SeqReachEnv(arm, depth)
    datas = []
    for qpos, qvel, _ in episodes:
        data = mujoco.MjData(env.model)
        data.qpos[:], data.qvel[:] = qpos, qvel
        mujoco.mj_forward(env.model, data)
        datas.append(data)
    longest, steps = max(len(c) for *_, c in episodes), sum(len(c) for *_, c in episodes)
    start = time.perf_counter()
    for t in range(longest):
        for data, (_, _, commands) in zip(datas, episodes, strict=True):
            if t < len(commands):
                data.ctrl[:] = commands[t]
                mujoco.mj_step(env.model, data, nstep=env.frame_skip)
    return steps / (time.perf_counter() - start)


@contextlib.contextmanager
def _per_env_path():
    """Evaluation and demo collection on ``gym.make`` envs stepped one by one (:class:`wrappers.batch.EnvRows`, how
    the families without a batched step run), for comparison."""
    import policies.evaluation  # lazy: loads torch

    saved = wrappers.batch.batchable
    wrappers.batch.batchable = lambda *_: False
    policies.evaluation.ENV_POOL._free.clear()  # no batch built before is reused
    try:
        yield
    finally:
        wrappers.batch.batchable = saved
        policies.evaluation.ENV_POOL._free.clear()


def agents_table(arm: str, depth: int, n_demos: int, n_episodes: int, repeats: int = 3, config=None) -> str:
    """Evaluation and demo collection against raw physics, on one trained deliberative agent.

    The three are timed in turn ``repeats`` times and each keeps its best rate, so a
    slow spell of a shared host does not land on one side of a ratio only.
    """
    import torch as th  # lazy: loads torch

    from policies import AgentConfig, DeliberativeAgent, collect_demos, evaluate, train_bc  # lazy: loads torch

    th.set_num_threads(1)  # as every benchmark worker runs (benchmarks/runner.py)
    key = TaskKey(arm, depth, "AgentPointer")
    bare = collect_demos(key.bare, n_demos, seed=0)  # also compiles the arm's model, as a worker's first cell does
    demo_steps = sum(len(t) for t in bare)
    from policies.demos import view_demos  # lazy: loads torch

    agent = DeliberativeAgent(train_bc(key, view_demos(bare, key), seed=0, config=config or AgentConfig(n_epochs=30)))
    evaluate(agent, key, n_episodes=n_episodes, seed=20_000)  # builds the env pool, as a worker's first cell does
    episodes = _episode_commands(agent, key, n_episodes, 10_000)  # the evaluation's own episodes, for a replay
    eval_rate = demo_rate = raw = replayed = eval_per_env = demo_per_env = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        result = evaluate(agent, key, n_episodes=n_episodes, seed=10_000)
        useful = int(result.lengths.sum())
        eval_rate = max(eval_rate, useful / (time.perf_counter() - start))
        start = time.perf_counter()
        collect_demos(key.bare, n_demos, seed=0)
        demo_rate = max(demo_rate, demo_steps / (time.perf_counter() - start))
        raw = max(raw, raw_rate_many(arm, depth, n_episodes, useful))
        replayed = max(replayed, _replayed_rate(arm, depth, episodes))
        with _per_env_path():
            start = time.perf_counter()
            evaluate(agent, key, n_episodes=n_episodes, seed=10_000)
            eval_per_env = max(eval_per_env, useful / (time.perf_counter() - start))
            start = time.perf_counter()
            collect_demos(key.bare, n_demos, seed=0)
            demo_per_env = max(demo_per_env, demo_steps / (time.perf_counter() - start))
    parts = evaluation_parts(agent, key, n_episodes, 10_000, repeats)
    rows = [
        f"| phase (best of {repeats}, interleaved) | control steps | steps/s | raw physics steps/s | ratio |",
        "|---|---|---|---|---|",
        f"| evaluation, {n_episodes} episodes side by side (success {result.success_rate:.2f}; "
        f"{useful / (n_episodes * result.lengths.max()):.0%} of a vector loop's steps are useful) | {useful:,} | "
        f"{eval_rate:,.0f} | {raw:,.0f} | {eval_rate / raw:.2f} |",
        f"| the same, against bare `mj_step` replaying those episodes' own commands | {useful:,} | {eval_rate:,.0f} | "
        f"{replayed:,.0f} | {eval_rate / replayed:.2f} |",
        f"| evaluation on the per-env path (`gym.make` envs stepped one by one), against the replay | {useful:,} | "
        f"{eval_per_env:,.0f} | {replayed:,.0f} | {eval_per_env / replayed:.2f} |",
        f"| demo collection, batched expert ({n_demos} episodes) | {demo_steps:,} | {demo_rate:,.0f} | "
        f"{raw:,.0f} | {demo_rate / raw:.2f} |",
        f"| demo collection on the per-env path | {demo_steps:,} | {demo_per_env:,.0f} | {raw:,.0f} | "
        f"{demo_per_env / raw:.2f} |",
    ]
    return (
        "\n".join(rows)
        + "\n\nWhere an evaluation step's time goes (the same episodes, each part timed in the loop):\n"
        + evaluation_parts_table(parts, n_episodes)
    )


def evaluation_parts(agent, key: TaskKey, n_episodes: int, seed: int, repeats: int = 3) -> dict[str, float]:
    """Microseconds per useful step of each part of an evaluation, timed inside an instrumented copy of its loop.

    The loop is ``evaluate``'s batched one (:class:`wrappers.batch.ViewBatch`): ``physics`` is ``mj_step``
    timed where the batch calls it (two clock reads included), the work the replay baseline times;
    ``batched step, the rest`` is what the batch adds around it (actuator commands, kinematics, the
    subgoal and plan arrays, the view). The fastest of ``repeats`` loops is kept.
    """
    from policies.evaluation import _rows, _take_rows  # lazy: loads torch

    views = ViewBatch(key, n_episodes)
    real_step, clock, best, parts = mujoco.mj_step, time.perf_counter, None, {}

    def timed_step(*args, **kwargs):
        start = clock()
        real_step(*args, **kwargs)
        parts["physics"] += clock() - start

    try:
        mujoco.mj_step = timed_step
        for _ in range(repeats):
            parts.update(dict.fromkeys(("physics", "step", "policy"), 0.0))
            rows = np.arange(n_episodes)
            observations, _ = views.reset(rows, seeds=[seed + i for i in range(n_episodes)])
            state, starts, useful, began = None, np.ones(n_episodes, bool), 0, clock()
            while len(rows):
                t1 = clock()
                actions, state = agent.predict(observations, state=state, episode_start=starts, deterministic=True)
                t2 = clock()
                out = views.step(actions, rows)
                parts["policy"] += t2 - t1
                parts["step"] += clock() - t2
                useful += len(rows)
                going = np.flatnonzero(~out.done)
                rows, observations = rows[going], _take_rows(out.observation, going)
                state, starts = _rows(state, going), np.zeros(len(going), bool)
            total = clock() - began
            if best is None or total < best["total"]:
                best = {**parts, "total": total, "useful": useful}
    finally:
        mujoco.mj_step = real_step
        views.close()
    us = 1e6 / best["useful"]
    physics = best["physics"] * us
    return {
        "physics": physics,
        "batched step, the rest": best["step"] * us - physics,
        "policy": best["policy"] * us,
        "loop bookkeeping": (best["total"] - best["step"] - best["policy"]) * us,
        "total": best["total"] * us,
        "useful steps": best["useful"],
    }


def evaluation_parts_table(parts: dict[str, float], n_episodes: int) -> str:
    """Where a useful evaluation step's time goes, and physics' share of it."""
    rows = [
        f"| part of a useful step ({n_episodes} episodes side by side, {parts['useful steps']:,} useful "
        f"steps) | µs | share |",
        "|---|---|---|",
    ]
    for name in ("physics", "batched step, the rest", "policy", "loop bookkeeping"):
        rows.append(f"| {name} | {parts[name]:.1f} | {parts[name] / parts['total']:.0%} |")
    rows.append(f"| total (physics / total = {parts['physics'] / parts['total']:.2f}) | {parts['total']:.1f} | 100% |")
    return "\n".join(rows)


def _lean_limit(obs, acts, config, n_epochs: int) -> float:
    """Samples/s of a plain torch loop: the actor's widths, Gaussian log-likelihood and entropy, Adam."""
    import torch as th  # lazy: loads torch

    n_obs, n_act = obs.shape[1], acts.shape[1]
    widths = [n_obs, config.encoder_dim, *config.trunk_sizes]
    layers = []
    for a, b in zip(widths[:-1], widths[1:], strict=True):
        layers += [th.nn.Linear(a, b), th.nn.ReLU()]
    net = th.nn.Sequential(*layers, th.nn.Linear(widths[-1], n_act))
    log_std = th.nn.Parameter(th.zeros(n_act))
    optimizer = th.optim.Adam(
        [*net.parameters(), log_std], lr=config.learning_rate, foreach=True
    )  # as fast as torch offers on CPU
    obs, acts = th.as_tensor(obs), th.as_tensor(acts)
    n, batch = len(obs), config.batch_size
    start = time.perf_counter()
    for _ in range(n_epochs):
        order = th.randperm(n)
        for i in range(n // batch):
            index = order[i * batch : (i + 1) * batch]
            dist = th.distributions.Normal(net(obs[index]), log_std.exp())
            loss = -dist.log_prob(acts[index]).sum(-1).mean() - config.ent_weight * dist.entropy().sum(-1).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    return n_epochs * (n // batch) * batch / (time.perf_counter() - start)


def _bc_rates(arm: str, depth: int, n_demos: int, n_epochs: int, threads: int, barrier=None) -> dict[str, float]:
    """Samples/s of each engine; with ``barrier``, every process starts each phase together (so they overlap)."""
    import torch as th  # lazy: loads torch

    from policies import AgentConfig, collect_demos, train_bc  # lazy: loads torch

    th.set_num_threads(threads)
    key = TaskKey(arm, depth, "Hint")
    demos = collect_demos(key, n_demos, seed=0)
    config = AgentConfig(n_epochs=n_epochs, min_gradient_steps=0)
    obs = np.concatenate([t.obs[:-1] for t in demos]).astype(np.float32)
    acts = np.concatenate([t.acts for t in demos]).astype(np.float32)
    train_bc(
        key, demos, seed=0, config=AgentConfig(n_epochs=1, min_gradient_steps=0)
    )  # a fresh process's first backward is slow
    out = {}
    for engine in ("lean", "imitation", "limit"):
        if barrier is not None:
            barrier.wait()
        if engine == "limit":
            out["limit"] = _lean_limit(obs, acts, config, n_epochs)
            continue
        start = time.perf_counter()
        agent = train_bc(key, demos, seed=0, config=config, engine=engine)
        stats = agent.train_stats
        out[engine] = stats.n_gradient_steps * min(config.batch_size, stats.n_samples) / (time.perf_counter() - start)
    return out


def _bc_in_process(args) -> dict[str, float]:
    return _bc_rates(*args)


def bc_table(arm: str, depth: int, n_demos: int, n_epochs: int) -> str:
    """BC samples/s of both engines against the lean limit: one thread, two threads, two processes."""

    one = _bc_rates(arm, depth, n_demos, n_epochs, 1)
    two = _bc_rates(arm, depth, n_demos, n_epochs, 2)
    context = get_context("spawn")
    with context.Manager() as manager, ProcessPoolExecutor(2, mp_context=context) as pool:
        barrier = manager.Barrier(2)
        pair = list(pool.map(_bc_in_process, [(arm, depth, n_demos, n_epochs, 1, barrier)] * 2))
    both = {k: pair[0][k] + pair[1][k] for k in one}
    rows = ["| setting | lean limit | train_bc (lean) | ratio | imitation bc.BC | ratio |", "|---|---|---|---|---|---|"]
    for name, r in (("1 thread", one), ("2 threads, one model", two), ("2 processes x 1 thread (sum)", both)):
        rows.append(
            f"| {name} | {r['limit']:,.0f} | {r['lean']:,.0f} | {r['lean'] / r['limit']:.2f} | "
            f"{r['imitation']:,.0f} | {r['imitation'] / r['limit']:.2f} |"
        )
    return "\n".join(rows)


def math_rates(arm: str, depth: int, n_demos: int, n_epochs: int, repeats: int = 2) -> dict:
    """In this process, on the math path ``$SEQREACH_MATH`` names: BC (lean engine, Hint) and GRU sequence-BC samples/s,
    each the best of ``repeats``, and the path's canary."""
    from policies import AgentConfig, collect_demos, train_bc, train_recurrent_bc  # lazy: loads torch

    state = pin_math()
    from policies.demos import view_demos  # lazy: loads torch

    key = TaskKey(arm, depth, "Hint")
    bare = collect_demos(key.bare, n_demos, seed=0)
    demos, nohint = view_demos(bare, key), view_demos(bare, key.with_view("NoHint"))
    config = AgentConfig(n_epochs=n_epochs, min_gradient_steps=0)
    train_bc(key, demos, seed=0, config=AgentConfig(n_epochs=1, min_gradient_steps=0))  # the first backward is slow
    bc = gru = 0.0
    steps = sum(len(t) for t in demos)
    for _ in range(repeats):
        start = time.perf_counter()
        stats = train_bc(key, demos, seed=0, config=config).train_stats
        bc = max(bc, stats.n_gradient_steps * min(config.batch_size, stats.n_samples) / (time.perf_counter() - start))
        start = time.perf_counter()
        train_recurrent_bc(key.with_view("NoHint"), nohint, hidden_size=256, epochs=3, seed=0)
        gru = max(gru, 3 * sum(len(t) for t in nohint) / (time.perf_counter() - start))
    return {"path": state["path"], "canary": state["canary"][:12], "bc": bc, "gru": gru, "steps": steps}


def math_cost_table(arm: str, depth: int, n_demos: int, n_epochs: int) -> str:
    """What the math pin costs: BC and GRU samples/s in fresh processes on each math path, alternated twice."""

    paths = {"avx2 (the pin)": {"SEQREACH_MATH": "avx2"}, "native (MKL's default)": {"SEQREACH_MATH": "native"}}
    paths["native, MKL_CBWR=COMPATIBLE"] = {"SEQREACH_MATH": "native", "MKL_CBWR": "COMPATIBLE"}
    best: dict[str, dict] = {}
    call = f"math_rates({arm!r}, {depth}, {n_demos}, {n_epochs})"
    code = f"import json; from benchmarks.throughput import math_rates; print(json.dumps({call}))"
    for _ in range(2):
        for name, extra in paths.items():
            env = {
                k: v
                for k, v in os.environ.items()
                if k not in ("MKL_CBWR", "ATEN_CPU_CAPABILITY", "ONEDNN_MAX_CPU_ISA")
            }
            env.update({"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", **extra})
            done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
            rates = json.loads(done.stdout.strip().splitlines()[-1])
            kept = best.setdefault(name, rates)
            kept["bc"], kept["gru"] = max(kept["bc"], rates["bc"]), max(kept["gru"], rates["gru"])
    pin = best["avx2 (the pin)"]
    rows = [
        "| math path | canary | BC samples/s (lean) | vs the pin | GRU samples/s | vs the pin |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in best.items():
        rows.append(
            f"| {name} | `{r['canary']}` | {r['bc']:,.0f} | {r['bc'] / pin['bc']:.2f} | {r['gru']:,.0f} | "
            f"{r['gru'] / pin['gru']:.2f} |"
        )
    return "\n".join(rows)


def resume_table(arm: str, depth: int, n_demos: int, n_epochs: int, n_saves: int = 20) -> str:
    """What resume points cost: one save of a trained skill's point against one epoch of its training.

    The runner saves at most once a minute (:data:`policies.resume.DEFAULT_EVERY_S`),
    so one save's time over a minute is the share of training time they take.
    """

    import torch as th  # lazy: loads torch

    from policies import AgentConfig, collect_demos, train_bc  # lazy: loads torch
    from policies.bc import adam, bc_loss  # lazy: loads torch
    from policies.resume import DEFAULT_EVERY_S, ResumePoint  # lazy: loads torch

    key = TaskKey(arm, depth, "AgentPointer")
    demos = collect_demos(key, n_demos, seed=0)
    config = AgentConfig(n_epochs=n_epochs, min_gradient_steps=0)
    start = time.perf_counter()
    agent = train_bc(key, demos, seed=0, config=config)
    epoch = (time.perf_counter() - start) / n_epochs
    policy, optimizer = agent.policy, adam(agent.policy.parameters(), config.learning_rate)
    obs = th.zeros((8, *agent.policy.observation_space.shape))
    bc_loss(
        policy, obs, th.zeros((8, *agent.policy.action_space.shape)), config.ent_weight, config.l2_weight
    ).backward()
    optimizer.step()  # the optimizer now holds its moments, as a training's does
    with tempfile.TemporaryDirectory() as folder:
        point = ResumePoint(Path(folder) / "point.pt", {"trainer": "throughput"}, every_s=0)
        start = time.perf_counter()
        for _ in range(n_saves):
            point.save(1, policy, optimizer, th.Generator().get_state())
        save = (time.perf_counter() - start) / n_saves
        size = point.path.stat().st_size
    return "\n".join(
        [
            "| one epoch | one save | point size | share of training at one save a minute |",
            "|---|---|---|---|",
            f"| {epoch:.3f} s | {1e3 * save:.1f} ms | {size / 1e6:.2f} MB | {save / DEFAULT_EVERY_S:.1e} |",
        ]
    )


def _gru_loss_rates(module, batches, loss_names: tuple[str, ...], repeats: int = 3) -> list[float]:
    """Real steps/s of loss, backward and Adam over ``batches`` for each of ``module``'s losses, timed in turn
    ``repeats`` times (best of each)."""
    from policies.bc import adam  # lazy: loads torch

    optimizer, real = adam(module.parameters(), 1e-3), sum(float(m.sum()) for *_, m in batches)
    best = [0.0] * len(loss_names)
    for _ in range(repeats):
        for i, name in enumerate(loss_names):
            start = time.perf_counter()
            for obs, acts, mask in batches:
                loss = -getattr(module, name)(obs, acts, mask)
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
            best[i] = max(best[i], real / (time.perf_counter() - start))
    return best


def gru_table(arm: str, n_demos: int, n_epochs: int) -> str:
    """Sequence-BC samples/s of the matched GRU (hidden 256, 8 episodes a batch) against ``nn.GRU``'s autograd pass."""
    import torch as th  # lazy: loads torch

    from policies import collect_demos, train_recurrent_bc  # lazy: loads torch
    from policies.recurrent import pad_sequences  # lazy: loads torch

    th.set_num_threads(1)
    rows = [
        "| K | trainer samples/s (real steps) | padded steps per real step | engine vs `nn.GRU` autograd, "
        "same batches |",
        "|---|---|---|---|",
    ]
    for depth in (1, 4):
        key = TaskKey(arm, depth, "NoHint")
        demos = collect_demos(key, n_demos, seed=0)
        lengths = np.array([len(t) for t in demos])
        order = np.random.default_rng(0).permutation(len(demos))
        batches = [pad_sequences([demos[i] for i in order[j : j + 8]]) for j in range(0, len(order), 8)]
        padded = sum(mask.numel() for *_, mask in batches)
        start = time.perf_counter()
        agent = train_recurrent_bc(key, demos, hidden_size=256, epochs=n_epochs, seed=0)
        rate = n_epochs * lengths.sum() / (time.perf_counter() - start)
        engine, reference = _gru_loss_rates(agent.module, batches, ("sequence_log_prob", "sequence_log_prob_reference"))
        rows.append(
            f"| {depth} | {rate:,.0f} | {padded / lengths.sum():.2f} | {engine:,.0f} vs {reference:,.0f}: "
            f"{engine / reference:.2f}× |"
        )
    return "\n".join(rows)


def _group_rates(arm: str, depth: int, n_demos: int, n_epochs: int, sizes, barrier=None) -> dict[int, float]:
    """BC samples/s of a stack of ``m`` models for each ``m`` of ``sizes`` (1: ``train_bc`` alone, model after
    model), ``n_demos`` rollouts of ``m`` seeds; with ``barrier``, every process starts each size together."""
    from policies import AgentConfig, collect_demos, train_bc  # lazy: loads torch
    from policies.bc import train_bc_group  # lazy: loads torch
    from policies.demos import view_demos  # lazy: loads torch

    key = TaskKey(arm, depth, "NoHint")
    config = AgentConfig(n_epochs=n_epochs, min_gradient_steps=0)
    given = [(key, view_demos(collect_demos(key.bare, n_demos, seed=s), key), s) for s in range(max(sizes))]
    train_bc(key, given[0][1], seed=0, config=AgentConfig(n_epochs=1, min_gradient_steps=0))  # a first backward
    out = {}
    for m in sizes:
        if barrier is not None:
            barrier.wait()
        start = time.perf_counter()
        if m == 1:
            agents = [train_bc(k, d, seed=s, config=config) for k, d, s in given[:1]]
        else:
            agents = train_bc_group(given[:m], config=config, group_size=m)
        samples = sum(a.train_stats.n_gradient_steps * min(config.batch_size, a.train_stats.n_samples) for a in agents)
        out[m] = samples / (time.perf_counter() - start)
    return out


def _group_in_process(args) -> dict[int, float]:
    return _group_rates(*args)


def group_table(arm: str, depth: int, n_demos: int, n_epochs: int, sizes=(1, 2, 4, 8, 16)) -> str:
    """BC samples/s of one model alone and of stacks of models (:func:`policies.bc.train_bc_group`), in one process
    and in two at once (a run's two workers), with the fraction of the matmul peak each reaches."""
    from policies import AgentConfig  # lazy: loads torch

    env = make(TaskKey(arm, depth, "NoHint"))
    flops = bc_flops_per_sample(env.observation_space.shape[0], env.action_space.shape[0], AgentConfig())
    peak = matmul_peak()
    one = _group_rates(arm, depth, n_demos, n_epochs, sizes)
    context = get_context("spawn")
    with context.Manager() as manager, ProcessPoolExecutor(2, mp_context=context) as pool:
        barrier = manager.Barrier(2)
        pair = list(pool.map(_group_in_process, [(arm, depth, n_demos, n_epochs, sizes, barrier)] * 2))
    rows = [
        f"Matmul peak {peak / 1e9:.1f} GFLOP/s (one thread, {PEAK_SIZE}³ float32 product); "
        f"{flops / 1e6:.2f} MFLOP a sample.",
        "",
        "| models in the stack | 1 process: samples/s | vs alone | of the peak | 2 processes: samples/s (sum) "
        "| vs alone |",
        "|---|---|---|---|---|---|",
    ]
    for m in sizes:
        both = pair[0][m] + pair[1][m]
        alone_both = pair[0][1] + pair[1][1]
        rows.append(
            f"| {m} | {one[m]:,.0f} | {one[m] / one[1]:.2f} | {one[m] * flops / peak:.2f} | {both:,.0f} | "
            f"{both / alone_both:.2f} |"
        )
    return "\n".join(rows)


def _rl_models(key: TaskKey, n_envs: int) -> dict:
    """The learners of the RL table, each a ``venv -> model`` builder, and the envs each steps on."""

    from sb3_contrib import RecurrentPPO  # lazy: loads torch
    from stable_baselines3 import PPO  # lazy: loads torch
    from stable_baselines3.common.policies import ActorCriticPolicy  # lazy: loads torch

    from policies import AgentConfig, recurrent_ppo  # lazy: loads torch
    from policies.network import SeqReachPolicy, policy_kwargs  # lazy: loads torch
    from policies.recurrent import LSTMSequencePolicy, lstm_pass, lstm_policy_kwargs  # lazy: loads torch

    class PolicyBefore(
        SeqReachPolicy
    ):  # SB3's validated Gaussian (and, below, the per-tensor Adam): before this change
        _get_action_dist_from_latent = ActorCriticPolicy._get_action_dist_from_latent

    class LSTMBefore(LSTMSequencePolicy):
        _get_action_dist_from_latent = ActorCriticPolicy._get_action_dist_from_latent
        _process_sequence = staticmethod(functools.partial(lstm_pass, one_step_cell=False))

    before = {"optimizer_kwargs": {"eps": 1e-5, "foreach": False}}  # what SB3 builds when given no optimizer_kwargs
    common = {"n_steps": 512, "batch_size": 256, "seed": 0, "device": "cpu"}
    ppo_kwargs = policy_kwargs(AgentConfig())
    return {
        "PPO, the rl record's policy": (
            "batched",
            lambda v: PPO(SeqReachPolicy, v, policy_kwargs=ppo_kwargs, **common),
        ),
        "PPO as before (DummyVecEnv, per-tensor Adam, validated Gaussian)": (
            "per-env",
            lambda v: PPO(PolicyBefore, v, policy_kwargs={**ppo_kwargs, **before}, **common),
        ),
        "RecurrentPPO, the rl record's LSTMSequencePolicy (hidden 256)": (
            "batched",
            lambda v: RecurrentPPO(LSTMSequencePolicy, v, policy_kwargs=lstm_policy_kwargs(256), **common),
        ),
        "RecurrentPPO as before (DummyVecEnv, oneDNN one-step pass, per-tensor Adam, validated Gaussian)": (
            "per-env",
            lambda v: RecurrentPPO(LSTMBefore, v, policy_kwargs={**lstm_policy_kwargs(256), **before}, **common),
        ),
        "RecurrentPPO, `recurrent_ppo(venv)` (the stock network, fast passes)": (
            "batched",
            lambda v: recurrent_ppo(v, **common),
        ),
        'RecurrentPPO, `"MlpLstmPolicy"` as a user drops it in': (
            "batched",
            lambda v: RecurrentPPO("MlpLstmPolicy", v, **common),
        ),
    }


def _venv(key: TaskKey, n_envs: int, path: str):
    from stable_baselines3.common.vec_env import DummyVecEnv  # lazy: loads torch

    from policies.vec_env import SeqReachVecEnv  # lazy: loads torch

    return SeqReachVecEnv(key, n_envs) if path == "batched" else DummyVecEnv([lambda: make(key) for _ in range(n_envs)])


def _stepped_alone(venv, n_steps: int) -> float:
    """Env steps/s of ``venv`` stepped with uniform random actions in [-1, 1] (what a fresh policy sends)."""
    venv.seed(0)
    venv.reset()
    actions = np.random.default_rng(0).uniform(
        -1, 1, (n_steps // venv.num_envs, venv.num_envs, *venv.action_space.shape)
    )
    start = time.perf_counter()
    for action in actions.astype(np.float32):
        venv.step(action)
    return len(actions) * venv.num_envs / (time.perf_counter() - start)


def _learn_rate(build, venv, n_steps: int) -> float:

    from policies.zoo import silent_logger  # lazy: loads torch

    model = build(venv)
    model.set_logger(silent_logger())  # SB3's own leaves an empty SB3-<time> folder in the temporary directory
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the stock LSTM policy's warning, on purpose here
        start = time.perf_counter()
        model.learn(n_steps)
    return model.num_timesteps / (time.perf_counter() - start)


def rl_table(arm: str, depth: int, n_steps: int, n_envs: int = 4, repeats: int = 2) -> str:
    """Env steps/s of ``learn`` (the rl record's settings) against the ``n_envs`` envs stepped alone, in one run.

    Every learner and both limits are timed in turn ``repeats`` times, each keeping its best;
    the stock ``MlpLstmPolicy``, at a tenth of the others' speed, is timed once.
    """
    import torch as th  # lazy: loads torch

    th.set_num_threads(1)
    key = TaskKey(arm, depth, "NoHint")
    models = _rl_models(key, n_envs)
    limits = {path: 0.0 for path in ("batched", "per-env")}
    rates = dict.fromkeys(models, 0.0)
    for repeat in range(repeats):
        for path in limits:
            limits[path] = max(limits[path], _stepped_alone(_venv(key, n_envs, path), n_steps))
        for name, (path, build) in models.items():
            if "MlpLstmPolicy" in name and repeat:
                continue
            rates[name] = max(rates[name], _learn_rate(build, _venv(key, n_envs, path), n_steps))
    lines = [
        f"| learner ({n_envs} envs, {n_steps:,} env steps; best of {repeats}) | env steps/s | ratio to the "
        f"batched envs "
        "stepped alone | ratio to the per-env envs stepped alone |",
        "|---|---|---|---|",
    ]
    for path, rate in limits.items():
        lines.append(
            f"| {n_envs} envs stepped alone, random actions ({path} path) | {rate:,.0f} | "
            f"{rate / limits['batched']:.2f} | {rate / limits['per-env']:.2f} |"
        )
    for name, rate in rates.items():
        lines.append(f"| {name} | {rate:,.0f} | {rate / limits['batched']:.3f} | {rate / limits['per-env']:.3f} |")
    return "\n".join(lines)


# The learners of the shipped RL Zoo files and the recurrent search's candidates, as make_learner builds them on
# NoHint: (Zoo algo, file (None: the algo's own), overrides of its entry).
ZOO_LEARNERS = {
    "PPO, `ppo.yml`": ("ppo", None, {}),
    "PPO on 4 stacked frames, `ppo_framestack.yml`": ("ppo", "ppo_framestack.yml", {}),
    "RecurrentPPO, `ppo_lstm.yml` (shipped)": ("ppo_lstm", None, {}),
    "RecurrentPPO, MlpLstmPolicy's network (LSTMs of 256; `ppo_lstm.yml` before issue 51)": (
        "ppo_lstm",
        None,
        {"policy_kwargs": {}, "n_envs": 16, "n_steps": 128},
    ),
    "RecurrentPPO, one LSTM of 256 shared by actor and critic": (
        "ppo_lstm",
        None,
        {"policy_kwargs": {"shared_lstm": True, "enable_critic_lstm": False}, "n_envs": 16, "n_steps": 128},
    ),
    "RecurrentPPO, LSTMs of 128": ("ppo_lstm", None, {"policy_kwargs": {"lstm_hidden_size": 128}, "n_envs": 16}),
    "RecurrentPPO, LSTMs of 64": ("ppo_lstm", None, {"policy_kwargs": {"lstm_hidden_size": 64}, "n_envs": 16}),
}


def zoo_rl_table(arm: str, depth: int, n_steps: int, repeats: int = 2) -> str:
    """Env steps/s of ``learn`` for the shipped Zoo files' learners (``make_learner``: their envs, VecNormalize,
    rollout and update) against their envs stepped alone, in one run; each keeps its best of ``repeats``."""
    import torch as th  # lazy: loads torch

    from policies.zoo import HYPERPARAMS, make_learner  # lazy: loads torch

    th.set_num_threads(1)
    key = TaskKey(arm, depth, "NoHint")
    rates, envs = dict.fromkeys(ZOO_LEARNERS, 0.0), {}
    limits: dict[int, float] = {}
    for _ in range(repeats):
        for name, (algo, file, overrides) in ZOO_LEARNERS.items():
            learner = make_learner(
                algo, key, seed=0, path=HYPERPARAMS / file if file else None, env_kwargs={}, **overrides
            )
            n = envs[name] = learner.entry.n_envs
            learner.model.learn(n * learner.model.n_steps)  # the first rollout and update, before the clock
            start, before = time.perf_counter(), learner.model.num_timesteps
            learner.model.learn(n_steps, reset_num_timesteps=False)
            rates[name] = max(rates[name], (learner.model.num_timesteps - before) / (time.perf_counter() - start))
            learner.venv.close()
        for n in set(envs.values()):  # the limits, in the same run: the learners' envs stepped alone
            limits[n] = max(limits.get(n, 0.0), _stepped_alone(_venv(key, n, "batched"), n_steps))
    lines = [
        f"| learner ({n_steps:,} env steps; best of {repeats}) | envs | env steps/s | its envs stepped alone | ratio |",
        "|---|---|---|---|---|",
    ]
    for name, rate in rates.items():
        lines.append(
            f"| {name} | {envs[name]} | {rate:,.0f} | {limits[envs[name]]:,.0f} | {rate / limits[envs[name]]:.3f} |"
        )
    return "\n".join(lines)


def rl_parts(arm: str, depth: int, n_steps: int, n_envs: int = 4) -> str:
    """Where an env step of PPO's and RecurrentPPO's ``learn`` goes: the envs' step, the rest of the rollout
    (the policy's forward, SB3's buffer), and the update, each timed around the algorithm's own calls."""
    import torch as th  # lazy: loads torch

    from policies.zoo import silent_logger  # lazy: loads torch

    th.set_num_threads(1)
    key = TaskKey(arm, depth, "NoHint")
    models = _rl_models(key, n_envs)
    rows = [
        "| learner | envs' step (µs per env step) | rest of the rollout | update | total |",
        "|---|---|---|---|---|",
    ]
    for name in ("PPO, the rl record's policy", "RecurrentPPO, the rl record's LSTMSequencePolicy (hidden 256)"):
        path, build = models[name]
        venv = _venv(key, n_envs, path)
        model = build(venv)
        model.set_logger(silent_logger())
        spent = dict.fromkeys(("env", "rollout", "train"), 0.0)

        def timed(part, call, spent=spent):
            def run(*args, **kwargs):
                start = time.perf_counter()
                out = call(*args, **kwargs)
                spent[part] += time.perf_counter() - start
                return out

            return run

        venv.step_wait = timed("env", venv.step_wait)
        model.collect_rollouts = timed("rollout", model.collect_rollouts)
        model.train = timed("train", model.train)
        model.learn(n_steps)
        us = 1e6 / model.num_timesteps
        env, rollout, train = spent["env"] * us, (spent["rollout"] - spent["env"]) * us, spent["train"] * us
        rows.append(f"| {name} | {env:.0f} | {rollout:.0f} | {train:.0f} | {env + rollout + train:.0f} |")
    return "\n".join(rows)


def _scaling_worker(job: tuple) -> float:
    """One process's rate of ``job`` (``("evaluation", checkpoint, key, n)`` or ``("ppo", key, n_steps)``),
    timed after every process has warmed up, all starting together at the barrier."""
    import torch as th  # lazy: loads torch

    th.set_num_threads(1)
    kind, barrier = job[0], job[-1]
    if kind == "physics":
        _, key, n_datas, n_control_steps, _ = job
        raw_rate_many(key.arm, key.depth, n_datas, n_datas)  # compiles the model before the clock
        barrier.wait()
        return raw_rate_many(key.arm, key.depth, n_datas, n_control_steps)
    if kind == "evaluation":
        from policies import evaluate, load  # lazy: loads torch

        _, checkpoint, key, n_episodes, _ = job
        agent = load(checkpoint)
        evaluate(
            agent, key, n_episodes=n_episodes, seed=20_000
        )  # builds the pooled batch, as a worker's first cell does
        barrier.wait()
        start, useful = time.perf_counter(), 0
        for seed in (
            10_000,
            11_000,
            12_000,
        ):  # a few seconds of work, so that the start-up skew of two processes is small
            useful += int(evaluate(agent, key, n_episodes=n_episodes, seed=seed).lengths.sum())
        return useful / (time.perf_counter() - start)
    _, key, n_steps, _ = job
    build = _rl_models(key, 4)["PPO, the rl record's policy"][1]
    venv = _venv(key, 4, "batched")
    _learn_rate(build, venv, 1024)  # first backward and first rollout, before the clock
    barrier.wait()
    return _learn_rate(build, venv, n_steps)


def scaling_table(arm: str, depth: int, n_episodes: int = 60, n_steps: int = 8192, repeats: int = 3) -> str:
    """Evaluation and PPO throughput of 2 worker processes side by side against 1 process alone, beside bare
    ``mj_step`` of as many datas in the same two settings (the machine's own limit on scaling); each setting
    keeps its best of ``repeats``, the jobs timed in turn."""

    from policies import AgentConfig, DeliberativeAgent, collect_demos, save, train_bc  # lazy: loads torch
    from policies.demos import view_demos  # lazy: loads torch

    skill = TaskKey(arm, 1, "AgentPointer")
    agent = DeliberativeAgent(
        train_bc(
            skill,
            view_demos(collect_demos(skill.bare, 30, seed=0), skill),
            seed=0,
            config=AgentConfig(n_epochs=40, min_gradient_steps=200),
        )
    )
    context = get_context("spawn")
    rows = [
        "| work (one thread a process) | 1 process | 2 processes side by side (sum) | speed-up |",
        "|---|---|---|---|",
    ]
    with tempfile.TemporaryDirectory() as folder, context.Manager() as manager:
        checkpoint = save(agent, Path(folder) / "skill.safetensors")
        pointer = TaskKey(arm, depth, "AgentPointer")
        jobs = {
            f"bare `mj_step`, {n_episodes} datas of {arm} round robin (control steps/s; the limit)": lambda barrier: (
                "physics",
                TaskKey(arm, depth),
                n_episodes,
                12_000,
                barrier,
            ),
            f"evaluation, 3 x {n_episodes} episodes of {pointer} (useful steps/s)": lambda barrier: (
                "evaluation",
                checkpoint,
                pointer,
                n_episodes,
                barrier,
            ),
            f"PPO learn, 4 envs of {TaskKey(arm, 2, 'NoHint')}, {n_steps:,} steps (env steps/s)": lambda barrier: (
                "ppo",
                TaskKey(arm, 2, "NoHint"),
                n_steps,
                barrier,
            ),
        }
        one, two = dict.fromkeys(jobs, 0.0), dict.fromkeys(jobs, 0.0)
        for _ in range(repeats):
            for name, job in jobs.items():
                with ProcessPoolExecutor(1, mp_context=context) as pool:
                    one[name] = max(one[name], pool.submit(_scaling_worker, job(manager.Barrier(1))).result())
                with ProcessPoolExecutor(2, mp_context=context) as pool:
                    barrier = manager.Barrier(2)
                    two[name] = max(two[name], sum(pool.map(_scaling_worker, [job(barrier), job(barrier)])))
        for name in jobs:
            rows.append(f"| {name} | {one[name]:,.0f} | {two[name]:,.0f} | {two[name] / one[name]:.2f}x |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--arms", default=",".join(SOURCE_ARMS))
    parser.add_argument("--depth", type=int, default=3)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument(
        "--only", choices=("env", "agents", "groups", "rl", "scaling", "math"), help="run one group of tables"
    )
    args = parser.parse_args(argv)
    if args.only in (None, "math"):
        arm = args.arms.split(",")[0]
        print(f"The math pin's cost ({arm}, K={args.depth}, Hint, 30 demos, 30 epochs; GRU: NoHint, 3 epochs):")
        print(math_cost_table(arm, args.depth, n_demos=30, n_epochs=30))
        if args.only == "math":
            return

    pin_math()  # every other table runs on the benchmark's math path
    if args.only in (None, "env"):
        print(f"Control steps per second, K={args.depth}, {args.steps} steps, best of 5:")
        print(throughput_table(args.arms.split(","), args.depth, args.steps))
        print(f"\nAgent-wrapper overhead per step relative to the bare env step (K={args.depth}):")
        print(wrapper_overhead_table(args.arms.split(","), args.depth, args.steps))
    if args.only in (None, "agents"):
        arm = args.arms.split(",")[0]
        print(f"\nEvaluation and demo collection against raw physics ({arm}, K={args.depth}):")
        print(agents_table(arm, args.depth, n_demos=100, n_episodes=60))
        print(f"\nBC training samples/s against the lean limit ({arm}, K={args.depth}, Hint, 30 demos, 30 epochs):")
        print(bc_table(arm, args.depth, n_demos=30, n_epochs=30))
        print(f"\nBC trainings stacked ({arm}, K={args.depth}, NoHint, 30 demos per seed, 20 epochs):")
        print(group_table(arm, args.depth, n_demos=30, n_epochs=20))
        print(f"\nGRU sequence BC ({arm}, 100 demos, 3 epochs, one thread):")
        print(gru_table(arm, n_demos=100, n_epochs=3))
        print(f"\nResume points ({arm}, K=4 skill, 100 demos, 5 epochs; 20 saves):")
        print(resume_table(arm, 4, n_demos=100, n_epochs=5))
    if args.only == "groups":
        arm = args.arms.split(",")[0]
        print(f"BC trainings stacked ({arm}, K={args.depth}, NoHint, 30 demos per seed, 20 epochs):")
        print(group_table(arm, args.depth, n_demos=30, n_epochs=20))
    if args.only in (None, "rl"):
        arm = args.arms.split(",")[0]
        print(f"\nRL learn() env steps/s ({arm}, K=2, NoHint, 4 envs, n_steps 512, batch 256):")
        print(rl_table(arm, 2, 4096))
        print("\nWhere a learner's env step goes (the same settings, 8,192 steps):")
        print(rl_parts(arm, 2, 8192))
        print(f"\nThe shipped RL Zoo files' learners ({arm}, K=2, NoHint, make_learner's envs and VecNormalize):")
        print(zoo_rl_table(arm, 2, 8192))
    if args.only in (None, "scaling"):
        arm = args.arms.split(",")[0]
        print(f"\nTwo worker processes against one ({arm}):")
        print(scaling_table(arm, args.depth))


if __name__ == "__main__":
    main()
