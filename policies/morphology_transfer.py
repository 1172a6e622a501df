"""Cross-morphology transfer: keep the shared trunk, re-ground encoder and head on the target arm."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from policies._imitation import Trajectory
from policies.agents import BCAgent, DeliberativeAgent
from policies.bc import check_demos, fit_bc, training_trajectories
from policies.config import check_seed
from policies.network import build_policy
from seqreach_gym.errors import AgentEnvMismatchError, InvalidArgumentError
from seqreach_gym.keys import TaskKey
from seqreach_gym.registration import make


def transfer(
    agent: BCAgent | DeliberativeAgent,
    target: TaskKey | str,
    demos: Sequence[Trajectory],
    *,
    seed: int,
    resume: str | Path | None = None,
):
    """A copy of ``agent`` for the target arm: frozen source trunk, fresh encoder and head.

    The new encoder and head are initialized from ``seed`` and trained by BC on
    the target demonstrations (Section 3.3); the trunk's weights are not touched.
    Returns an agent of the same kind as ``agent``. ``resume``: a resume file, as
    for :func:`policies.bc.fit_bc`.
    """
    if not isinstance(agent, (BCAgent, DeliberativeAgent)):
        raise InvalidArgumentError(
            f"transfer needs a BCAgent or DeliberativeAgent to take the trunk from, got {type(agent).__name__}"
        )
    seed = check_seed(seed)
    target = TaskKey.coerce(target)
    source = agent.bc
    if target.view != source.key.view:
        raise AgentEnvMismatchError(f"transfer keeps the view: {source.key.view!r} agent, target {target}")
    env = make(target)
    check_demos(target, demos, env)
    policy = build_policy(env.observation_space, env.action_space, source.config, seed=seed)
    policy.trunk.load_state_dict(source.policy.trunk.state_dict())
    for parameter in policy.trunk.parameters():
        parameter.requires_grad_(False)
    stats = fit_bc(policy, env, training_trajectories(target.view, demos), source.config, seed=seed, resume=resume)
    env.close()
    return agent.retargeted(policy, target, stats)
