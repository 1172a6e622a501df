"""Evaluation on held-out seeds: every episode in one vector env, one batched policy call per step."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from policies.agents import check_agent_serves
from seqreach_gym.keys import TaskKey
from seqreach_gym.registration import make


@dataclass(frozen=True)
class EvalResult:
    """Per-episode outcomes of one evaluation; arrays have shape ``(n_episodes,)``.

    Attributes:
        key: Where the agent was evaluated.
        seed: Episode ``i`` was reset with seed ``seed + i``.
        success: Whether each episode reached all K subgoals.
        subgoals_reached: Subgoals reached in each episode.
        lengths: Control steps of each episode.
    """

    key: TaskKey
    seed: int
    success: np.ndarray
    subgoals_reached: np.ndarray
    lengths: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.success)
        if not (len(self.subgoals_reached) == len(self.lengths) == n):
            raise ValueError("success, subgoals_reached and lengths must have one entry per episode")

    @property
    def n_episodes(self) -> int:
        return len(self.success)

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.success))

    def to_dict(self) -> dict:
        return {
            "env_id": self.key.env_id(),
            "seed": self.seed,
            "success_rate": self.success_rate,
            "n_episodes": self.n_episodes,
            "success": self.success.astype(int).tolist(),
            "subgoals_reached": self.subgoals_reached.tolist(),
            "lengths": self.lengths.tolist(),
        }


def make_eval_venv(key: TaskKey, n_envs: int) -> DummyVecEnv:
    return DummyVecEnv([lambda: make(key) for _ in range(n_envs)])


def evaluate(agent, key: TaskKey | str, *, n_episodes: int = 60, seed: int) -> EvalResult:
    """Run ``n_episodes`` episodes of ``key`` (seeds ``seed .. seed + n - 1``) side by side.

    ``agent`` is anything with SB3's ``predict``, or a factory that builds one
    from the vector env (``DLSExpert`` itself, for the expert). Recurrent
    agents get their state back each step and ``episode_start`` at resets.
    """
    key = TaskKey.coerce(key)
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    venv = make_eval_venv(key, n_episodes)
    if isinstance(agent, type) or not hasattr(agent, "predict"):
        agent = _build_from_venv(agent, venv)
    check_agent_serves(agent, key)
    venv.seed(seed)
    obs = venv.reset()
    finished = np.zeros(n_episodes, dtype=bool)
    success = np.zeros(n_episodes, dtype=bool)
    reached = np.zeros(n_episodes, dtype=np.int64)
    lengths = np.zeros(n_episodes, dtype=np.int64)
    state, episode_start = None, np.ones(n_episodes, dtype=bool)
    while not finished.all():
        actions, state = agent.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        obs, _, dones, infos = venv.step(actions)
        lengths += ~finished
        for i in np.flatnonzero(dones & ~finished):
            success[i] = bool(infos[i]["is_success"])
            reached[i] = int(infos[i]["subgoals_reached"])
        finished |= dones
        episode_start = dones
    venv.close()
    return EvalResult(key, seed, success, reached, lengths)


def _build_from_venv(factory: Callable[[VecEnv], object], venv: VecEnv):
    agent = factory(venv)
    if not hasattr(agent, "predict"):
        raise TypeError(f"evaluate() needs an object with SB3's predict, or a factory of one; got {factory!r}")
    return agent
