"""Observation wrappers that define the agents (Hint, NoHint, AgentPointer, Token, Latent).

Each is registered as ``SeqReach-<arm>-K<n>-<Wrapper>-v0``; :data:`WRAPPER_SPECS`
says which agent each view defines and whether a plan drives it.
"""

from __future__ import annotations

from wrappers.coding import LatentCodebook
from wrappers.flat import HintNoTargetsObservation, HintObservation, NoHintObservation, NoHintOffsetsObservation
from wrappers.layout import ObservationLayout, get_layout
from wrappers.plan import ReachPlan, ReachSubgoal
from wrappers.skill import AgentPointerObservation, LatentObservation, PlanObservation, TokenObservation
from wrappers.table import (
    PLAN_VIEWS,
    WRAPPER_SPECS,
    WRAPPERS,
    WrapperSpec,
    get_wrapper_class,
    get_wrapper_spec,
    make_wrapped_env,
)

__all__ = [
    "PLAN_VIEWS",
    "WRAPPERS",
    "WRAPPER_SPECS",
    "AgentPointerObservation",
    "HintNoTargetsObservation",
    "HintObservation",
    "LatentCodebook",
    "LatentObservation",
    "NoHintObservation",
    "NoHintOffsetsObservation",
    "ObservationLayout",
    "PlanObservation",
    "ReachPlan",
    "ReachSubgoal",
    "TokenObservation",
    "WrapperSpec",
    "get_layout",
    "get_wrapper_class",
    "get_wrapper_spec",
    "make_wrapped_env",
]
