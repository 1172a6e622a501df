"""A reactive agent with a fixed window of history, as an agent plugin: the cheapest memory there is.

The agent sees the last ``N_FRAMES`` observations of the reactive (NoHint) view
stacked, oldest first (frame stacking; the first observation of an episode
fills the window), and an MLP of the shared architecture maps the window to an
action. It is behavior-cloned under the benchmark's protocol: the same
demonstrations, seed and :class:`~policies.config.AgentConfig` as the paper's
agents in each cell, by the same BC trainer. Its question is Table 2's: does a
fixed window of history do what the GRU could not, tracking which subgoal is
active?

Score it beside the paper's agents::

    python benchmarks/run.py --profile paper --experiments within,cross \\
        --agent-plugin examples/history_mlp.py:build --agent-name history_mlp

For ``cross`` it adapts as the paper's flat agents do (:func:`adapt`): the
source arm's trunk, frozen, under a fresh encoder and head trained on the
target arm's demonstrations.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
from gymnasium import spaces
from imitation.data.types import Trajectory

from policies.bc import fit_bc
from policies.config import AgentConfig, TrainStats
from policies.network import SeqReachPolicy, build_policy
from seqreach_gym.keys import TaskKey
from seqreach_gym.registration import make

N_FRAMES = 4


def stacked(observations: np.ndarray, n: int = N_FRAMES) -> np.ndarray:
    """``(T, d)`` observations of one episode as ``(T, n * d)`` windows, oldest first; before the start, the first."""
    index = np.maximum(np.arange(len(observations))[:, None] + np.arange(-n + 1, 1)[None], 0)
    return observations[index].reshape(len(observations), -1)


def stacked_space(space: spaces.Box, n: int = N_FRAMES) -> spaces.Box:
    return spaces.Box(np.tile(space.low, n), np.tile(space.high, n), dtype=space.dtype)


class HistoryMLPAgent:
    """A BC policy on windows of the last ``n`` observations; the window is the recurrent ``state``.

    ``state`` has SB3's recurrent layout, ``(1, n_envs, n * d)``, so the evaluation
    loop keeps each episode's window, drops finished rows and restarts it at
    ``episode_start``.
    """

    kind = "history_mlp"

    def __init__(self, policy: SeqReachPolicy, key: TaskKey, n: int, train_stats: TrainStats):
        self.policy, self.key, self.n, self.train_stats = policy, key, n, train_stats

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        obs = obs[None] if single else obs
        rows, d = obs.shape
        if state is None:
            window = np.repeat(obs[:, None], self.n, axis=1)
        else:
            window = np.concatenate([np.asarray(state[0]).reshape(rows, self.n, d)[:, 1:], obs[:, None]], axis=1)
            if episode_start is not None:
                fresh = np.asarray(episode_start, dtype=bool)
                window[fresh] = np.repeat(obs[fresh][:, None], self.n, axis=1)
        actions, _ = self.policy.predict(window.reshape(rows, -1), deterministic=deterministic)
        return (actions[0] if single else actions), window.reshape(1, rows, -1)


def _fit(key: TaskKey, demos: list[Trajectory], seed: int, config: AgentConfig, trunk=None) -> HistoryMLPAgent:
    env = make(key)
    space = stacked_space(env.observation_space)
    env.close()
    windows = [Trajectory(stacked(t.obs), t.acts, None, terminal=t.terminal) for t in demos]
    policy = build_policy(space, env.action_space, config, seed=seed)
    if trunk is not None:  # the source arm's trunk, frozen, as policies.transfer does for the flat agents
        policy.trunk.load_state_dict(trunk.state_dict())
        for parameter in policy.trunk.parameters():
            parameter.requires_grad_(False)
    stats = fit_bc(
        policy, SimpleNamespace(observation_space=space, action_space=env.action_space), windows, config, seed=seed
    )
    return HistoryMLPAgent(policy, key, N_FRAMES, stats)


def build(key: TaskKey, demos: list[Trajectory], seed: int, config: AgentConfig) -> HistoryMLPAgent:
    """The plugin factory: BC on this cell's demonstrations, in windows."""
    return _fit(key, demos, seed, config)


def adapt(agent: HistoryMLPAgent, key: TaskKey, demos: list[Trajectory], seed: int, config: AgentConfig):
    """Cross morphology: the source agent's trunk, frozen, under a fresh encoder and head for the target arm."""
    return _fit(key, demos, seed, config, trunk=agent.policy.trunk)


build.view = "NoHint"
