"""Evaluation on held-out seeds: episodes side by side, one batched policy call per step.

Only episodes still running are stepped and fed to the policy: a finished
episode costs nothing while the longest one goes on (a vector env would keep
stepping and auto-resetting it). Episode ``i`` is always reset with seed
``seed + i``, so outcomes do not depend on how many run side by side. The
episodes run as one batch (:func:`wrappers.batch.make_batch`): a SeqReach task as a
:class:`~wrappers.batch.ViewBatch` (one Python call per step for all of them),
other families as their ``gym.make`` envs stepped one by one behind the same
interface, so there is one evaluation loop.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from policies.agents import check_agent_serves
from policies.compute import ensure_math
from policies.config import check_seed
from policies.progress import bar
from seqreach_gym.errors import (
    InvalidActionError,
    InvalidArgumentError,
    InvalidTypeError,
)
from seqreach_gym.keys import TaskKey
from wrappers.batch import EnvRows, ViewBatch, make_batch

MAX_SIDE_BY_SIDE = 64  # episodes stepped together (each holds a built env); more run in further batches
POOLED_TASKS = 3  # the envs of this many recent (key, kwargs) stay built for the next evaluation


class EnvPool:
    """Built envs kept for reuse: building one costs milliseconds (two ``MjData`` arenas, Gymnasium's
    space reprs), and a seeded ``reset`` restores an env's whole state, so a reused env plays exactly
    the episode a fresh one would. Each task is kept as one batch (:func:`wrappers.batch.make_batch`, the largest
    taken so far)."""

    def __init__(self, tasks: int | None = None):
        self._tasks = tasks
        self._free: dict[tuple, list] = {}

    @property
    def tasks(self) -> int:
        """How many tasks stay built: the pool's own count, else :data:`POOLED_TASKS` as it is now."""
        return POOLED_TASKS if self._tasks is None else self._tasks

    def take_batch(self, key: TaskKey, env_kwargs: dict, n: int) -> ViewBatch | EnvRows:
        """A batch of ``key`` with at least ``n`` rows (its first ``n`` are the ones to use)."""
        slot = (key, tuple(sorted(env_kwargs.items())))
        free = self._free.pop(slot, [])
        self._free[slot] = free  # most recently used last
        while len(self._free) > self.tasks:
            for held in self._free.pop(next(iter(self._free))):
                held.close()
        if free and free[0].n >= n:
            return free.pop()
        for held in free:
            held.close()
        free.clear()
        return make_batch(key, n, **env_kwargs)

    def give_back_batch(self, key: TaskKey, env_kwargs: dict, batch: ViewBatch | EnvRows) -> None:
        self._free.setdefault((key, tuple(sorted(env_kwargs.items()))), []).append(batch)


ENV_POOL = EnvPool()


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
            raise InvalidArgumentError("success, subgoals_reached and lengths must have one entry per episode")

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


class EpisodeBatch:
    """The envs of the episodes still running; ``envs`` shrinks as episodes end (what the expert acts for)."""

    def __init__(self, envs: list[gym.Env]):
        self.all_envs = envs
        self.active = np.arange(len(envs))

    @property
    def envs(self) -> list[gym.Env]:
        return [self.all_envs[i] for i in self.active]


def _rows(state, rows: np.ndarray):
    """The batch rows of a recurrent state: SB3's layout, ``(layers, n_envs, dim)`` arrays or tuples of them."""
    if state is None:
        return None
    if isinstance(state, tuple):
        return tuple(s[:, rows] for s in state)
    return state[:, rows]


def _take_rows(observation, rows: np.ndarray):
    if isinstance(observation, dict):
        return {k: v[rows] for k, v in observation.items()}
    return observation[rows]


def _run_batch(
    agent, key: TaskKey, seeds: range, build: Callable | None, env_kwargs: dict, shown
) -> tuple[np.ndarray, ...]:
    """The episodes of ``seeds`` side by side, as one batch of the task (:func:`wrappers.batch.make_batch`): only
    running episodes are stepped and shown to the agent."""
    n = len(seeds)
    views = ENV_POOL.take_batch(key, env_kwargs, n)
    batch = EpisodeBatch(views.envs[:n])
    try:
        if build is not None:
            agent = _build_from_batch(build, batch)
        rows = np.arange(n)
        observations, _ = views.reset(rows, seeds=list(seeds))
        success, reached, lengths = np.zeros(n, bool), np.zeros(n, np.int64), np.zeros(n, np.int64)
        state, episode_start = None, np.ones(n, dtype=bool)
        while len(rows):
            actions, state = predicted(
                agent.predict(observations, state=state, episode_start=episode_start, deterministic=True), len(rows)
            )
            out = views.step(_batched_actions(actions, len(rows), views.action_space.shape), rows)
            lengths[rows] += 1
            observations, done = out.observation, out.done
            if done.any():
                ended = rows[done]
                success[ended], reached[ended] = out.info["is_success"][done], out.info["subgoals_reached"][done]
                shown.update(len(ended))
                still = np.flatnonzero(~done)
                rows, observations, state = rows[still], _take_rows(observations, still), _rows(state, still)
                batch.active = rows
            episode_start = np.zeros(len(rows), dtype=bool)
        return success, reached, lengths
    finally:
        ENV_POOL.give_back_batch(key, env_kwargs, views)


def evaluate(
    agent,
    key: TaskKey | str,
    *,
    n_episodes: int = 60,
    seed: int,
    env_kwargs: dict | None = None,
    progress: bool | None = None,
) -> EvalResult:
    """Run ``n_episodes`` episodes of ``key`` (seeds ``seed .. seed + n - 1``) side by side.

    ``agent`` is anything with SB3's ``predict``, or a factory that builds one
    from the episodes' envs (``DLSExpert`` itself, for the expert). Recurrent
    agents get their state back each step (rows of finished episodes dropped)
    and ``episode_start`` at resets. At most :data:`MAX_SIDE_BY_SIDE` episodes
    run at once; further ones run in later batches with their own seeds.
    ``env_kwargs`` go to every env (e.g. ``{"target_sampling": "workspace"}``). With ``$SEQREACH_MATH`` set, the
    process's math path is pinned first (:func:`policies.pin_math`).
    """
    ensure_math()
    key = TaskKey.coerce(key)
    if isinstance(n_episodes, bool) or not isinstance(n_episodes, (int, np.integer)) or n_episodes < 1:
        raise InvalidArgumentError(f"n_episodes must be an int >= 1, got {n_episodes!r}")
    seed = check_seed(seed)
    if not callable(getattr(agent, "predict", None)) and not callable(agent):
        raise InvalidArgumentError(
            "agent must answer SB3's predict(observation, state, episode_start, deterministic), or be a factory that "
            f"builds such an agent from the episodes' envs (as DLSExpert is); got {type(agent).__name__}"
        )
    build = agent if isinstance(agent, type) or not hasattr(agent, "predict") else None
    if build is None:
        check_agent_serves(agent, key)  # before any env is built
    shown = bar(n_episodes, f"evaluate {key}", progress, unit="episode")
    parts = [
        _run_batch(
            agent,
            key,
            range(seed + start, seed + min(start + MAX_SIDE_BY_SIDE, n_episodes)),
            build,
            env_kwargs or {},
            shown,
        )
        for start in range(0, n_episodes, MAX_SIDE_BY_SIDE)
    ]
    shown.close()
    success, reached, lengths = (np.concatenate(column) for column in zip(*parts, strict=True))
    return EvalResult(key, seed, success, reached, lengths)


_PREDICT_CONTRACT = (
    "predict must return (actions, state), SB3's pair: actions of shape (n, *action_shape) for a batch of n "
    "observations, and state None or a recurrent state in SB3's layout, an array of shape (layers, n, dim) or a "
    "tuple of such arrays"
)


def predicted(answer, n: int) -> tuple:
    """``predict``'s ``answer`` for a batch of ``n`` as ``(actions, state)``; :class:`InvalidActionError` names how it
    breaks SB3's contract otherwise (the state's rows are what evaluation keeps per episode)."""
    if not isinstance(answer, tuple) or len(answer) != 2:
        got = type(answer).__name__
        if hasattr(answer, "shape"):
            got += f" of shape {tuple(answer.shape)}"
        elif isinstance(answer, tuple):
            got += f" of {len(answer)} items"
        raise InvalidActionError(f"{_PREDICT_CONTRACT}; it returned a {got}")
    actions, state = answer
    parts = state if isinstance(state, tuple) else (state,)
    if state is not None and not all(hasattr(p, "shape") and len(p.shape) >= 2 and p.shape[1] == n for p in parts):
        shown = [tuple(p.shape) if hasattr(p, "shape") else type(p).__name__ for p in parts]
        raise InvalidActionError(f"{_PREDICT_CONTRACT} (n = {n}); its state was {shown}")
    return actions, state


def _batched_actions(actions, n: int, shape: tuple[int, ...]) -> np.ndarray:
    """``predict``'s answer to a batch of ``n`` observations as ``(n, *shape)`` actions; one unbatched action
    is accepted when ``n`` is 1, anything else is an :class:`InvalidActionError` saying what was asked."""
    actions = np.asarray(actions)
    if actions.shape == (n, *shape):
        return actions
    if n == 1 and actions.shape == tuple(shape):
        return actions[None]
    raise InvalidActionError(
        f"predict got a batch of {n} observations and must return {n} actions of shape {tuple(shape)} "
        f"(an array of shape {(n, *shape)}); it returned shape {actions.shape}"
    )


def _build_from_batch(factory: Callable, batch: EpisodeBatch):
    agent = factory(batch)
    if not hasattr(agent, "predict"):
        raise InvalidTypeError(f"evaluate() needs an object with SB3's predict, or a factory of one; got {factory!r}")
    return agent
