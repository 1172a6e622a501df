"""SeqReach: the depth-K sequential-reach task on MuJoCo Menagerie arms.

Importing the package registers ``SeqReach-<arm>-K<n>-v0`` (and the agent-view
ids) for every arm of :data:`ARMS` and K in 1..4; Gymnasium 0.29 also registers
them on ``import gymnasium`` through the ``gymnasium.envs`` entry point, which
imports only the arm table, the keys and the registration module. The env and
model modules load lazily.
"""

from __future__ import annotations

import importlib
from typing import Any

from seqreach_gym.arms import ARMS, SOURCE_ARMS, ArmSpec, get_arm
from seqreach_gym.errors import (
    InvalidActionError,
    InvalidDepthError,
    ModelNotFoundError,
    SeqReachError,
    UnknownArmError,
    UnknownEnvIdError,
    UnknownWrapperError,
)
from seqreach_gym.keys import MAX_DEPTH, REGISTERED_DEPTHS, VIEW_NAMES, TaskKey, env_id
from seqreach_gym.registration import (
    base_env_ids,
    generic_env_id,
    generic_env_ids,
    make,
    register_envs,
    register_key,
    wrapped_env_ids,
)

_LAZY = {
    "SeqReachEnv": "seqreach_gym.env",
    "SeqReachGoalEnv": "seqreach_gym.env",
    "goal_distance": "seqreach_gym.distance",
    "ArmModel": "seqreach_gym.models",
    "load_arm_model": "seqreach_gym.models",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'seqreach_gym' has no attribute {name!r}")


register_envs()

__all__ = [
    "ARMS",
    "MAX_DEPTH",
    "REGISTERED_DEPTHS",
    "SOURCE_ARMS",
    "VIEW_NAMES",
    "ArmSpec",
    "InvalidActionError",
    "InvalidDepthError",
    "ModelNotFoundError",
    "SeqReachError",
    "TaskKey",
    "UnknownArmError",
    "UnknownEnvIdError",
    "UnknownWrapperError",
    "base_env_ids",
    "env_id",
    "generic_env_id",
    "generic_env_ids",
    "get_arm",
    "make",
    "register_envs",
    "register_key",
    "wrapped_env_ids",
    *_LAZY,
]
