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

try:
    # gymnasium-robotics 1.2.x prints a notice that its Adroit envs' rewards changed, each time its module runs (twice
    # in a process that imports gymnasium). SeqReach never uses those envs, and Gymnasium's plugin hook imports this
    # package in every process that imports gymnasium, before or beside gymnasium-robotics' own: that notice alone is
    # dropped here (any other notice stays).
    from farama_notifications import notifications as _notifications

    for _version, _text in list(_notifications.get("gymnasium_robotics", {}).items()):
        if "Adroit" in _text:
            del _notifications["gymnasium_robotics"][_version]
except ImportError:  # pragma: no cover - gymnasium always brings it
    pass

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
