"""Gymnasium entry point of the bare-task ids (its module name is their ``gym.pprint_registry()`` group)."""

from __future__ import annotations

import importlib

import gymnasium as gym

from seqreach_gym._spec import DepthTimeLimit
from seqreach_gym.errors import RegisteredDepthError
from seqreach_gym.keys import TASK, TASKS, TaskKey, validate_depth
from seqreach_gym.registration import generic_env_id, max_episode_steps

# Each family's env class, by dotted path (imported when one is made).
TASK_ENVS = {
    "SeqReach": "seqreach_gym.env:SeqReachGoalEnv",
    "Goto": "seqreach_gym.goto:GotoEnv",
    "WalkReach": "seqreach_gym.walkreach:WalkReachEnv",
}


def task_env_class(task: str) -> type[gym.Env]:
    module, name = TASK_ENVS[task].split(":")
    return getattr(importlib.import_module(module), name)


def check_registered_depth(
    arm: str, depth: int, registered_depth: int | None, view: str | None = None, task: str = TASK
) -> None:
    """A depth-specific id carries a ``TimeLimit`` of its depth's budget, so its depth cannot be overridden."""
    if registered_depth is not None and depth != registered_depth:
        name = TaskKey(arm, registered_depth, view, task).env_id()
        raise RegisteredDepthError(
            f"{name} is registered for K={registered_depth} (with a TimeLimit of "
            f"{max_episode_steps(registered_depth, task)} steps), got depth={depth!r}; for another depth use "
            f"gym.make({generic_env_id(arm, view, task)!r}, depth={depth!r}) or "
            f"seqreach_gym.make(TaskKey({arm!r}, {depth!r}, {view!r}))"
        )


def time_limited(env: gym.Env, registered_depth: int | None, task: str = TASK) -> gym.Env:
    """What an entry point returns: ``env``, whose truncation is left to a ``TimeLimit``.

    A depth-specific id's ``TimeLimit`` is Gymnasium's (``max_episode_steps`` in its
    spec, 90 K for SeqReach, or ``gym.make``'s argument). A depth-free id gets its
    depth's limit here, as a :class:`~seqreach_gym._spec.DepthTimeLimit`.
    """
    env.unwrapped.truncates_itself = False
    if registered_depth is not None:
        return env
    return DepthTimeLimit(env, max_episode_steps(env.unwrapped.depth, task))


def make_task_env(
    arm: str, depth: int | None = None, *, task: str = TASK, registered_depth: int | None = None, **kwargs
) -> gym.Env:
    """The bare task of a registered id (a :class:`~seqreach_gym.env.SeqReachGoalEnv` for SeqReach)."""
    depth = (
        (TASKS[task].fixed_depth or 1) if depth is None else validate_depth(depth)
    )  # 0 or False is an error, not K = 1
    check_registered_depth(arm, depth, registered_depth, task=task)
    return time_limited(task_env_class(task)(arm, depth, **kwargs), registered_depth, task)
