"""Recurrent reactive controls: sequence behavior cloning of GRU and LSTM policies on NoHint demos.

Sequences are whole episodes, padded to the batch's longest and masked, each
starting from a zero hidden state (an episode start resets the memory). The
GRU trains through :func:`policies.gru_unroll.gru_unroll`, which skips the
padded steps and writes out the backward (``nn.GRU``'s gradients, faster). Both
cells sit behind one :class:`SequencePolicy` interface, listed in
:data:`RECURRENT_CELLS`: the LSTM is sb3-contrib's ``RecurrentActorCriticPolicy``
(so ``RecurrentPPO`` can continue from it with RL), the GRU a small policy of
the same shape (SB3 has no GRU policy). Either way the memory lives in
``predict``'s ``state``.
"""

from __future__ import annotations

import copy
import json
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Protocol

import gymnasium as gym
import numpy as np
import torch as th
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from torch import nn

from policies._imitation import Trajectory
from policies.agents import BatchPredictor
from policies.bc import adam, check_demos
from policies.checkpoints import load, save
from policies.config import AgentConfig, TrainStats, check_seed
from policies.evaluation import evaluate
from policies.gru_unroll import gru_unroll
from policies.io import write_json_atomic
from policies.network import (
    MorphologyEncoder,
    UnvalidatedGaussian,
    with_foreach_optimizer,
)
from policies.progress import bar
from policies.resume import ResumePoint, carry_cpu, data_digest, module_digest
from seqreach_gym.errors import (
    AgentEnvMismatchError,
    InvalidArgumentError,
    SeqReachError,
)
from seqreach_gym.keys import TaskKey
from seqreach_gym.registration import make


class SequencePolicy(Protocol):
    """A recurrent policy the sequence-BC loop can train and an agent can step."""

    hidden_size: int
    encoder: MorphologyEncoder

    def sequence_log_prob(self, obs: th.Tensor, actions: th.Tensor, mask: th.Tensor) -> th.Tensor:
        """Mean log-likelihood of ``actions (B, T, A)`` for padded ``obs (B, T, D)`` from zero states."""

    def step(self, obs: np.ndarray, state, episode_start: np.ndarray, deterministic: bool) -> tuple[np.ndarray, Any]:
        """One control step for a batch: ``(actions (n, A), next state)``; ``state`` None is zeros."""


class GRUSequencePolicy(nn.Module):
    """encoder -> GRU -> linear head (action mean), with a state-independent log-std."""

    def __init__(self, observation_space: gym.spaces.Box, action_space: gym.spaces.Box, hidden_size: int):
        super().__init__()
        self.encoder = MorphologyEncoder(observation_space, hidden_size)
        self.gru = nn.GRU(hidden_size, hidden_size, batch_first=True)
        self.head = nn.Linear(hidden_size, action_space.shape[0])
        self.log_std = nn.Parameter(th.zeros(action_space.shape[0]))
        self.hidden_size = hidden_size

    @classmethod
    def build(cls, observation_space, action_space, hidden_size: int) -> GRUSequencePolicy:
        return cls(observation_space, action_space, hidden_size)

    def forward_sequence(self, obs: th.Tensor, state: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Means ``(B, T, A)`` and final state ``(1, B, H)`` for observations ``(B, T, D)``."""
        out, state = self.gru(self._features(obs), state)
        return self.head(out), state

    def sequence_log_prob(self, obs, actions, mask):
        lengths = mask.sum(1).round().to(th.int64)
        if not th.equal(mask != 0, th.arange(obs.shape[1])[None, :] < lengths[:, None]):
            raise InvalidArgumentError(
                "mask must mark each sequence's first steps and nothing after them, as pad_sequences does"
            )
        means = self.head(
            gru_unroll(self.gru, self._features(obs), lengths)
        )  # forward_sequence's means on the valid steps
        return self._mean_log_prob(means, actions, mask)

    def sequence_log_prob_reference(self, obs, actions, mask):
        """The same loss through ``nn.GRU``'s own pass and autograd, padded steps included (what
        :meth:`sequence_log_prob` is tested and timed against)."""
        means, _ = self.forward_sequence(obs, th.zeros(1, obs.shape[0], self.hidden_size))
        return self._mean_log_prob(means, actions, mask)

    def _features(self, obs):
        b, t, d = obs.shape
        return self.encoder(obs.reshape(b * t, d)).reshape(b, t, -1)

    def _mean_log_prob(self, means, actions, mask):
        dist = th.distributions.Normal(means, self.log_std.exp())
        return (dist.log_prob(actions).sum(-1) * mask).sum() / mask.sum()

    def step(self, obs, state, episode_start, deterministic):
        n = len(obs)
        hidden = th.zeros(1, n, self.hidden_size) if state is None else th.as_tensor(state, dtype=th.float32).clone()
        hidden = hidden * (1.0 - th.as_tensor(episode_start, dtype=th.float32).view(1, n, 1))
        with th.no_grad():
            means, hidden = self.forward_sequence(th.as_tensor(obs)[:, None], hidden)
            actions = means[:, 0]
            if not deterministic:
                actions = actions + self.log_std.exp() * th.randn_like(actions)
        return np.clip(actions.numpy(), -1.0, 1.0), hidden.numpy()


class LSTMSequencePolicy(UnvalidatedGaussian, RecurrentActorCriticPolicy):
    """sb3-contrib's LSTM actor-critic with the :class:`SequencePolicy` methods; ``RecurrentPPO`` runs it.

    The same network as sb3-contrib's ``MlpLstmPolicy``, with three changes of
    speed, not of function: the training pass runs each sequence in one LSTM
    call (:meth:`_process_sequence`), a rollout's one-step pass is the LSTM cell
    itself (oneDNN's sequence kernel costs several times more for one step), and
    the optimizer and the Gaussian are the fast forms of the same ones
    (:func:`~policies.network.with_foreach_optimizer`, :class:`~policies.network.UnvalidatedGaussian`).
    """

    def __init__(self, observation_space, action_space, lr_schedule, *args, **kwargs):
        super().__init__(observation_space, action_space, lr_schedule, *args, **with_foreach_optimizer(kwargs))

    @classmethod
    def build(cls, observation_space, action_space, hidden_size: int) -> LSTMSequencePolicy:
        return cls(observation_space, action_space, lambda _: 0.0, **lstm_policy_kwargs(hidden_size))

    @property
    def hidden_size(self) -> int:
        return self.lstm_actor.hidden_size

    @property
    def encoder(self) -> MorphologyEncoder:
        return self.features_extractor

    @staticmethod
    def _process_sequence(features, lstm_states, episode_starts, lstm):
        """sb3-contrib's LSTM pass, in one ``lstm`` call where an episode starts only at a sequence's first step.

        sb3-contrib steps the LSTM one timestep at a time whenever any episode
        starts in the batch. ``RecurrentRolloutBuffer`` cuts its sequences at
        episode starts, so in a training batch a start only ever opens a
        sequence; resetting the state there is resetting the initial state, and
        the whole sequence runs in one call: the same function with far fewer
        LSTM calls in ``RecurrentPPO.train`` (the step loop was most of an
        update). A start anywhere else falls back to sb3-contrib's loop. A
        rollout's one step without gradients is the LSTM cell itself.
        """
        return lstm_pass(features, lstm_states, episode_starts, lstm, one_step_cell=True)

    def sequence_log_prob(self, obs, actions, mask):
        """Through the policy's own ``_process_sequence`` with zero initial states, exactly as
        ``RecurrentPPO`` evaluates sequences that start episodes."""
        b, t, d = obs.shape
        features = self.extract_features(obs.reshape(b * t, d), self.pi_features_extractor)
        lstm = self.lstm_actor
        zeros = th.zeros(lstm.num_layers, b, lstm.hidden_size)
        latent, _ = self._process_sequence(features, (zeros, zeros.clone()), th.zeros(b * t), lstm)
        dist = self._get_action_dist_from_latent(self.mlp_extractor.forward_actor(latent))
        log_prob = dist.log_prob(actions.reshape(b * t, -1)).reshape(b, t)
        return (log_prob * mask).sum() / mask.sum()

    def step(self, obs, state, episode_start, deterministic):
        return self.predict(obs, state, episode_start, deterministic)


def lstm_pass(features, lstm_states, episode_starts, lstm: nn.LSTM, *, one_step_cell: bool):
    """:meth:`LSTMSequencePolicy._process_sequence`; ``one_step_cell=False`` runs one step through the module too."""
    n_seq = lstm_states[0].shape[1]
    starts = episode_starts.reshape((n_seq, -1))
    if starts.shape[1] > 1 and th.any(starts[:, 1:] != 0.0):
        return RecurrentActorCriticPolicy._process_sequence(features, lstm_states, episode_starts, lstm)
    keep = (1.0 - starts[:, 0]).view(1, n_seq, 1)
    sequence = features.reshape((n_seq, -1, lstm.input_size)).swapaxes(0, 1)
    h0, c0 = keep * lstm_states[0], keep * lstm_states[1]
    if one_step_cell and len(sequence) == 1 and not th.is_grad_enabled() and _single_cell(lstm):
        # oneDNN's sequence kernel, which the module uses, costs several times the cell's for one step.
        h, c = th.lstm_cell(
            sequence[0], (h0[0], c0[0]), lstm.weight_ih_l0, lstm.weight_hh_l0, lstm.bias_ih_l0, lstm.bias_hh_l0
        )
        return h, (h[None], c[None])
    output, states = lstm(sequence, (h0, c0))
    return th.flatten(output.transpose(0, 1), start_dim=0, end_dim=1), states


def _single_cell(lstm: nn.LSTM) -> bool:
    """Whether ``lstm`` is one plain cell (what ``th.lstm_cell`` computes): one layer, one direction, biases,
    no projection."""
    return lstm.num_layers == 1 and not lstm.bidirectional and lstm.bias and lstm.proj_size == 0


RECURRENT_CELLS: dict[str, type] = {"gru": GRUSequencePolicy, "lstm": LSTMSequencePolicy}


def lstm_policy_kwargs(hidden_size: int) -> dict:
    """``policy_kwargs`` of the LSTM policy, for ``RecurrentPPO(LSTMSequencePolicy, env, policy_kwargs=...)``."""
    return {
        "lstm_hidden_size": hidden_size,
        "net_arch": [],
        "features_extractor_class": MorphologyEncoder,
        "features_extractor_kwargs": {"encoder_dim": hidden_size},
    }


def build_sequence_policy(observation_space, action_space, cell: str, hidden_size: int) -> SequencePolicy:
    try:
        cls = RECURRENT_CELLS[cell]
    except (KeyError, TypeError):
        raise UnknownCellError(f"cell must be one of {', '.join(RECURRENT_CELLS)}, got {cell!r}") from None
    return cls.build(observation_space, action_space, hidden_size)


class UnknownCellError(SeqReachError, ValueError):
    """A recurrent cell name that is not in :data:`RECURRENT_CELLS`."""


@dataclass
class RecurrentAgent(BatchPredictor):
    """A recurrent reactive agent on a NoHint view; ``predict`` carries its memory in ``state``."""

    module: SequencePolicy
    key: TaskKey
    cell: str
    train_stats: TrainStats | None = None
    kind: ClassVar[str] = "recurrent"

    @property
    def hidden_size(self) -> int:
        return self.module.hidden_size

    def check_serves(self, key: TaskKey | str) -> None:
        key = TaskKey.coerce(key)
        if key != self.key:
            raise AgentEnvMismatchError(f"recurrent agent for {self.key} cannot act in {key}")

    def predict_batch(self, obs, state, episode_start, deterministic):
        return self.module.step(obs, state, episode_start, deterministic)

    def to_checkpoint(self) -> tuple[dict, nn.Module]:
        meta = {"kind": self.kind, "env_id": self.key.env_id(), "cell": self.cell, "hidden_size": self.hidden_size}
        if self.train_stats is not None:
            meta["train_stats"] = self.train_stats.to_dict()
        return meta, self.module

    @classmethod
    def from_checkpoint(cls, meta: dict, env: gym.Env) -> RecurrentAgent:
        module = build_sequence_policy(env.observation_space, env.action_space, meta["cell"], int(meta["hidden_size"]))
        stats = meta.get("train_stats")
        return cls(
            module,
            TaskKey.parse(meta["env_id"]),
            meta["cell"],
            TrainStats(**stats) if isinstance(stats, dict) else None,
        )


def pad_sequences(demos: Sequence[Trajectory]) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """``(obs (B, T, D), actions (B, T, A), mask (B, T))`` of the demos' (obs, action) pairs."""
    longest = max(len(traj) for traj in demos)
    b, d, a = len(demos), demos[0].obs.shape[1], demos[0].acts.shape[1]
    obs, acts, mask = (
        np.zeros((b, longest, d), np.float32),
        np.zeros((b, longest, a), np.float32),
        np.zeros((b, longest), np.float32),
    )
    for i, traj in enumerate(demos):
        n = len(traj)
        obs[i, :n], acts[i, :n], mask[i, :n] = traj.obs[:n], traj.acts, 1.0
    return th.as_tensor(obs), th.as_tensor(acts), th.as_tensor(mask)


def _demos_digest(demos: Sequence[Trajectory]) -> str:
    """What identifies a set of demonstrations in a resume fingerprint: their lengths, observations and actions."""
    return data_digest(np.array([len(t) for t in demos]), *(t.obs for t in demos), *(t.acts for t in demos))


def train_recurrent_bc(
    key: TaskKey | str,
    demos: Sequence[Trajectory],
    *,
    cell: str = "gru",
    hidden_size: int = AgentConfig.trunk_sizes[0],
    lr: float = AgentConfig.learning_rate,
    epochs: int = AgentConfig.n_epochs,
    seed: int,
    sequences_per_batch: int = 8,
    on_epoch: Callable[[int, RecurrentAgent], None] | None = None,
    progress: bool | None = None,
    resume: str | Path | None = None,
) -> RecurrentAgent:
    """Sequence BC of a recurrent policy on NoHint demonstrations (whole-episode batches).

    The width, learning rate and epoch budget default to :class:`~policies.config.AgentConfig`'s, the
    feed-forward agents' (256, 1e-3, 300).

    ``on_epoch(epoch, agent)``, if given, is called after each epoch (for
    checkpoint selection; it may return True to stop training there); the same
    seed gives bit-identical weights. ``resume`` (without ``on_epoch``): a
    resume file (:class:`policies.resume.ResumePoint`); a killed training goes
    on from its last saved epoch with the same result, and the file is deleted
    at the end.
    """
    seed = check_seed(seed)
    key = TaskKey.coerce(key)
    if key.view != "NoHint":
        raise AgentEnvMismatchError(f"recurrent controls train on the NoHint view, got {key}")
    if resume is not None and on_epoch is not None:
        raise InvalidArgumentError(
            "resume works without an on_epoch callback (the epochs before the resume point are not run again)"
        )
    env = make(key)
    check_demos(key, demos, env)
    th.manual_seed(seed)
    module = build_sequence_policy(env.observation_space, env.action_space, cell, hidden_size)
    env.close()
    module.encoder.fit_normalization(np.concatenate([traj.obs[:-1] for traj in demos]))
    n_samples, per_epoch = sum(len(t) for t in demos), -(-len(demos) // sequences_per_batch)
    agent = RecurrentAgent(module, key, cell, TrainStats(len(demos), n_samples, 0, 0))
    optimizer = adam(module.parameters(), lr)
    rng = np.random.default_rng(seed)
    point, first = None, 0
    if resume is not None:
        point = ResumePoint(
            resume,
            {
                "trainer": "sequence-bc",
                "cell": cell,
                "hidden_size": int(hidden_size),
                "lr": float(lr),
                "epochs": int(epochs),
                "seed": int(seed),
                "sequences_per_batch": int(sequences_per_batch),
                "data": _demos_digest(demos),
                "start": module_digest(module),
            },
        )
        if (restored := point.restore(module, optimizer)) is not None:
            first, rng_state = restored
            rng.bit_generator.state = rng_state
    module.train()
    shown = bar(epochs, f"{cell.upper()} epochs", progress, unit="epoch")
    shown.update(first)
    agent.train_stats = TrainStats(len(demos), n_samples, first, first * per_epoch)
    for epoch in range(first, epochs):
        shown.update()
        order = rng.permutation(len(demos))
        for start in range(0, len(order), sequences_per_batch):
            obs, acts, mask = pad_sequences([demos[i] for i in order[start : start + sequences_per_batch]])
            loss = -module.sequence_log_prob(obs, acts, mask)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        agent.train_stats = TrainStats(len(demos), n_samples, epoch + 1, (epoch + 1) * per_epoch)
        if on_epoch is not None:
            module.eval()
            stop = on_epoch(epoch, agent)
            module.train()
            if stop:
                break
        if point is not None:
            point.save_if_due(epoch + 1, module, optimizer, rng.bit_generator.state)
    shown.close()
    if point is not None:
        point.clear()
    module.eval()
    return agent


@dataclass(frozen=True)
class TunedRecurrentConfig:
    """The configuration a per-arm tuning selected, and its validation success."""

    hidden_size: int
    lr: float
    epochs: int
    val_success: float


def tune_recurrent_bc(
    key: TaskKey | str,
    demos: Sequence[Trajectory],
    *,
    val_seed: int,
    seed: int,
    cell: str = "gru",
    hidden_sizes: Sequence[int] = (128, 256, 512),
    lrs: Sequence[float] = (1e-3, 3e-4),
    epochs: int = 300,
    select_every: int = 20,
    n_val_episodes: int = 60,
    env_kwargs: dict | None = None,
    progress: bool | None = None,
    resume: str | Path | None = None,
) -> tuple[RecurrentAgent, TunedRecurrentConfig]:
    """Grid-search hidden size x learning rate, selecting the checkpoint by rollout success.

    Checkpoints every ``select_every`` epochs (and the last) are scored on ``n_val_episodes``
    episodes from ``val_seed``, which must not be the test seed; ties keep the
    earlier (smaller, faster) candidate. Once a checkpoint scores 1.0 nothing
    later can win (a tie keeps the earlier), so the search stops there: the
    same choice as the full grid, for less work. ``env_kwargs`` go to the
    validation envs. ``resume``: a folder where the search records each
    finished configuration and the best checkpoint so far; a killed search
    skips what it finished (a configuration in flight is trained again) and
    makes the same choice. The folder is deleted at the end.
    """
    key = TaskKey.coerce(key)
    best: dict = {"score": -1.0}
    search = (
        None
        if resume is None
        else _SearchRecord(
            Path(resume),
            {
                "key": key.env_id(),
                "seed": int(seed),
                "val_seed": int(val_seed),
                "cell": cell,
                "hidden_sizes": [int(h) for h in hidden_sizes],
                "lrs": [float(x) for x in lrs],
                "epochs": int(epochs),
                "select_every": int(select_every),
                "n_val_episodes": int(n_val_episodes),
                "env_kwargs": env_kwargs or {},
                "data": _demos_digest(demos),
            },
        )
    )
    done = set() if search is None else search.restore(best)
    shown = bar(len(hidden_sizes) * len(lrs), f"tuning {key}", progress, unit="config")
    for hidden_size in hidden_sizes:
        for lr in lrs:
            shown.update()
            if best["score"] >= 1.0:
                break
            if (int(hidden_size), float(lr)) in done:
                continue

            def select(epoch: int, agent: RecurrentAgent, hidden_size=hidden_size, lr=lr) -> bool:
                if (epoch + 1) % select_every and epoch + 1 != epochs:
                    return False
                score = evaluate(
                    agent, key, n_episodes=n_val_episodes, seed=val_seed, env_kwargs=env_kwargs
                ).success_rate
                if score > best["score"]:
                    best.update(score=score, agent=copy.deepcopy(agent), config=(hidden_size, lr, epoch + 1))
                return best["score"] >= 1.0

            train_recurrent_bc(
                key,
                demos,
                cell=cell,
                hidden_size=hidden_size,
                lr=lr,
                epochs=epochs,
                seed=seed,
                on_epoch=select,
                progress=False,
            )
            done.add((int(hidden_size), float(lr)))
            if search is not None:
                search.save(done, best)
    shown.close()
    if search is not None:
        search.clear()
    hidden_size, lr, n_epochs = best["config"]
    return best["agent"], TunedRecurrentConfig(hidden_size, lr, n_epochs, best["score"])


class _SearchRecord:
    """A tuning's finished configurations and best checkpoint, in a folder (``search.json`` names the checkpoint)."""

    def __init__(self, folder: Path, fingerprint: dict):
        self.folder, self.fingerprint = folder, json.loads(json.dumps(fingerprint))
        self._cpu_start, self._cpu_before = time.process_time(), 0.0

    def restore(self, best: dict) -> set[tuple[int, float]]:
        """Fill ``best`` from the record and return the finished configurations (none for another search's record).
        The CPU seconds the killed search had spent on them count as carried over (:func:`take_carried_cpu`)."""
        try:
            record = json.loads((self.folder / "search.json").read_text())
            if record["fingerprint"] != self.fingerprint:
                return set()
            self._cpu_before = float(record.get("cpu_seconds", 0.0))
            self._cpu_start = time.process_time()
            carry_cpu(self._cpu_before)
            if record["best"] is not None:
                agent = load(self.folder / record["best"]["file"], kind="recurrent")
                best.update(score=float(record["best"]["score"]), agent=agent, config=tuple(record["best"]["config"]))
            return {(int(h), float(lr)) for h, lr in record["done"]}
        except (OSError, ValueError, KeyError, TypeError, SeqReachError):
            best.clear()
            best["score"] = -1.0
            return set()

    def save(self, done: set, best: dict) -> None:
        entry = None
        if "agent" in best:
            hidden_size, lr, n_epochs = best["config"]
            name = f"best-h{hidden_size}-lr{lr}-e{n_epochs}.safetensors"
            if not (self.folder / name).is_file():
                save(best["agent"], self.folder / name)
            entry = {"file": name, "score": best["score"], "config": list(best["config"])}
        spent = self._cpu_before + time.process_time() - self._cpu_start  # over every process the search ran in
        write_json_atomic(
            self.folder / "search.json",
            {"fingerprint": self.fingerprint, "done": sorted(done), "best": entry, "cpu_seconds": spent},
        )

    def clear(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)
