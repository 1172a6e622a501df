"""Agents: trained policies together with the task view they act in.

Every agent answers SB3's ``predict(obs, state, episode_start, deterministic)``,
so anything that evaluates SB3 policies evaluates these, and the expert too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from policies.config import AgentConfig
from policies.network import SeqReachPolicy
from seqreach_gym.errors import AgentEnvMismatchError
from seqreach_gym.registration import env_id as make_env_id
from seqreach_gym.registration import parse_env_id

FLAT_WRAPPERS = ("Hint", "NoHint")
SKILL_WRAPPERS = ("AgentPointer", "Token", "Latent")


@dataclass
class BCAgent:
    """A feed-forward behavior-cloned policy and the view it was trained on.

    ``kind`` is ``"flat"`` (Hint, NoHint: serves only its own depth) or
    ``"skill"`` (a depth-1 reach skill on a plan wrapper: serves any depth).
    """

    policy: SeqReachPolicy
    arm: str
    depth: int
    wrapper: str
    config: AgentConfig

    @property
    def kind(self) -> str:
        return "skill" if self.wrapper in SKILL_WRAPPERS else "flat"

    @property
    def env_id(self) -> str:
        return make_env_id(self.arm, self.depth, self.wrapper)

    def check_serves(self, env_id: str) -> None:
        """Raise :class:`AgentEnvMismatchError` unless this agent can act in ``env_id``."""
        arm, depth, wrapper = parse_env_id(env_id)
        problems = []
        if arm != self.arm:
            problems.append(f"arm {arm!r} (trained on {self.arm!r}; use transfer())")
        if wrapper != self.wrapper:
            problems.append(f"view {wrapper!r} (trained on {self.wrapper!r})")
        if self.kind == "flat" and depth != self.depth:
            problems.append(f"depth K={depth} (a flat agent serves only its K={self.depth})")
        if problems:
            raise AgentEnvMismatchError(f"{type(self).__name__} cannot act in {env_id}: " + "; ".join(problems))

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        return self.policy.predict(observation, state, episode_start, deterministic)


@dataclass
class DeliberativeAgent:
    """The deliberative agent: the plan (kept by the plan wrapper of the env it acts in) and one skill.

    The plan sequences the subgoals, the depth-1 skill reaches the active one, so
    one skill trained once serves every depth K >= 1 with no retraining.
    """

    skill: BCAgent

    def __post_init__(self) -> None:
        if self.skill.kind != "skill":
            raise AgentEnvMismatchError(
                f"a deliberative agent needs a skill trained on one of {SKILL_WRAPPERS}, got view {self.skill.wrapper!r}"
            )

    kind = "deliberative"

    @property
    def arm(self) -> str:
        return self.skill.arm

    @property
    def wrapper(self) -> str:
        return self.skill.wrapper

    def env_id(self, depth: int) -> str:
        """The id this agent acts in at depth ``depth``."""
        return make_env_id(self.arm, depth, self.wrapper)

    def check_serves(self, env_id: str) -> None:
        self.skill.check_serves(env_id)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        return self.skill.predict(observation, state, episode_start, deterministic)


def check_agent_serves(agent, env_id: str) -> None:
    """``agent.check_serves(env_id)`` where the agent has one (the expert serves every id)."""
    check = getattr(agent, "check_serves", None)
    if check is not None:
        check(env_id)


def as_batch(observation: np.ndarray) -> tuple[np.ndarray, bool]:
    """``(batch, was_single)``: a single observation gets a leading batch axis."""
    observation = np.asarray(observation, dtype=np.float32)
    return (observation[None], True) if observation.ndim == 1 else (observation, False)
