"""Gymnasium entry point of the bare-task ids (its module name is their ``gym.pprint_registry()`` group)."""

from __future__ import annotations

from seqreach_gym.env import SeqReachGoalEnv
from seqreach_gym.errors import RegisteredDepthError
from seqreach_gym.keys import TaskKey
from seqreach_gym.registration import generic_env_id, max_episode_steps


def check_registered_depth(arm: str, depth: int, registered_depth: int | None, view: str | None = None) -> None:
    """A depth-specific id carries a ``TimeLimit`` of 90 K steps, so its depth cannot be overridden."""
    if registered_depth is not None and depth != registered_depth:
        name = TaskKey(arm, registered_depth, view).env_id()
        raise RegisteredDepthError(
            f"{name} is registered for K={registered_depth} (with a TimeLimit of "
            f"{max_episode_steps(registered_depth)} steps), got depth={depth!r}; for another depth use "
            f"gym.make({generic_env_id(arm, view)!r}, depth={depth!r}) or "
            f"seqreach_gym.make(TaskKey({arm!r}, {depth!r}, {view!r}))"
        )


def make_task_env(arm: str, depth: int = 1, *, registered_depth: int | None = None, **kwargs) -> SeqReachGoalEnv:
    """The bare task (a :class:`~seqreach_gym.env.SeqReachGoalEnv`) of a registered id."""
    check_registered_depth(arm, depth, registered_depth)
    return SeqReachGoalEnv(arm, depth, **kwargs)
