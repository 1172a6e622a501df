"""The wrapper table and the factory that registered wrapped ids call.

Data only at import time (names and dotted paths), because registration runs
inside Gymnasium's own import; classes are resolved when an env is made.
"""

from __future__ import annotations

import importlib
import inspect

WRAPPERS: dict[str, str] = {
    "Hint": "wrappers.flat:HintObservation",  # oracle-flat agent
    "NoHint": "wrappers.flat:NoHintObservation",  # reactive agent
    "AgentPointer": "wrappers.skill:AgentPointerObservation",  # deliberative skill, coding V1
    "Token": "wrappers.skill:TokenObservation",  # coding V2
    "Latent": "wrappers.skill:LatentObservation",  # coding V3
}


def get_wrapper_class(name: str) -> type:
    """The wrapper class registered as ``name``; :class:`UnknownWrapperError` lists the names."""
    from seqreach_gym.errors import UnknownWrapperError  # not at import: seqreach_gym imports this module

    try:
        module, attr = WRAPPERS[name].split(":")
    except (KeyError, TypeError):
        raise UnknownWrapperError(name, WRAPPERS) from None
    return getattr(importlib.import_module(module), attr)


def make_wrapped_env(arm: str, depth: int, wrapper: str, **kwargs):
    """A bare SeqReach env inside wrapper ``wrapper``; kwargs go to whichever accepts them."""
    from seqreach_gym.env import SeqReachEnv

    wrapper_cls = get_wrapper_class(wrapper)
    accepted = set(inspect.signature(wrapper_cls.__init__).parameters) - {"self", "env"}
    wrapper_kwargs = {k: kwargs.pop(k) for k in list(kwargs) if k in accepted}
    return wrapper_cls(SeqReachEnv(arm, depth, **kwargs), **wrapper_kwargs)
