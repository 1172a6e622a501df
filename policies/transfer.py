"""Cross-morphology transfer: keep the shared trunk, re-ground encoder and head on the target arm."""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
from imitation.data.types import Trajectory

from policies.agents import BCAgent, DeliberativeAgent
from policies.bc import check_demos, fit_bc, training_trajectories
from policies.network import build_policy
from seqreach_gym.errors import AgentEnvMismatchError
from seqreach_gym.registration import parse_env_id


def transfer(agent: BCAgent | DeliberativeAgent, target_env_id: str, demos: Sequence[Trajectory], *, seed: int):
    """A copy of ``agent`` for the target arm: frozen source trunk, fresh encoder and head.

    The new encoder and head are initialized from ``seed`` and trained by BC on
    the target demonstrations (Section 3.3); the trunk's weights are not touched.
    Returns an agent of the same kind as ``agent``.
    """
    source = agent.skill if isinstance(agent, DeliberativeAgent) else agent
    arm, depth, wrapper = parse_env_id(target_env_id)
    if wrapper != source.wrapper:
        raise AgentEnvMismatchError(f"transfer keeps the view: {source.wrapper!r} agent, target id {target_env_id}")
    env = gym.make(target_env_id)
    check_demos(target_env_id, demos, env)
    policy = build_policy(env.observation_space, env.action_space, source.config, seed=seed)
    policy.trunk.load_state_dict(source.policy.trunk.state_dict())
    for parameter in policy.trunk.parameters():
        parameter.requires_grad_(False)
    fit_bc(policy, env, training_trajectories(wrapper, demos), source.config, seed=seed)
    env.close()
    adapted = BCAgent(policy=policy, arm=arm, depth=depth, wrapper=wrapper, config=source.config)
    return DeliberativeAgent(adapted) if isinstance(agent, DeliberativeAgent) else adapted
