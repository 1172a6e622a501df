"""SeqReach: the depth-K sequential-reach task on MuJoCo Menagerie arms.

Importing the package registers ``SeqReach-<arm>-K<n>-v0`` for every arm of
:data:`ARMS` and K in 1..4; Gymnasium 0.29 also registers them on ``import
gymnasium`` through the ``gymnasium.envs`` entry point. The env and model
modules load lazily, since the plugin hook runs while Gymnasium itself is
still importing.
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
)
from seqreach_gym.registration import (
    REGISTERED_DEPTHS,
    base_env_ids,
    env_id,
    parse_env_id,
    register_envs,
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
    "REGISTERED_DEPTHS",
    "SOURCE_ARMS",
    "ArmSpec",
    "InvalidActionError",
    "InvalidDepthError",
    "ModelNotFoundError",
    "SeqReachError",
    "UnknownArmError",
    "base_env_ids",
    "env_id",
    "get_arm",
    "parse_env_id",
    "register_envs",
    "wrapped_env_ids",
    *_LAZY,
]
