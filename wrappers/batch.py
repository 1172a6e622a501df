"""Many episodes of one task seen through one agent view, stepped together.

:class:`ViewBatch` is :class:`~seqreach_gym.batch.SeqReachBatch` with a view on
top: the flat views' ``observation`` applied to a whole batch at once, and for
the plan views a :class:`~wrappers.plan.PlanBatch` (every row's plan pointer as
an array) with the view's channel coding. Each row sees exactly what a
``gym.make`` env of the same id would show it, bit for bit (tested on every
view), so the evaluation, demo-collection and RL loops can use it in place of
N envs stepped one by one.

Example:
    >>> batch = ViewBatch(TaskKey("panda", 3, "AgentPointer"), 4)
    >>> obs, infos = batch.reset(seeds=range(4))
    >>> obs.shape, infos[0]["agent_pointer"]
    ((4, 23), 0)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from seqreach_gym.batch import BatchStep, SeqReachBatch
from seqreach_gym.errors import InvalidArgumentError
from seqreach_gym.keys import TASK, TaskKey
from seqreach_gym.registration import make
from wrappers.plan import PlanBatch
from wrappers.table import bare_env_class, get_wrapper_spec, split_view_kwargs

# Keywords gym.make itself reads (not the env's): a batch cannot honour them, so such a task is stepped per env.
GYM_MAKE_KEYWORDS = frozenset({"max_episode_steps", "autoreset", "apply_api_compatibility", "disable_env_checker"})


def batchable(key: TaskKey, env_kwargs: Mapping[str, Any] | None = None) -> bool:
    """Whether ``key`` with ``env_kwargs`` can be stepped as a :class:`ViewBatch` (else: per env, through
    ``gym.make``)."""
    if key.task != TASK or GYM_MAKE_KEYWORDS.intersection(env_kwargs or {}):
        return False
    return key.view is None or get_wrapper_spec(key.view).observes_batches


class ViewBatch:
    """``n`` envs of ``key`` (a SeqReach task, bare or in a batchable view), stepped together.

    Args:
        key: The task and view; :func:`batchable` must hold.
        n: How many envs (rows).
        **kwargs: What ``seqreach_gym.make(key, **kwargs)`` would take: the env's and the view's keywords.

    Attributes:
        envs: The bare envs, one per row (what the DLS expert acts for).
        observation_space, action_space: A row's, as the ``gym.make`` env has them.
    """

    def __init__(self, key: TaskKey, n: int, **kwargs):
        key = TaskKey.coerce(key)
        if not batchable(key, kwargs):
            raise InvalidArgumentError(
                f"{key} with {sorted(kwargs)} cannot be stepped as a batch; step its gym.make envs"
            )
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise InvalidArgumentError(f"n must be an int >= 1, got {n!r}")
        self.key = key
        self.spec = get_wrapper_spec(key.view) if key.view is not None else None
        env_kwargs, view_kwargs = split_view_kwargs(self.spec, kwargs)
        env_class = bare_env_class(key.task, key.view)
        self.envs = [env_class(key.arm, key.depth, **env_kwargs) for _ in range(int(n))]
        self.physics = SeqReachBatch(self.envs)
        # One view instance serves every row: its spaces, its layout and its coding, never its per-episode state.
        self.view = self.spec.wrap(self.envs[0], **view_kwargs) if self.spec is not None else None
        self.plan = PlanBatch(int(n), key.depth, self.view.success_threshold) if self.plan_driven else None
        self.observation_space = (self.view or self.envs[0]).observation_space
        self.action_space = self.envs[0].action_space
        self.n = int(n)

    @property
    def plan_driven(self) -> bool:
        return self.spec is not None and self.spec.plan_driven

    def reset(
        self,
        rows: Sequence[int] | np.ndarray | None = None,
        *,
        seeds: Sequence[int | None] | None = None,
        options: Sequence[dict | None] | None = None,
    ) -> tuple[Any, list[dict[str, Any]]]:
        """Reset ``rows`` (default: all); their views stacked, and each row's reset info."""
        rows = self.physics.rows(rows)
        bare, infos = self.physics.reset(rows, seeds=None if seeds is None else list(seeds), options=options)
        if self.plan_driven:
            self.plan.start(rows, bare["targets"])
            for info in infos:
                info["agent_pointer"] = 0
        return self._observe(rows, bare), infos

    def step(self, actions: np.ndarray, rows: Sequence[int] | np.ndarray | None = None) -> BatchStep:
        """Advance ``rows`` (default: all) one control step; the step's ``observation`` is the rows' views."""
        rows = self.physics.rows(rows)
        out = self.physics.step(actions, rows)
        info = out.info
        if self.plan_driven:
            self.plan.update(rows, out.observation["achieved_goal"])
            info["agent_pointer"] = self.plan.active_index(rows)
        return BatchStep(self._observe(rows, out.observation), out.reward, out.terminated, out.truncated, info)

    def _observe(self, rows: np.ndarray, bare: dict[str, np.ndarray]):
        if self.view is None:
            return bare
        if not self.plan_driven:
            return self.view.observation(bare)
        targets = self.plan.active_target(rows) if self.view.pointer == "agent" else bare["desired_goal"]
        return self.view.observe_batch(bare, targets)

    def close(self) -> None:
        for env in self.envs:
            env.close()


class EnvRows:
    """``n`` ``gym.make`` envs of ``key`` behind :class:`ViewBatch`'s interface, each stepped by its own ``step``.

    It is how a task :func:`batchable` refuses (the mobile families, whose step is per env, or ``gym.make``
    keywords such as ``max_episode_steps``) goes through the evaluation and demo-collection loops, which have one
    path: what they are given answers ``reset(rows, seeds=...)`` and ``step(actions, rows)`` with a
    :class:`~seqreach_gym.batch.BatchStep`, whichever class it is.

    Attributes:
        envs: The ``gym.make`` envs, one per row.
    """

    def __init__(self, key: TaskKey, n: int, **kwargs):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise InvalidArgumentError(f"n must be an int >= 1, got {n!r}")
        self.key = TaskKey.coerce(key)
        self.envs = [make(self.key, **kwargs) for _ in range(int(n))]
        self.observation_space = self.envs[0].observation_space
        self.action_space = self.envs[0].action_space
        self.n = int(n)
        self._all = np.arange(self.n)

    def rows(self, rows: Sequence[int] | np.ndarray | None) -> np.ndarray:
        return self._all if rows is None else np.asarray(rows, dtype=np.int64).reshape(-1)

    def reset(
        self,
        rows: Sequence[int] | np.ndarray | None = None,
        *,
        seeds: Sequence[int | None] | None = None,
        options: Sequence[dict | None] | None = None,
    ) -> tuple[Any, list[dict[str, Any]]]:
        rows = self.rows(rows).tolist()
        seeds = [None] * len(rows) if seeds is None else list(seeds)
        options = [None] * len(rows) if options is None else list(options)
        if not len(seeds) == len(options) == len(rows):
            raise InvalidArgumentError(f"reset got {len(rows)} rows, {len(seeds)} seeds and {len(options)} options")
        outcomes = [self.envs[i].reset(seed=s, options=o) for i, s, o in zip(rows, seeds, options, strict=True)]
        return _stacked([o for o, _ in outcomes]), [info for _, info in outcomes]

    def step(self, actions: np.ndarray, rows: Sequence[int] | np.ndarray | None = None) -> BatchStep:
        rows = self.rows(rows).tolist()
        if len(actions) != len(rows):
            raise InvalidArgumentError(f"step got {len(actions)} actions for {len(rows)} rows")
        steps = [self.envs[i].step(a) for i, a in zip(rows, actions, strict=True)]
        infos = [info for *_, info in steps]
        shared = [k for k in infos[0] if all(k in info for info in infos)] if infos else []
        return BatchStep(
            observation=_stacked([s[0] for s in steps]),
            reward=np.array([s[1] for s in steps], dtype=np.float64),
            terminated=np.array([s[2] for s in steps], dtype=bool),
            truncated=np.array([s[3] for s in steps], dtype=bool),
            info={k: np.array([info[k] for info in infos]) for k in shared},
        )

    def close(self) -> None:
        for env in self.envs:
            env.close()


def _stacked(observations: list):
    if isinstance(observations[0], dict):
        return {k: np.stack([o[k] for o in observations]) for k in observations[0]}
    return np.stack(observations)


def make_batch(key: TaskKey | str, n: int, **kwargs) -> ViewBatch | EnvRows:
    """``n`` envs of ``key`` behind one batch interface: a :class:`ViewBatch` where :func:`batchable` holds (one
    Python call per step for all rows), else :class:`EnvRows` (its ``gym.make`` envs stepped one by one)."""
    key = TaskKey.coerce(key)
    return ViewBatch(key, n, **kwargs) if batchable(key, kwargs) else EnvRows(key, n, **kwargs)


__all__ = ["GYM_MAKE_KEYWORDS", "EnvRows", "ViewBatch", "batchable", "make_batch"]
