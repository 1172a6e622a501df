"""Gymnasium entry point of the agent-view ids (its module name is their ``gym.pprint_registry()`` group)."""

from __future__ import annotations

import gymnasium as gym

from seqreach_gym.keys import TASKS, validate_depth
from seqreach_gym.seqreach import check_registered_depth, time_limited
from wrappers.table import make_wrapped_env


def make_view_env(
    arm: str,
    wrapper: str,
    depth: int | None = None,
    *,
    task: str = "SeqReach",
    registered_depth: int | None = None,
    **kwargs,
) -> gym.Wrapper:
    """The agent view ``wrapper`` of a registered id."""
    family = TASKS[task]
    depth = (family.fixed_depth or 1) if depth is None else validate_depth(depth)  # 0 or False is an error, not K = 1
    check_registered_depth(arm, depth, registered_depth, wrapper, task)
    return time_limited(make_wrapped_env(arm, depth, wrapper, task=task, **kwargs), registered_depth, task)
