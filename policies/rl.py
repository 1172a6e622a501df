"""Continuing behavior-cloned agents with RL: hand their weights to SB3 algorithms."""

from __future__ import annotations

import gymnasium as gym
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO

from policies.agents import BCAgent, DeliberativeAgent
from policies.network import SeqReachPolicy, policy_kwargs
from policies.recurrent import LSTMSequencePolicy, RecurrentAgent, lstm_policy_kwargs
from seqreach_gym.errors import AgentEnvMismatchError


def to_ppo(agent: BCAgent | DeliberativeAgent, env: gym.Env | str, **ppo_kwargs) -> PPO:
    """A ``PPO`` whose policy starts from the agent's BC weights."""
    bc_agent = agent.bc
    model = PPO(SeqReachPolicy, env, policy_kwargs=policy_kwargs(bc_agent.config), **ppo_kwargs)
    model.policy.load_state_dict(bc_agent.policy.state_dict())
    return model


def to_recurrent_ppo(agent: RecurrentAgent, env: gym.Env | str, **ppo_kwargs) -> RecurrentPPO:
    """A ``RecurrentPPO`` whose LSTM policy starts from the agent's sequence-BC weights."""
    if not isinstance(agent.module, LSTMSequencePolicy):
        raise AgentEnvMismatchError(f"RecurrentPPO runs LSTM policies; this agent is a {agent.cell!r}")
    model = RecurrentPPO(LSTMSequencePolicy, env, policy_kwargs=lstm_policy_kwargs(agent.hidden_size), **ppo_kwargs)
    model.policy.load_state_dict(agent.module.state_dict())
    return model
