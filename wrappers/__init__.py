"""Observation wrappers that define the agents (Hint, NoHint, AgentPointer, Token, Latent).

Each is registered as ``SeqReach-<arm>-K<n>-<Wrapper>-v0``. Classes load lazily:
the table is read during ``import gymnasium``'s plugin hook.
"""

from __future__ import annotations

import importlib
from typing import Any

from wrappers.table import WRAPPERS, get_wrapper_class, make_wrapped_env

_LAZY = {
    "HintObservation": "wrappers.flat",
    "NoHintObservation": "wrappers.flat",
    "PlanObservation": "wrappers.skill",
    "AgentPointerObservation": "wrappers.skill",
    "TokenObservation": "wrappers.skill",
    "LatentObservation": "wrappers.skill",
    "ReachPlan": "wrappers.plan",
    "ReachSubgoal": "wrappers.plan",
    "ObservationLayout": "wrappers.layout",
    "LatentCodebook": "wrappers.coding",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'wrappers' has no attribute {name!r}")


__all__ = ["WRAPPERS", "get_wrapper_class", "make_wrapped_env", *_LAZY]
