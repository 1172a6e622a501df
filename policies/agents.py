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
import torch as th
from torch import nn

from policies.config import AgentConfig, TrainStats
from policies.network import SeqReachPolicy, build_policy
from seqreach_gym.arms import get_arm
from seqreach_gym.errors import AgentEnvMismatchError, MorphologyMismatchError
from seqreach_gym.keys import TaskKey
from wrappers.table import PLAN_VIEWS, get_wrapper_spec


@runtime_checkable
class Agent(Protocol):
    """What every learned agent offers."""

    key: TaskKey

    @property
    def kind(self) -> str: ...

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, Any]: ...

    def check_serves(self, key: TaskKey) -> None:
        """Raise :class:`AgentEnvMismatchError` unless the agent can act in ``key``."""

    def to_checkpoint(self) -> tuple[dict, nn.Module]:
        """``(metadata, module)``: JSON-able metadata and the module whose state dict is the weights."""

    @classmethod
    def from_checkpoint(cls, meta: dict, env: gym.Env) -> Agent:
        """An agent of the shape ``meta`` describes, for ``env``'s spaces, with untrained weights."""


def check_same_morphology(trained: TaskKey, key: TaskKey) -> None:
    """The zero line: a per-morphology policy cannot enter another arm; :class:`MorphologyMismatchError` says why."""
    if key.arm == trained.arm:
        return

    ours, theirs = get_arm(trained.arm).n_joints, get_arm(key.arm).n_joints
    why = (
        f"{ours} joints against {theirs}"
        if ours != theirs
        else f"the same joint count, but its encoder, normalization and head belong to {trained.arm}"
    )
    raise MorphologyMismatchError(
        f"a per-morphology policy trained on {trained.arm!r} is dimensionally inapplicable to arm {key.arm!r} ({why}); "
        "use transfer() with target demonstrations, or a body-general skill (policies.bodygeneral)"
    )


def _mismatches(trained: TaskKey, key: TaskKey, *, any_depth: bool) -> list[str]:
    problems = []
    if key.view != trained.view:
        problems.append(f"view {key.view!r} (trained on {trained.view!r})")
    if not any_depth and key.depth != trained.depth:
        problems.append(f"depth K={key.depth} (a flat agent serves only its K={trained.depth})")
    return problems


def as_batch(observation: np.ndarray) -> tuple[np.ndarray, bool]:
    """``(batch, was_single)``: a single observation gets a leading batch axis."""
    observation = np.asarray(observation, dtype=np.float32)
    return (observation[None], True) if observation.ndim == 1 else (observation, False)


class BatchPredictor:
    """SB3's ``predict``, written once for the agents that act on flat observations.

    ``predict(observation, state=None, episode_start=None, deterministic=False)`` takes one observation or a batch
    (SB3's signature and default: the Gaussian policies sample unless asked for the mean; evaluation asks); a
    subclass implements :meth:`predict_batch` for a ``(m, d)`` float32 batch, with ``episode_start`` as ``(m,)``
    bools, and a single observation's action comes back without the batch axis.
    """

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, Any]:
        obs, single = as_batch(observation)
        starts = (
            np.zeros(len(obs), dtype=bool)
            if episode_start is None
            else np.asarray(episode_start, dtype=bool).reshape(len(obs))
        )
        actions, state = self.predict_batch(obs, state, starts, deterministic)
        return (actions[0] if single else actions), state

    def predict_batch(
        self, obs: np.ndarray, state: Any, episode_start: np.ndarray, deterministic: bool
    ) -> tuple[np.ndarray, Any]:
        """The actions (``(m, *action_shape)``) and next state for a batch."""
        raise NotImplementedError


@dataclass
class BCAgent(BatchPredictor):
    """A feed-forward behavior-cloned policy and the view it was trained on.

    ``kind`` is ``"skill"`` for a plan-driven view (a depth-1 reach skill that
    serves any depth) and ``"flat"`` otherwise (serves only its own depth).
    """

    policy: SeqReachPolicy
    key: TaskKey
    config: AgentConfig
    train_stats: TrainStats | None = None  # what it was trained on (None for an untrained policy)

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
    def bc(self) -> BCAgent:
        """The feed-forward BC agent inside (itself): what transfer and RL continue from."""
        return self

    def retargeted(self, policy: SeqReachPolicy, key: TaskKey, train_stats: TrainStats | None = None) -> BCAgent:
        """An agent of the same kind with another policy, acting in ``key``."""
        return BCAgent(policy, key, self.config, train_stats)

    def check_serves(self, key: TaskKey | str) -> None:
        key = TaskKey.coerce(key)
        spec = get_wrapper_spec(self.key.view)
        if spec.body_invariant and key.view == self.key.view and key.task == self.key.task:
            return  # a body-invariant view: any body of the family, any depth
        check_same_morphology(self.key, key)
        problems = _mismatches(self.key, key, any_depth=self.kind == "skill")
        if problems:
            raise AgentEnvMismatchError(
                f"{type(self).__name__} ({self.kind}) cannot act in {key}: " + "; ".join(problems)
            )

    def predict_batch(self, obs, state, episode_start, deterministic):
        if not deterministic:
            return self.policy.predict(obs, state, episode_start, deterministic)
        # The mean action, clipped to the action space as SB3's predict does, without its per-call overhead.
        with th.inference_mode():
            policy = self.policy
            mean = policy.action_net(policy.mlp_extractor.forward_actor(policy.extract_features(th.as_tensor(obs))))
        return np.clip(mean.numpy(), policy.action_space.low, policy.action_space.high), state

    def to_checkpoint(self) -> tuple[dict, nn.Module]:
        meta = {"kind": self.kind, "env_id": self.key.env_id(), "config": self.config.to_dict()}
        if self.train_stats is not None:
            meta["train_stats"] = self.train_stats.to_dict()
        return meta, self.policy

    @classmethod
    def from_checkpoint(cls, meta: dict, env: gym.Env) -> BCAgent:
        config = AgentConfig.from_dict(meta["config"])
        policy = build_policy(env.observation_space, env.action_space, config, seed=0)
        stats = meta.get("train_stats")
        return cls(
            policy, TaskKey.parse(meta["env_id"]), config, TrainStats(**stats) if isinstance(stats, dict) else None
        )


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

    @property
    def train_stats(self) -> TrainStats | None:
        return self.skill.train_stats

    def retargeted(
        self, policy: SeqReachPolicy, key: TaskKey, train_stats: TrainStats | None = None
    ) -> DeliberativeAgent:
        return DeliberativeAgent(self.skill.retargeted(policy, key, train_stats))

    def key_for(self, depth: int) -> TaskKey:
        """The key this agent acts in at depth ``depth``."""
        return self.key.with_depth(depth)

    def check_serves(self, key: TaskKey) -> None:
        self.skill.check_serves(key)

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, Any]:
        return self.skill.predict(observation, state, episode_start, deterministic)

    def to_checkpoint(self) -> tuple[dict, nn.Module]:
        meta, module = self.skill.to_checkpoint()
        return {**meta, "kind": self.kind}, module

    @classmethod
    def from_checkpoint(cls, meta: dict, env: gym.Env) -> DeliberativeAgent:
        return cls(BCAgent.from_checkpoint(meta, env))


def check_agent_serves(agent, key: TaskKey) -> None:
    """``agent.check_serves(key)`` where the agent has one (an expert instance always refuses: pass its class)."""
    check = getattr(agent, "check_serves", None)
    if check is not None:
        check(key)
