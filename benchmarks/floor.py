"""A compute floor for the benchmark's cells: what their arithmetic and physics cost at this machine's limits.

The floor of a cell is the time its training's matrix products take at the
measured single-thread matmul peak (:func:`matmul_peak`, a 1024³ float32
product under the process's math path), plus the time its env steps (RL
steps and evaluation episodes) take at the raw physics limit
(:func:`physics_seconds_per_step`, ``mj_step`` alone). Everything else a
cell spends (elementwise ops, dispatch, Python, the env's own step) is above
it; ``run.py --cost`` states the ratio.

The FLOP counts are of the products alone (2 per multiply-add): BC's
forward, its weight gradients and its input gradients except the first
layer's (the observations need none); the GRU's input projection, recurrence
and head, forward and backward alike. Elementwise work is not counted, so the
floor is a lower bound.
"""

from __future__ import annotations

import functools
import time

from policies.config import AgentConfig

PEAK_SIZE = 1024  # the square product whose rate is the peak; 256 and 2048 measure within 5% of it on our host


def mlp_macs(widths: list[int]) -> tuple[int, int]:
    """Multiply-adds per sample of a forward pass through ``widths``, and of its first layer alone."""
    pairs = list(zip(widths[:-1], widths[1:], strict=True))
    return sum(a * b for a, b in pairs), pairs[0][0] * pairs[0][1]


def bc_flops_per_sample(n_obs: int, n_act: int, config: AgentConfig) -> float:
    """Matrix-product FLOPs one BC sample costs in a training step: forward, weight and input gradients (the first
    layer's input gradient is not computed)."""
    total, first = mlp_macs([n_obs, config.encoder_dim, *config.trunk_sizes, n_act])
    return 2.0 * (3 * total - first)


def gru_flops_per_sample(n_obs: int, n_act: int, hidden: int) -> float:
    """Matrix-product FLOPs one real step of sequence BC costs: encoder, GRU input and recurrent products, head;
    forward and both gradients (the encoder's input gradient is not computed)."""
    total = n_obs * hidden + 2 * hidden * 3 * hidden + hidden * n_act
    return 2.0 * (3 * total - n_obs * hidden)


@functools.cache
def matmul_peak(repeats: int = 5) -> float:
    """FLOP/s of a float32 ``PEAK_SIZE``³ product on this process's threads and math path, best of ``repeats``."""
    import torch as th  # lazy: loads torch

    generator = th.Generator().manual_seed(0)
    a = th.randn(PEAK_SIZE, PEAK_SIZE, generator=generator)
    b = th.randn(PEAK_SIZE, PEAK_SIZE, generator=generator)
    a @ b  # the first product pays for MKL's start
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - start)
    return 2.0 * PEAK_SIZE**3 / best


def raw_physics_rate(env, commands) -> float:
    """Control steps/s of bare ``mj_step`` (``frame_skip`` each) sending ``commands`` from ``env``'s arm's home."""
    import mujoco  # lazy: loads MuJoCo

    model, data = env.model, mujoco.MjData(env.model)
    data.qpos[:] = env.arm_model.home_qpos
    start = time.perf_counter()
    for command in commands:
        data.ctrl[:] = command
        mujoco.mj_step(model, data, nstep=env.frame_skip)
    return len(commands) / (time.perf_counter() - start)


@functools.cache
def physics_seconds_per_step(arm: str, depth: int = 1, n_steps: int = 500) -> float:
    """Seconds of raw ``mj_step`` per control step of ``arm`` (``frame_skip`` physics steps each), holding the
    reset's command; best of 3 (:func:`raw_physics_rate`)."""
    import numpy as np  # lazy: goes with MuJoCo here

    from seqreach_gym.env import SeqReachEnv  # lazy: loads MuJoCo

    env = SeqReachEnv(arm, depth)
    env.reset(seed=0)
    commands = np.tile(env.data.ctrl, (n_steps, 1))
    rate = max(raw_physics_rate(env, commands) for _ in range(3))
    env.close()
    return 1.0 / rate


def transfer_flops_per_sample(n_obs: int, n_act: int, config: AgentConfig) -> float:
    """:func:`bc_flops_per_sample` with the trunk frozen (a transfer): no trunk weight gradients."""
    trunk, _ = mlp_macs([config.encoder_dim, *config.trunk_sizes])
    return bc_flops_per_sample(n_obs, n_act, config) - 2.0 * trunk


@functools.cache
def _spaces(arm: str, depth: int, view: str | None) -> tuple[int, int] | None:
    """Observation and action sizes of a task (None where it is not a SeqReach task this machine can build)."""
    from seqreach_gym.errors import SeqReachError  # lazy: goes with the registration below
    from seqreach_gym.keys import TaskKey  # lazy: goes with the registration below
    from seqreach_gym.registration import make  # lazy: loads MuJoCo

    try:
        env = make(TaskKey(arm, depth, view))
    except (SeqReachError, ValueError, KeyError):
        return None
    sizes = (int(env.observation_space.shape[0]), int(env.action_space.shape[0]))
    env.close()
    return sizes


def cell_floor(cell, record: dict, view: str | None, peak: float) -> float:
    """A finished cell's floor in seconds: its recorded training's products at ``peak`` FLOP/s (``view``: what its
    agent trained on; None: no training to count, such as one another cell's floor holds) and its env steps at the
    physics limit."""
    seconds = 0.0
    train = record.get("train")
    if train and view is not None and (sizes := _spaces(cell.arm, cell.depth, view)) is not None:
        n_obs, n_act = sizes
        if cell.experiment == "recurrent":
            hidden = (record.get("tuned_config") or {}).get("hidden_size", cell.config.trunk_sizes[0])
            flops = train["n_epochs"] * train["n_samples"] * gru_flops_per_sample(n_obs, n_act, hidden)
        else:
            per_sample = (transfer_flops_per_sample if cell.source else bc_flops_per_sample)(n_obs, n_act, cell.config)
            flops = train["n_gradient_steps"] * min(cell.config.batch_size, train["n_samples"]) * per_sample
        seconds += flops / peak
    steps = sum((record.get("episodes") or {}).get("lengths", ())) + record.get("env_steps", 0)
    if steps:
        try:
            seconds += steps * physics_seconds_per_step(cell.arm)
        except (ValueError, KeyError, AttributeError):
            pass  # not a SeqReach arm (the humanoid's walk): its steps are not in the floor
    return seconds


def training_of(cell) -> tuple[str | None, tuple | None]:
    """The view a cell's own training saw and what identifies that training among cells (its cached model), or
    ``(None, None)``: it trains nothing of ours (the expert, analyses, a plugin)."""
    from benchmarks.experiments import get_experiment  # lazy: loads the experiment records

    if cell.experiment == "recurrent":
        return "NoHint", (cell.agent, cell.arm, cell.depth, cell.seed, cell.budget, cell.tuning, cell.regime)
    build = get_experiment(cell.experiment).builders.get(cell.agent)
    trainings = getattr(build, "trainings", None)
    if trainings is None:
        return None, None
    return build.view, (tuple(trainings(cell)), cell.arm, cell.source)


def floor_by_experiment(cells, records: dict[str, dict]) -> tuple[dict[str, float], float]:
    """Per experiment, the floor seconds of its finished cells, and the matmul peak it used. A training several cells
    share (one cached model: the depth-4 skill, the pointer check's skill, a transfer's source) is counted once, in
    the first cell of ``cells`` that uses it, as the runner trains it once; twins, which reuse a record, cost none."""
    peak = matmul_peak()
    floors: dict[str, float] = {}
    counted: set = set()
    for cell in cells:
        record = records.get(cell.key)
        if record is None or "twin" in record:
            continue
        view, training = training_of(cell)
        if training is not None and training in counted:
            view = None  # its training is in another cell's floor
        counted.add(training)
        floors[cell.experiment] = floors.get(cell.experiment, 0.0) + cell_floor(cell, record, view, peak)
    return floors, peak
