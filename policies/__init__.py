"""Agents of the suite: the DLS expert, behavior-cloned flat and deliberative agents,
recurrent controls, cross-morphology transfer, evaluation and checkpoints.

Names load on first use, so ``import policies.config`` (or a CLI's ``--help``)
does not pay for torch, SB3 and imitation.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "Agent": "policies.agents",
    "BCAgent": "policies.agents",
    "DeliberativeAgent": "policies.agents",
    "train_bc": "policies.bc",
    "AGENT_KINDS": "policies.checkpoints",
    "load": "policies.checkpoints",
    "save": "policies.checkpoints",
    "AgentConfig": "policies.config",
    "TrainStats": "policies.config",
    "collect_demos": "policies.demos",
    "load_demos": "policies.demos",
    "save_demos": "policies.demos",
    "split_at_pointer_advances": "policies.demos",
    "view_demos": "policies.demos",
    "math_state": "policies.compute",
    "pin_math": "policies.compute",
    "EvalResult": "policies.evaluation",
    "evaluate": "policies.evaluation",
    "SeqReachVecEnv": "policies.vec_env",
    "make_vec_env": "policies.vec_env",
    "CodedChannelExpert": "policies.expert",
    "DLSExpert": "policies.expert",
    "SeqReachPolicy": "policies.network",
    "RECURRENT_CELLS": "policies.recurrent",
    "RecurrentAgent": "policies.recurrent",
    "train_recurrent_bc": "policies.recurrent",
    "tune_recurrent_bc": "policies.recurrent",
    "recurrent_ppo": "policies.rl",
    "to_ppo": "policies.rl",
    "to_recurrent_ppo": "policies.rl",
    "transfer": "policies.morphology_transfer",
    "TaskKey": "seqreach_gym.keys",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'policies' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])


__all__ = sorted(_LAZY)
