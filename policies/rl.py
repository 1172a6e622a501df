"""Continuing behavior-cloned agents with RL: hand their weights to SB3 algorithms."""

from __future__ import annotations

import gymnasium as gym
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO

from policies.agents import BCAgent, DeliberativeAgent
from policies.compute import RL_TORCH_THREADS, set_rl_threads
from policies.network import SeqReachPolicy, policy_kwargs
from policies.recurrent import LSTMSequencePolicy, RecurrentAgent, lstm_policy_kwargs
from seqreach_gym.errors import AgentEnvMismatchError


def to_ppo(
    agent: BCAgent | DeliberativeAgent,
    env: gym.Env | str,
    *,
    torch_threads: int | None = RL_TORCH_THREADS,
    **ppo_kwargs,
) -> PPO:
    """A ``PPO`` whose policy starts from the agent's BC weights; torch runs ``torch_threads`` threads
    (:mod:`policies.compute`: one, the fast setting for env-bound RL; None leaves it)."""
    set_rl_threads(torch_threads)
    bc_agent = agent.bc
    model = PPO(SeqReachPolicy, env, policy_kwargs=policy_kwargs(bc_agent.config), **ppo_kwargs)
    model.policy.load_state_dict(bc_agent.policy.state_dict())
    return model


def recurrent_ppo(env, *, torch_threads: int | None = RL_TORCH_THREADS, **kwargs) -> RecurrentPPO:
    """``RecurrentPPO`` on :class:`~policies.recurrent.LSTMSequencePolicy`: with default ``policy_kwargs``, the
    network of sb3-contrib's stock ``"MlpLstmPolicy"`` (the same function), with the fast passes.

    ``kwargs`` are ``RecurrentPPO``'s. For the suite's own encoder and sizes, pass
    ``policy_kwargs=lstm_policy_kwargs(hidden_size)``. torch runs ``torch_threads`` threads for the process
    (:mod:`policies.compute`: one, the fast setting for env-bound RL; None leaves it).

    Example:
        >>> from policies import make_vec_env
        >>> venv = make_vec_env("SeqReach-panda-K2-NoHint-v0", n_envs=4, seed=0)
        >>> model = recurrent_ppo(venv, n_steps=128, batch_size=128, seed=0).learn(512)
    """
    set_rl_threads(torch_threads)
    return RecurrentPPO(LSTMSequencePolicy, env, **kwargs)


def to_recurrent_ppo(
    agent: RecurrentAgent, env: gym.Env | str, *, torch_threads: int | None = RL_TORCH_THREADS, **ppo_kwargs
) -> RecurrentPPO:
    """A ``RecurrentPPO`` whose LSTM policy starts from the agent's sequence-BC weights (``torch_threads`` as for
    :func:`recurrent_ppo`)."""
    set_rl_threads(torch_threads)
    if not isinstance(agent.module, LSTMSequencePolicy):
        raise AgentEnvMismatchError(f"RecurrentPPO runs LSTM policies; this agent is a {agent.cell!r}")
    model = RecurrentPPO(LSTMSequencePolicy, env, policy_kwargs=lstm_policy_kwargs(agent.hidden_size), **ppo_kwargs)
    model.policy.load_state_dict(agent.module.state_dict())
    return model
