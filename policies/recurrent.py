"""Recurrent reactive controls: sequence behavior cloning of GRU and LSTM policies on NoHint demos.

Sequences are whole episodes, padded to the batch's longest and masked, each
starting from a zero hidden state (an episode start resets the memory). The
LSTM is sb3-contrib's ``RecurrentActorCriticPolicy``, so ``RecurrentPPO`` can
continue from it with RL; the GRU is a small policy of the same shape (SB3 has
no GRU policy). Either way the memory lives in ``predict``'s ``state``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch as th
from imitation.data.types import Trajectory
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from torch import nn

from policies.agents import as_batch
from policies.bc import check_demos
from policies.network import MorphologyEncoder
from seqreach_gym.errors import AgentEnvMismatchError
from seqreach_gym.registration import env_id as make_env_id
from seqreach_gym.registration import parse_env_id

CELLS = ("gru", "lstm")


class GRUPolicy(nn.Module):
    """encoder -> GRU -> linear head (action mean), with a state-independent log-std."""

    def __init__(self, observation_space: gym.spaces.Box, action_space: gym.spaces.Box, hidden_size: int):
        super().__init__()
        self.encoder = MorphologyEncoder(observation_space, hidden_size)
        self.gru = nn.GRU(hidden_size, hidden_size, batch_first=True)
        self.head = nn.Linear(hidden_size, action_space.shape[0])
        self.log_std = nn.Parameter(th.zeros(action_space.shape[0]))
        self.hidden_size = hidden_size

    def initial_state(self, n: int) -> th.Tensor:
        return th.zeros(1, n, self.hidden_size)

    def forward_sequence(self, obs: th.Tensor, state: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Means ``(B, T, A)`` and final state for observations ``(B, T, D)``."""
        b, t, d = obs.shape
        features = self.encoder(obs.reshape(b * t, d)).reshape(b, t, -1)
        out, state = self.gru(features, state)
        return self.head(out), state

    def log_prob(self, obs: th.Tensor, actions: th.Tensor, mask: th.Tensor) -> th.Tensor:
        means, _ = self.forward_sequence(obs, self.initial_state(obs.shape[0]))
        dist = th.distributions.Normal(means, self.log_std.exp())
        return (dist.log_prob(actions).sum(-1) * mask).sum() / mask.sum()


def lstm_sequence_log_prob(policy: RecurrentActorCriticPolicy, obs: th.Tensor, actions: th.Tensor, mask: th.Tensor) -> th.Tensor:
    """Mean log-likelihood of ``actions`` under ``policy`` for padded sequences ``(B, T, ...)``.

    Uses the policy's own ``_process_sequence`` with zero initial states, which is
    exactly how ``RecurrentPPO`` evaluates sequences that start episodes.
    """
    b, t, d = obs.shape
    flat_obs = obs.reshape(b * t, d)
    features = policy.extract_features(flat_obs, policy.pi_features_extractor)
    lstm = policy.lstm_actor
    zeros = th.zeros(lstm.num_layers, b, lstm.hidden_size)
    latent, _ = policy._process_sequence(features, (zeros, zeros.clone()), th.zeros(b * t), lstm)
    latent = policy.mlp_extractor.forward_actor(latent)
    dist = policy._get_action_dist_from_latent(latent)
    log_prob = dist.log_prob(actions.reshape(b * t, -1)).reshape(b, t)
    return (log_prob * mask).sum() / mask.sum()


@dataclass
class RecurrentAgent:
    """A recurrent reactive agent on a NoHint view; ``predict`` carries its memory in ``state``."""

    module: nn.Module
    arm: str
    depth: int
    cell: str
    hidden_size: int
    wrapper: str = "NoHint"
    kind = "recurrent"

    @property
    def env_id(self) -> str:
        return make_env_id(self.arm, self.depth, self.wrapper)

    def check_serves(self, env_id: str) -> None:
        arm, depth, wrapper = parse_env_id(env_id)
        if (arm, depth, wrapper) != (self.arm, self.depth, self.wrapper):
            raise AgentEnvMismatchError(f"recurrent agent for {self.env_id} cannot act in {env_id}")

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        if self.cell == "lstm":
            return self.module.predict(observation, state, episode_start, deterministic)
        obs, single = as_batch(observation)
        n = len(obs)
        hidden = self.module.initial_state(n) if state is None else th.as_tensor(state, dtype=th.float32).clone()
        if episode_start is not None:
            keep = 1.0 - th.as_tensor(np.asarray(episode_start, dtype=np.float32)).view(1, n, 1)
            hidden = hidden * keep
        with th.no_grad():
            means, hidden = self.module.forward_sequence(th.as_tensor(obs)[:, None], hidden)
            actions = means[:, 0]
            if not deterministic:
                actions = actions + self.module.log_std.exp() * th.randn_like(actions)
        actions = np.clip(actions.numpy(), -1.0, 1.0)
        return (actions[0] if single else actions), hidden.numpy()


def pad_sequences(demos: Sequence[Trajectory]) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """``(obs (B, T, D), actions (B, T, A), mask (B, T))`` of the demos' (obs, action) pairs."""
    longest = max(len(traj) for traj in demos)
    b, d, a = len(demos), demos[0].obs.shape[1], demos[0].acts.shape[1]
    obs, acts, mask = np.zeros((b, longest, d), np.float32), np.zeros((b, longest, a), np.float32), np.zeros((b, longest), np.float32)
    for i, traj in enumerate(demos):
        n = len(traj)
        obs[i, :n], acts[i, :n], mask[i, :n] = traj.obs[:n], traj.acts, 1.0
    return th.as_tensor(obs), th.as_tensor(acts), th.as_tensor(mask)


def lstm_policy_kwargs(hidden_size: int) -> dict:
    """``policy_kwargs`` of the LSTM policy, for ``RecurrentPPO("MlpLstmPolicy", env, policy_kwargs=...)``."""
    return {
        "lstm_hidden_size": hidden_size,
        "net_arch": [],
        "features_extractor_class": MorphologyEncoder,
        "features_extractor_kwargs": {"encoder_dim": hidden_size},
    }


def build_recurrent_module(observation_space, action_space, cell: str, hidden_size: int, lr: float) -> nn.Module:
    if cell == "gru":
        return GRUPolicy(observation_space, action_space, hidden_size)
    if cell == "lstm":
        return RecurrentActorCriticPolicy(observation_space, action_space, lambda _: lr, **lstm_policy_kwargs(hidden_size))
    raise ValueError(f"cell must be one of {CELLS}, got {cell!r}")


def sequence_log_prob(module: nn.Module, cell: str, obs, acts, mask) -> th.Tensor:
    if cell == "gru":
        return module.log_prob(obs, acts, mask)
    return lstm_sequence_log_prob(module, obs, acts, mask)


def train_recurrent_bc(
    env_id: str,
    demos: Sequence[Trajectory],
    *,
    cell: str = "gru",
    hidden_size: int = 256,
    lr: float = 1e-3,
    epochs: int = 60,
    seed: int,
    sequences_per_batch: int = 8,
    on_epoch=None,
) -> RecurrentAgent:
    """Sequence BC of a recurrent policy on NoHint demonstrations (whole-episode batches).

    ``on_epoch(epoch, agent)``, if given, is called after each epoch (for
    checkpoint selection); the same seed gives bit-identical weights.
    """
    arm, depth, wrapper = parse_env_id(env_id)
    if wrapper != "NoHint":
        raise AgentEnvMismatchError(f"recurrent controls train on the NoHint view, got {env_id}")
    if cell not in CELLS:
        raise ValueError(f"cell must be one of {CELLS}, got {cell!r}")
    env = gym.make(env_id)
    check_demos(env_id, demos, env)
    th.manual_seed(seed)
    module = build_recurrent_module(env.observation_space, env.action_space, cell, hidden_size, lr)
    encoder = module.encoder if cell == "gru" else module.features_extractor
    if isinstance(encoder, MorphologyEncoder):
        encoder.fit_normalization(np.concatenate([traj.obs[:-1] for traj in demos]))
    agent = RecurrentAgent(module, arm, depth, cell, hidden_size)
    optimizer = th.optim.Adam(module.parameters(), lr=lr)
    rng = np.random.default_rng(seed)
    module.train()
    for epoch in range(epochs):
        order = rng.permutation(len(demos))
        for start in range(0, len(order), sequences_per_batch):
            batch = [demos[i] for i in order[start : start + sequences_per_batch]]
            obs, acts, mask = pad_sequences(batch)
            loss = -sequence_log_prob(module, cell, obs, acts, mask)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        if on_epoch is not None:
            module.eval()
            on_epoch(epoch, agent)
            module.train()
    module.eval()
    env.close()
    return agent


@dataclass(frozen=True)
class TunedRecurrentConfig:
    """The configuration a per-arm tuning selected, and its validation success."""

    hidden_size: int
    lr: float
    epochs: int
    val_success: float


def tune_recurrent_bc(
    env_id: str,
    demos: Sequence[Trajectory],
    *,
    val_seed: int,
    seed: int,
    cell: str = "gru",
    hidden_sizes: Sequence[int] = (128, 256, 512),
    lrs: Sequence[float] = (1e-3, 3e-4),
    epochs: int = 200,
    select_every: int = 20,
    n_val_episodes: int = 20,
) -> tuple[RecurrentAgent, TunedRecurrentConfig]:
    """Grid-search hidden size x learning rate, selecting the checkpoint by rollout success.

    Checkpoints every ``select_every`` epochs (and the last) are scored on ``n_val_episodes``
    episodes from ``val_seed``, which must not be the test seed; ties keep the
    earlier (smaller, faster) candidate.
    """
    import copy

    from policies.evaluation import evaluate

    best: dict = {"score": -1.0}
    for hidden_size in hidden_sizes:
        for lr in lrs:
            def select(epoch: int, agent: RecurrentAgent, hidden_size=hidden_size, lr=lr) -> None:
                if (epoch + 1) % select_every and epoch + 1 != epochs:
                    return
                score = evaluate(agent, env_id, n_episodes=n_val_episodes, seed=val_seed).success_rate
                if score > best["score"]:
                    best.update(score=score, agent=copy.deepcopy(agent), config=(hidden_size, lr, epoch + 1))

            train_recurrent_bc(env_id, demos, cell=cell, hidden_size=hidden_size, lr=lr, epochs=epochs, seed=seed, on_epoch=select)
    hidden_size, lr, n_epochs = best["config"]
    return best["agent"], TunedRecurrentConfig(hidden_size, lr, n_epochs, best["score"])
