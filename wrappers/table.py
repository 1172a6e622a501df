"""The wrapper table: every agent view, which wrapper makes it, and which agent it defines.

This table is the only place that says whether a view is plan-driven (a skill
view: the plan picks the subgoal, one skill serves every depth) or flat (one
policy per depth); agents, training and the benchmark read it from here.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass

import gymnasium as gym

from seqreach_gym.env import SeqReachEnv
from seqreach_gym.errors import UnknownWrapperError
from seqreach_gym.seqreach import task_env_class
from wrappers.flat import HintNoTargetsObservation, HintObservation, NoHintObservation, NoHintOffsetsObservation
from wrappers.mobile import BaseFrameObservation, ComposedObservation, MonolithObservation
from wrappers.skill import AgentPointerObservation, LatentObservation, PlanObservation, TokenObservation


@dataclass(frozen=True)
class WrapperSpec:
    """One agent view.

    Attributes:
        name: The view's name in env ids (``SeqReach-<arm>-K<n>-<name>-v0``).
        wrapper_class: The observation wrapper that makes it from the bare task.
        agent: The agent it defines, in the paper's words.
    """

    name: str
    wrapper_class: type[gym.Wrapper]
    agent: str

    @property
    def plan_driven(self) -> bool:
        """Whether a plan feeds this view (a depth-1 skill serving every K), read off the class."""
        return issubclass(self.wrapper_class, PlanObservation)

    @property
    def body_invariant(self) -> bool:
        """Whether the view holds nothing a body owns, so one policy on it serves every body of its family."""
        return bool(getattr(self.wrapper_class, "body_invariant", False))

    @property
    def observes_batches(self) -> bool:
        """Whether the view can show many envs at once (:class:`wrappers.batch.ViewBatch`), read off the class."""
        return bool(getattr(self.wrapper_class, "observes_batches", False))

    def wrap(self, env: gym.Env, **kwargs) -> gym.Wrapper:
        return self.wrapper_class(env, **kwargs)

    def wrapper_kwargs(self) -> set[str]:
        """The keyword arguments the wrapper (not the env) accepts."""
        return set(inspect.signature(self.wrapper_class.__init__).parameters) - {"self", "env"}


WRAPPER_SPECS: dict[str, WrapperSpec] = {
    spec.name: spec
    for spec in (
        WrapperSpec("Hint", HintObservation, "oracle-flat"),
        WrapperSpec("NoHint", NoHintObservation, "reactive"),
        WrapperSpec("AgentPointer", AgentPointerObservation, "deliberative skill, coding V1 (structured)"),
        WrapperSpec("Token", TokenObservation, "deliberative skill, coding V2 (token)"),
        WrapperSpec("Latent", LatentObservation, "deliberative skill, coding V3 (latent)"),
        WrapperSpec("HintNoTargets", HintNoTargetsObservation, "diagnostic: oracle-flat without the target block"),
        WrapperSpec(
            "NoHintOffsets", NoHintOffsetsObservation, "diagnostic: reactive plus every target's offset, no progress"
        ),
        WrapperSpec("BaseFrame", BaseFrameObservation, "locomotion skill (body-invariant base view)"),
        WrapperSpec("Composed", ComposedObservation, "composed agent: goto then reach, two independent skills"),
        WrapperSpec("Monolith", MonolithObservation, "monolithic policy on composite demonstrations"),
    )
}
WRAPPERS: tuple[str, ...] = tuple(WRAPPER_SPECS)
PLAN_VIEWS: tuple[str, ...] = tuple(name for name, spec in WRAPPER_SPECS.items() if spec.plan_driven)


def get_wrapper_spec(name: str) -> WrapperSpec:
    """The spec of view ``name``; :class:`UnknownWrapperError` lists the names."""
    try:
        return WRAPPER_SPECS[name]
    except (KeyError, TypeError):
        raise UnknownWrapperError(name, WRAPPERS) from None


def get_wrapper_class(name: str) -> type[gym.Wrapper]:
    return get_wrapper_spec(name).wrapper_class


def bare_env_class(task: str, view: str | None) -> type[gym.Env]:
    """The env class an id of ``task`` builds under ``view``: SeqReach views wrap the plain :class:`SeqReachEnv`,
    its bare ids are the goal env; other families have one class."""
    return SeqReachEnv if task == "SeqReach" and view is not None else task_env_class(task)


def split_view_kwargs(spec: WrapperSpec | None, kwargs: dict) -> tuple[dict, dict]:
    """``(env kwargs, view kwargs)``: each keyword goes to the view's wrapper if it accepts it, else to the env."""
    accepted = spec.wrapper_kwargs() if spec is not None else set()
    return {k: v for k, v in kwargs.items() if k not in accepted}, {k: v for k, v in kwargs.items() if k in accepted}


def make_wrapped_env(arm: str, depth: int, wrapper: str, *, task: str = "SeqReach", **kwargs) -> gym.Wrapper:
    """A bare env of ``task`` (SeqReach: the plain :class:`SeqReachEnv`) inside view ``wrapper``;
    kwargs go to whichever accepts them."""
    spec = get_wrapper_spec(wrapper)
    env_kwargs, wrapper_kwargs = split_view_kwargs(spec, kwargs)
    return spec.wrap(bare_env_class(task, wrapper)(arm, depth, **env_kwargs), **wrapper_kwargs)
