"""Gymnasium ids for every arm, depth and agent view, made in one loop.

Gymnasium runs :func:`register_envs` from its ``gymnasium.envs`` plugin hook while
``import gymnasium`` is still running, so this module imports only the arm table
and the keys: every entry point is a string, resolved when an env is made.

Ids:

* ``SeqReach-<arm>-K<n>-v0`` and ``SeqReach-<arm>-K<n>-<View>-v0`` for K in
  :data:`REGISTERED_DEPTHS`, with ``max_episode_steps = 90 K``;
* ``SeqReach-<arm>-v0`` and ``SeqReach-<arm>-<View>-v0``, generic ids that take
  any depth as a keyword (``gym.make("SeqReach-panda-v0", depth=6)``);
* any other depth on demand: :func:`make` (or :func:`register_key`) registers
  ``SeqReach-<arm>-K<n>[-<View>]-v0`` for a :class:`~seqreach_gym.keys.TaskKey`.
"""

from __future__ import annotations

from typing import Any

from seqreach_gym.arms import ARMS
from seqreach_gym.keys import REGISTERED_DEPTHS, TASK, VIEW_NAMES, TaskKey, env_id

# The module name is the group ``gym.pprint_registry()`` lists the ids under.
TASK_ENTRY_POINT = "seqreach_gym.seqreach:make_task_env"
VIEW_ENTRY_POINT = "wrappers.seqreach:make_view_env"
STEPS_PER_SUBGOAL = 90


def max_episode_steps(depth: int) -> int:
    """The time budget of a depth-K episode: 90 K control steps."""
    return STEPS_PER_SUBGOAL * depth


def registered_keys() -> list[TaskKey]:
    """The keys of every depth-specific registered id: arms x depths x (bare, views)."""
    return [TaskKey(arm, depth, view) for arm in ARMS for depth in REGISTERED_DEPTHS for view in (None, *VIEW_NAMES)]


def base_env_ids() -> list[str]:
    """Every depth-specific bare-task id: arms x depths."""
    return [key.env_id() for key in registered_keys() if key.view is None]


def wrapped_env_ids() -> list[str]:
    """Every depth-specific agent-view id: arms x depths x views."""
    return [key.env_id() for key in registered_keys() if key.view is not None]


def generic_env_id(arm: str, view: str | None = None) -> str:
    """The depth-free id of ``arm`` (and ``view``), which takes ``depth=`` as a keyword."""
    TaskKey(arm, 1, view)  # validates arm and view
    return f"{TASK}-{arm}-v0" if view is None else f"{TASK}-{arm}-{view}-v0"


def generic_env_ids() -> list[str]:
    return [generic_env_id(arm, view) for arm in ARMS for view in (None, *VIEW_NAMES)]


def _entry_kwargs(key: TaskKey) -> tuple[str, dict[str, Any]]:
    if key.view is None:
        return TASK_ENTRY_POINT, {"arm": key.arm}
    return VIEW_ENTRY_POINT, {"arm": key.arm, "wrapper": key.view}


def register_key(key: TaskKey) -> str:
    """Register ``key``'s depth-specific id if it is not yet (any K in 1..MAX_DEPTH); returns the id."""
    from gymnasium.envs.registration import register, registry

    name = key.env_id()
    if name not in registry:
        entry_point, kwargs = _entry_kwargs(key)
        register(
            id=name,
            entry_point=entry_point,
            max_episode_steps=max_episode_steps(key.depth),
            kwargs={**kwargs, "depth": key.depth, "registered_depth": key.depth},
        )
    return name


def register_envs() -> None:
    """Registers every id once; safe to call again (Gymnasium's plugin hook and ``import`` both do)."""
    from gymnasium.envs.registration import register, registry

    for key in registered_keys():
        register_key(key)
    for arm in ARMS:
        for view in (None, *VIEW_NAMES):
            name = generic_env_id(arm, view)
            if name not in registry:
                entry_point, kwargs = _entry_kwargs(TaskKey(arm, 1, view))
                register(id=name, entry_point=entry_point, kwargs=kwargs)


def make(key: TaskKey | str, **kwargs):
    """``gym.make`` of ``key`` (a :class:`TaskKey` or an env id), registering its id first if needed."""
    import gymnasium as gym

    return gym.make(register_key(TaskKey.coerce(key)), **kwargs)


__all__ = [
    "REGISTERED_DEPTHS",
    "STEPS_PER_SUBGOAL",
    "base_env_ids",
    "env_id",
    "generic_env_id",
    "generic_env_ids",
    "make",
    "max_episode_steps",
    "register_envs",
    "register_key",
    "registered_keys",
    "wrapped_env_ids",
]
