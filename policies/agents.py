"""Agents: trained policies together with the task view they act in.

Every agent follows :class:`Agent`: SB3's ``predict(obs, state, episode_start,
deterministic)``, so anything that evaluates SB3 policies evaluates these (and
the expert too); the :class:`~seqreach_gym.keys.TaskKey` it was trained on;
which keys it can serve; and a checkpoint form (``to_checkpoint`` /
``from_checkpoint``) that :mod:`policies.checkpoints` stores without pickle.

``predict`` keeps SB3's default ``deterministic=False`` (the Gaussian policy
samples); :func:`policies.evaluation.evaluate` asks for the mean action.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np
from torch import nn

from policies.config import AgentConfig
from policies.network import SeqReachPolicy, build_policy
from seqreach_gym.errors import AgentEnvMismatchError
from seqreach_gym.keys import TaskKey
from wrappers.table import PLAN_VIEWS, get_wrapper_spec


@runtime_checkable
class Agent(Protocol):
    """What every learned agent offers."""

    key: TaskKey

    @property
    def kind(self) -> str: ...

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False) -> tuple[np.ndarray, Any]: ...

    def check_serves(self, key: TaskKey) -> None:
        """Raise :class:`AgentEnvMismatchError` unless the agent can act in ``key``."""

    def to_checkpoint(self) -> tuple[dict, nn.Module]:
        """``(metadata, module)``: JSON-able metadata and the module whose state dict is the weights."""

    @classmethod
    def from_checkpoint(cls, meta: dict, env: gym.Env) -> "Agent":
        """An agent of the shape ``meta`` describes, for ``env``'s spaces, with untrained weights."""


def _mismatches(trained: TaskKey, key: TaskKey, *, any_depth: bool) -> list[str]:
    problems = []
    if key.arm != trained.arm:
        problems.append(f"arm {key.arm!r} (trained on {trained.arm!r}; use transfer())")
    if key.view != trained.view:
        problems.append(f"view {key.view!r} (trained on {trained.view!r})")
    if not any_depth and key.depth != trained.depth:
        problems.append(f"depth K={key.depth} (a flat agent serves only its K={trained.depth})")
    return problems


@dataclass
class BCAgent:
    """A feed-forward behavior-cloned policy and the view it was trained on.

    ``kind`` is ``"skill"`` for a plan-driven view (a depth-1 reach skill that
    serves any depth) and ``"flat"`` otherwise (serves only its own depth).
    """

    policy: SeqReachPolicy
    key: TaskKey
    config: AgentConfig

    def __post_init__(self) -> None:
        if self.key.view is None:
            raise AgentEnvMismatchError(f"a BC agent acts in an agent view, not the bare task {self.key}")

    @property
    def kind(self) -> str:
        return "skill" if get_wrapper_spec(self.key.view).plan_driven else "flat"

    @property
    def arm(self) -> str:
        return self.key.arm

    @property
    def bc(self) -> "BCAgent":
        """The feed-forward BC agent inside (itself): what transfer and RL continue from."""
        return self

    def retargeted(self, policy: SeqReachPolicy, key: TaskKey) -> "BCAgent":
        """An agent of the same kind with another policy, acting in ``key``."""
        return BCAgent(policy, key, self.config)

    def check_serves(self, key: TaskKey | str) -> None:
        key = TaskKey.coerce(key)
        problems = _mismatches(self.key, key, any_depth=self.kind == "skill")
        if problems:
            raise AgentEnvMismatchError(f"{type(self).__name__} ({self.kind}) cannot act in {key}: " + "; ".join(problems))

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        return self.policy.predict(observation, state, episode_start, deterministic)

    def to_checkpoint(self) -> tuple[dict, nn.Module]:
        return {"kind": self.kind, "env_id": self.key.env_id(), "config": self.config.to_dict()}, self.policy

    @classmethod
    def from_checkpoint(cls, meta: dict, env: gym.Env) -> "BCAgent":
        config = AgentConfig.from_dict(meta["config"])
        policy = build_policy(env.observation_space, env.action_space, config, seed=0)
        return cls(policy, TaskKey.parse(meta["env_id"]), config)


@dataclass
class DeliberativeAgent:
    """The deliberative agent: the plan (kept by the plan wrapper of the env it acts in) and one skill.

    The plan sequences the subgoals, the depth-1 skill reaches the active one, so
    one skill trained once serves every depth K >= 1 with no retraining.
    """

    skill: BCAgent
    kind: ClassVar[str] = "deliberative"

    def __post_init__(self) -> None:
        if self.skill.kind != "skill":
            raise AgentEnvMismatchError(
                f"a deliberative agent needs a skill trained on a plan view ({', '.join(PLAN_VIEWS)}), "
                f"got view {self.skill.key.view!r}"
            )

    @property
    def key(self) -> TaskKey:
        return self.skill.key

    @property
    def arm(self) -> str:
        return self.key.arm

    @property
    def bc(self) -> BCAgent:
        return self.skill

    def retargeted(self, policy: SeqReachPolicy, key: TaskKey) -> "DeliberativeAgent":
        return DeliberativeAgent(self.skill.retargeted(policy, key))

    def key_for(self, depth: int) -> TaskKey:
        """The key this agent acts in at depth ``depth``."""
        return self.key.with_depth(depth)

    def check_serves(self, key: TaskKey) -> None:
        self.skill.check_serves(key)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        return self.skill.predict(observation, state, episode_start, deterministic)

    def to_checkpoint(self) -> tuple[dict, nn.Module]:
        meta, module = self.skill.to_checkpoint()
        return {**meta, "kind": self.kind}, module

    @classmethod
    def from_checkpoint(cls, meta: dict, env: gym.Env) -> "DeliberativeAgent":
        return cls(BCAgent.from_checkpoint(meta, env))


def check_agent_serves(agent, key: TaskKey) -> None:
    """``agent.check_serves(key)`` where the agent has one (the expert serves every key)."""
    check = getattr(agent, "check_serves", None)
    if check is not None:
        check(key)


def as_batch(observation: np.ndarray) -> tuple[np.ndarray, bool]:
    """``(batch, was_single)``: a single observation gets a leading batch axis."""
    observation = np.asarray(observation, dtype=np.float32)
    return (observation[None], True) if observation.ndim == 1 else (observation, False)
