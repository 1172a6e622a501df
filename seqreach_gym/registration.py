"""Gymnasium ids for every arm, depth and agent view, made in one loop.

Gymnasium runs :func:`register_envs` from its ``gymnasium.envs`` plugin hook while
``import gymnasium`` is still running, so this module imports only the arm table
and the keys: every entry point is a string, resolved when an env is made.

Ids:

* ``SeqReach-<arm>-K<n>-v0`` and ``SeqReach-<arm>-K<n>-<View>-v0`` for K in
  :data:`REGISTERED_DEPTHS`, with ``max_episode_steps = 90 K``; the same for
  the base-navigation family ``Goto-<base>-K<n>[-<View>]-v0`` (150 steps a
  waypoint) and ``WalkReach-<body>[-<View>]-v0`` (its fixed two phases);
* ``SeqReach-<arm>-v0`` and ``SeqReach-<arm>-<View>-v0`` (and ``Goto-...``),
  generic ids that take any depth as a keyword (``gym.make("SeqReach-panda-v0", depth=6)``);
* any other depth on demand: :func:`make` (or :func:`register_key`) registers
  ``SeqReach-<arm>-K<n>[-<View>]-v0`` for a :class:`~seqreach_gym.keys.TaskKey`.
"""

from __future__ import annotations

from typing import Any

from seqreach_gym.keys import REGISTERED_DEPTHS, STEPS_PER_SUBGOAL, TASK, TASKS, TaskKey, env_id

# The module name is the group ``gym.pprint_registry()`` lists the ids under.
TASK_ENTRY_POINT = "seqreach_gym.seqreach:make_task_env"
VIEW_ENTRY_POINT = "wrappers.seqreach:make_view_env"


def max_episode_steps(depth: int, task: str = TASK) -> int:
    """The time budget of a depth-K episode: 90 K control steps for SeqReach (see ``TaskFamily``)."""
    return TASKS[task].max_episode_steps(depth)


def registered_keys() -> list[TaskKey]:
    """The keys of every depth-specific registered id: families x bodies x depths x (bare, views)."""
    return [
        TaskKey(body, depth, view, family.name)
        for family in TASKS.values()
        for body in family.bodies
        for depth in ((family.fixed_depth,) if family.fixed_depth else REGISTERED_DEPTHS)
        for view in (None, *family.views)
    ]


def base_env_ids(task: str = TASK) -> list[str]:
    """Every depth-specific bare-task id of a family (SeqReach: arms x depths)."""
    return [key.env_id() for key in registered_keys() if key.view is None and key.task == task]


def wrapped_env_ids(task: str = TASK) -> list[str]:
    """Every depth-specific agent-view id of a family (SeqReach: arms x depths x views)."""
    return [key.env_id() for key in registered_keys() if key.view is not None and key.task == task]


def all_env_ids() -> list[str]:
    """Every registered id of every family, depth-free ids included."""
    return [key.env_id() for key in registered_keys()] + generic_env_ids()


def generic_env_id(arm: str, view: str | None = None, task: str = TASK) -> str:
    """The depth-free id of ``arm`` (and ``view``), which takes ``depth=`` as a keyword."""
    TaskKey(arm, 1, view, task)  # validates arm and view
    return f"{task}-{arm}-v0" if view is None else f"{task}-{arm}-{view}-v0"


def generic_env_ids() -> list[str]:
    return [
        generic_env_id(body, view, family.name)
        for family in TASKS.values()
        if family.fixed_depth is None
        for body in family.bodies
        for view in (None, *family.views)
    ]


def _entry_kwargs(key: TaskKey) -> tuple[str, dict[str, Any]]:
    if key.view is None:
        return TASK_ENTRY_POINT, {"arm": key.arm, "task": key.task}
    return VIEW_ENTRY_POINT, {"arm": key.arm, "wrapper": key.view, "task": key.task}


def register_key(key: TaskKey) -> str:
    """Register ``key``'s depth-specific id if it is not yet (any K in 1..MAX_DEPTH); returns the id."""
    # lazy: importing gymnasium runs this module's register_envs (its plugin hook): a circle at the top
    from gymnasium.envs.registration import register, registry

    name = key.env_id()
    if name not in registry:
        entry_point, kwargs = _entry_kwargs(key)
        register(
            id=name,
            entry_point=entry_point,
            max_episode_steps=max_episode_steps(key.depth, key.task),
            kwargs={**kwargs, "depth": key.depth, "registered_depth": key.depth},
        )
    return name


def register_envs() -> None:
    """Registers every id once; safe to call again (Gymnasium's plugin hook and ``import`` both do)."""
    # lazy: importing gymnasium runs this module's register_envs (its plugin hook): a circle at the top
    from gymnasium.envs.registration import register, registry

    for key in registered_keys():
        register_key(key)
    for family in TASKS.values():
        if family.fixed_depth is not None:
            continue
        for body in family.bodies:
            for view in (None, *family.views):
                name = generic_env_id(body, view, family.name)
                if name not in registry:
                    entry_point, kwargs = _entry_kwargs(TaskKey(body, 1, view, family.name))
                    register(id=name, entry_point=entry_point, kwargs=kwargs)


def make(key: TaskKey | str, **kwargs):
    """``gym.make`` of ``key`` (a :class:`TaskKey` or an env id, a depth-free one with ``depth=``), registering its
    id first if needed."""
    # lazy: importing gymnasium runs this module's register_envs (its plugin hook): a circle at the top
    import gymnasium as gym

    key, kwargs = TaskKey.resolve(key, kwargs)
    return gym.make(register_key(key), **kwargs)


__all__ = [
    "REGISTERED_DEPTHS",
    "all_env_ids",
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
