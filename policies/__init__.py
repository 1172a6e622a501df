"""Agents of the suite: the DLS expert, behavior-cloned flat and deliberative agents,
recurrent controls, cross-morphology transfer, evaluation and checkpoints."""

from policies.agents import Agent, BCAgent, DeliberativeAgent
from policies.bc import train_bc
from policies.checkpoints import AGENT_KINDS, load, save
from policies.config import AgentConfig
from policies.demos import collect_demos, load_demos, save_demos, split_at_pointer_advances
from policies.evaluation import EvalResult, evaluate
from policies.expert import DLSExpert
from policies.network import SeqReachPolicy
from policies.recurrent import RECURRENT_CELLS, RecurrentAgent, train_recurrent_bc, tune_recurrent_bc
from policies.rl import to_ppo, to_recurrent_ppo
from policies.transfer import transfer
from seqreach_gym.keys import TaskKey

__all__ = [
    "AGENT_KINDS",
    "RECURRENT_CELLS",
    "Agent",
    "AgentConfig",
    "BCAgent",
    "DLSExpert",
    "DeliberativeAgent",
    "EvalResult",
    "RecurrentAgent",
    "SeqReachPolicy",
    "TaskKey",
    "collect_demos",
    "evaluate",
    "load",
    "load_demos",
    "save",
    "save_demos",
    "split_at_pointer_advances",
    "to_ppo",
    "to_recurrent_ppo",
    "train_bc",
    "train_recurrent_bc",
    "transfer",
    "tune_recurrent_bc",
]
