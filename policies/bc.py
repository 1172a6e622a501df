"""Behavior cloning with imitation's BC, seeded end to end."""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import gymnasium as gym
import numpy as np
import torch as th
from imitation.algorithms import bc
from imitation.data import rollout
from imitation.data.types import Trajectory
from imitation.util import logger as imit_logger

from policies.agents import BCAgent
from policies.config import AgentConfig
from policies.demos import split_at_pointer_advances
from policies.network import SeqReachPolicy, build_policy
from seqreach_gym.errors import DemoMismatchError
from seqreach_gym.keys import TaskKey
from seqreach_gym.registration import make
from wrappers.table import get_wrapper_spec


def check_demos(key: TaskKey, demos: Sequence[Trajectory], env: gym.Env) -> None:
    """:class:`DemoMismatchError` unless ``demos`` are non-empty and in ``env``'s spaces."""
    if len(demos) == 0:
        raise DemoMismatchError(f"no demonstrations given for {key}")
    obs_shape, act_shape = env.observation_space.shape, env.action_space.shape
    for i, traj in enumerate(demos):
        obs = traj.obs
        if not isinstance(obs, np.ndarray) or obs.shape[1:] != obs_shape or traj.acts.shape[1:] != act_shape:
            got = getattr(obs, "shape", type(obs).__name__)
            raise DemoMismatchError(
                f"demo {i} does not match {key}: observations {got} / actions {traj.acts.shape}, expected "
                f"(T+1, *{obs_shape}) / (T, *{act_shape}); record demos with collect_demos({str(key)!r}, ...)"
            )
        if not (np.all(np.isfinite(obs)) and np.all(np.isfinite(traj.acts))):
            raise DemoMismatchError(f"demo {i} for {key} holds NaN or inf observations or actions")


def training_trajectories(view: str, demos: Sequence[Trajectory]) -> list[Trajectory]:
    """What BC trains on: the rollouts, or for a plan-driven view their per-subgoal reach segments."""
    if get_wrapper_spec(view).plan_driven:
        return [segment for traj in demos for segment in split_at_pointer_advances(traj)]
    return list(demos)


def fit_bc(policy: SeqReachPolicy, env: gym.Env, demos: Sequence[Trajectory], config: AgentConfig, *, seed: int) -> None:
    """Train ``policy`` in place on ``demos`` with imitation's BC.

    imitation's ``rng`` does not seed torch, so torch is seeded here too: the
    same seed gives the same minibatch order and bit-identical weights.
    """
    transitions = rollout.flatten_trajectories(list(demos))
    policy.encoder.fit_normalization(transitions.obs)
    th.manual_seed(seed)
    trainer = bc.BC(
        observation_space=env.observation_space,
        action_space=env.action_space,
        rng=np.random.default_rng(seed),
        policy=policy,
        demonstrations=transitions,
        # imitation refuses a dataset smaller than one batch (tiny budgets, e.g. 3 rollouts)
        batch_size=min(config.batch_size, len(transitions)),
        optimizer_kwargs={"lr": config.learning_rate},
        ent_weight=config.ent_weight,
        l2_weight=config.l2_weight,
        device="cpu",
        custom_logger=imit_logger.configure(format_strs=[]),
    )
    if config.n_epochs > 0:  # imitation's loop fails on an empty budget
        with warnings.catch_warnings():  # imitation 1.0.0 logs its loss tensors with float(); harmless
            warnings.filterwarnings("ignore", message="Converting a tensor with requires_grad=True")
            trainer.train(n_epochs=config.n_epochs, progress_bar=False, log_interval=10**9)
    policy.set_training_mode(False)


def train_bc(key: TaskKey | str, demos: Sequence[Trajectory], *, seed: int, config: AgentConfig | None = None) -> BCAgent:
    """Behavior-clone the agent whose view is ``key`` (a key with a view, or its env id).

    Flat views (Hint = oracle-flat, NoHint = reactive) train on whole rollouts;
    plan-driven views (AgentPointer, Token, Latent) train the deliberative
    agent's depth-1 reach skill on the rollouts' per-subgoal segments.
    """
    config = config or AgentConfig()
    key = TaskKey.coerce(key)
    if key.view is None:
        raise DemoMismatchError(f"{key} is the bare task; train on an agent view such as {key.with_view('NoHint')}")
    env = make(key)
    check_demos(key, demos, env)
    policy = build_policy(env.observation_space, env.action_space, config, seed=seed)
    fit_bc(policy, env, training_trajectories(key.view, demos), config, seed=seed)
    env.close()
    return BCAgent(policy=policy, key=key, config=config)
