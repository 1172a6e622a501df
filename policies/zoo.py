"""RL learners from RL Baselines3 Zoo's hyperparameter files, on the batched vector env.

The files are the Zoo's own (``hyperparams/<algo>.yml``, one entry per env id or
the Zoo's ``default`` entry), so ``python -m rl_zoo3.train --algo ppo --env
SeqReach-panda-K2-Hint-v0 --gym-packages seqreach_gym -conf hyperparams/ppo.yml``
trains with them. :func:`make_learner` reads the same entry and builds the same
learner the Zoo would (the algorithm, its keyword arguments, ``VecNormalize``
where ``normalize`` says so, the env's ``env_kwargs``) on
:func:`~policies.vec_env.make_vec_env`'s batched envs instead of the Zoo's
``DummyVecEnv`` (the same transitions). The Zoo's keys read here: ``policy``,
``n_envs``, ``n_timesteps``, ``normalize``, ``env_kwargs``, ``policy_kwargs``,
``replay_buffer_class``, ``replay_buffer_kwargs``, ``train_freq``, schedules
written ``lin_<value>``; every other key is the algorithm's own argument. Other
Zoo keys (wrappers, callbacks, frame stacking, action noise) are refused by name.

Example:
    >>> learner = make_learner("ppo", "SeqReach-panda-K1-Hint-v0", seed=0)
    >>> learner.model.learn(1024)  # doctest: +ELLIPSIS
    <stable_baselines3.ppo.ppo.PPO object at ...>
"""

from __future__ import annotations

import ast
import importlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml
from stable_baselines3 import PPO, SAC, TD3, HerReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.vec_env import VecEnv, VecFrameStack, VecNormalize
from torch import nn

from policies.compute import RL_TORCH_THREADS, set_rl_threads
from policies.vec_env import make_vec_env
from seqreach_gym.errors import InvalidArgumentError, SeqReachError
from seqreach_gym.keys import TaskKey

# The shipped files, package data of ``policies`` (so a wheel has them); the repository's top-level ``hyperparams``
# links here, where the RL Zoo's command line looks (its own layout: rl_zoo3/hyperparams, linked from the root).
HYPERPARAMS = Path(__file__).resolve().parent / "hyperparams"
UNSUPPORTED_KEYS = (
    "env_wrapper",
    "vec_env_wrapper",
    "callback",
    "noise_type",
    "noise_std",
    "monitor_kwargs",
)


class HyperparamsError(SeqReachError, ValueError):
    """A hyperparameter file, entry or key that cannot be read; the message names it."""


def algorithms() -> dict[str, type]:
    """The Zoo's algorithm names this suite runs, and their classes."""
    from sb3_contrib import TQC, RecurrentPPO  # lazy: loads sb3-contrib

    return {"ppo": PPO, "ppo_lstm": RecurrentPPO, "sac": SAC, "td3": TD3, "tqc": TQC}


def _evaluated(value: Any, name: str) -> Any:
    """The Zoo writes dicts and classes as Python expressions in strings (``"dict(net_arch=[64, 64],
    activation_fn=nn.Tanh)"``); plain YAML mappings pass through.

    The expression is read, never run: literals, lists, tuples and dicts, ``dict(...)`` with keyword arguments,
    ``HerReplayBuffer`` and the activation and layer classes of ``torch.nn`` (``nn.Tanh``); anything else (a call,
    an attribute of something else, a name) is a :class:`HyperparamsError` naming the key.
    """
    if not isinstance(value, str):
        return value

    def read(node: ast.AST) -> Any:
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, (ast.List, ast.Tuple)):
            items = [read(e) for e in node.elts]
            return items if isinstance(node, ast.List) else tuple(items)
        if isinstance(node, ast.Dict) and None not in node.keys:
            return {read(k): read(v) for k, v in zip(node.keys, node.values, strict=True)}
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            operand = read(node.operand)
            if isinstance(operand, (int, float)) and not isinstance(operand, bool):
                return -operand if isinstance(node.op, ast.USub) else operand
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
            if all(k.arg is not None for k in node.keywords):
                return {k.arg: read(k.value) for k in node.keywords}
        if isinstance(node, ast.Name) and node.id == "HerReplayBuffer":
            return HerReplayBuffer
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "nn":
            found = getattr(nn, node.attr, None) if not node.attr.startswith("_") else None
            if isinstance(found, type) and issubclass(found, nn.Module):
                return found
        raise HyperparamsError(
            f"{name}: cannot read {value!r} ({ast.unparse(node)!r} is not a literal, dict(...), HerReplayBuffer "
            "or an nn class)"
        )

    try:
        tree = ast.parse(value, mode="eval").body
    except SyntaxError as exc:  # not a Python expression at all
        raise HyperparamsError(f"{name}: cannot read {value!r} ({exc})") from None
    try:
        return read(tree)
    except (TypeError, ValueError) as exc:  # an unhashable dict key, say
        raise HyperparamsError(f"{name}: cannot read {value!r} ({exc})") from None


def _schedule(value: Any) -> Any:
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value.split("_", 1)[1])
        return lambda progress_remaining: progress_remaining * start
    return value


@dataclass(frozen=True)
class ZooEntry:
    """One entry of a Zoo hyperparameter file, read as the Zoo reads it.

    Attributes:
        algo: The Zoo's algorithm name (``ppo``, ``ppo_lstm``, ``sac``, ``td3``, ``tqc``).
        key: The task it is for.
        source: The file and the entry used (the env id, or ``default``).
        hyperparams: The entry as written.
    """

    algo: str
    key: TaskKey
    source: str
    hyperparams: dict = field(repr=False)

    @property
    def n_timesteps(self) -> int:
        return int(float(self.hyperparams["n_timesteps"]))

    @property
    def n_envs(self) -> int:
        return int(self.hyperparams.get("n_envs", 1))

    @property
    def env_kwargs(self) -> dict:
        return dict(self.hyperparams.get("env_kwargs") or {})

    @property
    def frame_stack(self) -> int | None:
        """The Zoo's ``frame_stack``: how many observations a ``VecFrameStack`` stacks (None: none)."""
        n = self.hyperparams.get("frame_stack")
        if n is None:
            return None
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise HyperparamsError(f"{self.source}: frame_stack must be an int >= 1, got {n!r}")
        return n

    def normalize_kwargs(self) -> dict | None:
        """``VecNormalize``'s arguments, or None without normalization (the Zoo passes ``gamma`` on)."""
        normalize = _evaluated(self.hyperparams.get("normalize", False), "normalize")
        if not normalize:
            return None
        kwargs = dict(normalize) if isinstance(normalize, dict) else {}
        if "gamma" in self.hyperparams:
            kwargs["gamma"] = self.hyperparams["gamma"]
        return kwargs

    def algorithm_kwargs(self) -> dict:
        """The algorithm's own arguments: the entry less the Zoo's keys, expressions read, schedules made."""
        zoo_keys = {"policy", "n_envs", "n_timesteps", "normalize", "env_kwargs", "frame_stack"}
        kwargs = {}
        for name, value in self.hyperparams.items():
            if name in zoo_keys:
                continue
            if name in ("policy_kwargs", "replay_buffer_class", "replay_buffer_kwargs"):
                value = _evaluated(value, name)
            elif name == "train_freq" and isinstance(value, list):
                value = tuple(value)
            elif name in ("learning_rate", "clip_range"):
                value = _schedule(value)
            kwargs[name] = value
        return kwargs


def read_entry(algo: str, key: TaskKey | str, path: str | os.PathLike | None = None) -> ZooEntry:
    """The entry of ``hyperparams/<algo>.yml`` (or ``path``) for ``key``: its env id's, else the Zoo's ``default``."""
    key = TaskKey.coerce(key)
    known = algorithms()
    if algo not in known:
        raise HyperparamsError(f"algo must be one of {', '.join(known)}, got {algo!r}")
    path = Path(path) if path is not None else HYPERPARAMS / f"{algo}.yml"
    try:
        entries = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise HyperparamsError(f"{path}: not a readable hyperparameter file ({type(exc).__name__}: {exc})") from None
    if not isinstance(entries, dict):
        raise HyperparamsError(
            f"{path}: a Zoo file maps env ids (or 'default') to settings; got {type(entries).__name__}"
        )
    name = key.env_id() if key.env_id() in entries else "default"
    if name not in entries:
        raise HyperparamsError(f"{path} has no entry for {key.env_id()} and no 'default' entry")
    if not isinstance(entries[name], dict):
        raise HyperparamsError(
            f"{path} [{name}]: an entry maps the Zoo's keys to values; got {type(entries[name]).__name__} "
            f"{entries[name]!r}"
        )
    hyperparams = dict(entries[name])
    if not isinstance(hyperparams.get("env_kwargs") or {}, dict):
        raise HyperparamsError(
            f"{path} [{name}]: env_kwargs maps the env's keywords to values, got {hyperparams['env_kwargs']!r}"
        )
    refused = [k for k in UNSUPPORTED_KEYS if k in hyperparams]
    if refused:
        raise HyperparamsError(f"{path} [{name}]: keys {refused} are the Zoo's, not read by make_learner")
    if "n_timesteps" not in hyperparams or "policy" not in hyperparams:
        raise HyperparamsError(f"{path} [{name}]: an entry needs 'policy' and 'n_timesteps', as the Zoo's do")
    # the shipped files by their name in the repository's hyperparams/, the same on every machine and install
    shown = f"hyperparams/{path.name}" if path.resolve().parent == HYPERPARAMS else path
    return ZooEntry(algo, key, f"{shown} [{name}]", hyperparams)


@dataclass
class Learner:
    """A model built from a Zoo entry, its (possibly normalized) training envs, and a ``predict`` for ``evaluate``.

    ``predict`` normalizes observations with the training envs' current statistics (frozen, as the Zoo's
    evaluation does), so ``evaluate(learner, key, ...)`` scores the policy on raw env observations.
    """

    entry: ZooEntry
    model: Any
    venv: VecEnv

    @property
    def normalizer(self) -> VecNormalize | None:
        """The training envs' ``VecNormalize``, under a ``VecFrameStack`` where there is one (the Zoo's order)."""
        venv = self.venv.venv if isinstance(self.venv, VecFrameStack) else self.venv
        return venv if isinstance(venv, VecNormalize) else None

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, Any]:
        if self.normalizer is not None:
            observation = self.normalizer.normalize_obs(observation)
        if self.entry.frame_stack is None:
            return self.model.predict(
                observation, state=state, episode_start=episode_start, deterministic=deterministic
            )
        stacked = self._stack(np.asarray(observation), state, episode_start)
        actions, _ = self.model.predict(stacked[0], deterministic=deterministic)
        return actions, stacked

    def _stack(self, observation: np.ndarray, state: Any, episode_start: np.ndarray | None) -> np.ndarray:
        """``VecFrameStack``'s stack of the last ``frame_stack`` (normalized) observations as a recurrent state in
        SB3's layout, ``(1, n, frame_stack * dim)``: zeros at an episode's start, the newest observation last."""
        single = observation.ndim == 1
        observation = observation[None] if single else observation
        n, dim = observation.shape
        if state is None:
            state = np.zeros((1, n, self.entry.frame_stack * dim), dtype=observation.dtype)
        state = np.array(state, copy=True)
        if episode_start is not None:
            state[:, np.asarray(episode_start, dtype=bool).reshape(-1)] = 0
        return np.concatenate((state[:, :, dim:], observation[None].astype(state.dtype)), axis=-1)


def learn_with_checkpoints(learner: Learner, total_timesteps: int, checkpoints, score) -> list[tuple[int, Any]]:
    """Train ``learner`` for ``total_timesteps`` env steps, calling ``score(learner)`` once the step count
    first reaches each of ``checkpoints`` (env steps, ascending); returns ``[(env_steps, score), ...]``.

    A checkpoint is taken at the first rollout step on or past it, so with ``n_envs`` envs it may fall
    up to ``n_envs - 1`` steps late; the step count recorded is the true one. Scoring does not touch the
    learner's random streams or its envs (``evaluate`` builds its own), so a run with checkpoints learns
    exactly what one without them learns.
    """

    points = sorted(int(c) for c in checkpoints)
    if any(c < 1 for c in points) or any(c > total_timesteps for c in points):
        raise InvalidArgumentError(f"checkpoints must lie in 1..total_timesteps={total_timesteps}, got {points}")
    curve: list[tuple[int, Any]] = []

    class Checkpoints(BaseCallback):
        def _on_step(self) -> bool:
            while len(curve) < len(points) and self.num_timesteps >= points[len(curve)]:
                curve.append((int(self.num_timesteps), score(learner)))
            return True

    learner.model.learn(total_timesteps=total_timesteps, callback=Checkpoints())
    return curve


def make_learner(
    algo: str,
    key: TaskKey | str,
    *,
    seed: int,
    path: str | os.PathLike | None = None,
    env_kwargs: dict | None = None,
    torch_threads: int | None = RL_TORCH_THREADS,
    **overrides,
) -> Learner:
    """The Zoo's learner for ``key`` from ``hyperparams/<algo>.yml``, on the batched envs, seeded with ``seed``.

    ``env_kwargs`` are added to the entry's (e.g. ``target_sampling``); ``overrides`` replace entry keys. Train it
    with ``learner.model.learn(n)`` (``learner.entry.n_timesteps`` is the file's budget), score it with
    ``evaluate(learner, key, ...)``. torch runs ``torch_threads`` threads for the process (:mod:`policies.compute`:
    one, the fast setting for env-bound RL; None leaves it).
    """
    set_rl_threads(torch_threads)
    entry = read_entry(algo, key, path)
    if overrides:
        entry = ZooEntry(
            entry.algo,
            entry.key,
            entry.source + " with " + ", ".join(sorted(overrides)),
            {**entry.hyperparams, **overrides},
        )
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidArgumentError(f"seed must be an int >= 0, got {seed!r}")
    venv = make_vec_env(entry.key, entry.n_envs, seed=int(seed), **{**entry.env_kwargs, **(env_kwargs or {})})
    normalize = entry.normalize_kwargs()
    if normalize is not None:
        venv = VecNormalize(venv, **normalize)
    if entry.frame_stack is not None:
        if not isinstance(venv.observation_space, gym.spaces.Box) or len(venv.observation_space.shape) != 1:
            raise HyperparamsError(
                f"{entry.source}: frame_stack stacks flat observations (a view's Box), and {entry.key.env_id()} "
                f"observes {venv.observation_space}"
            )
        venv = VecFrameStack(venv, entry.frame_stack)  # after VecNormalize, as the Zoo stacks
    policy = _policy(entry)
    model = algorithms()[algo](policy, venv, seed=int(seed), device="cpu", verbose=0, **entry.algorithm_kwargs())
    if "tensorboard_log" not in entry.algorithm_kwargs():
        model.set_logger(silent_logger())
    return Learner(entry, model, venv)


def _policy(entry: ZooEntry) -> Any:
    """The entry's ``policy``: SB3's name for one (``"MlpPolicy"``), or a class by its dotted path, as the Zoo
    allows (that module is imported: a hyperparameter file naming one is code you run)."""
    policy = entry.hyperparams["policy"]
    if not isinstance(policy, str) or "." not in policy:
        return policy

    module, _, name = policy.rpartition(".")
    try:
        found = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise HyperparamsError(
            f"{entry.source}: policy {policy!r} cannot be imported ({type(exc).__name__}: {exc})"
        ) from None
    if not isinstance(found, type):
        raise HyperparamsError(f"{entry.source}: policy {policy!r} is a {type(found).__name__}, not a policy class")
    return found


def silent_logger():
    """An SB3 logger that writes nothing anywhere: with ``verbose=0`` and no TensorBoard, SB3's own makes an empty
    ``SB3-<time>`` folder in the temporary directory on every ``learn``, and a sweep leaves hundreds behind."""

    return Logger(folder=None, output_formats=[])


__all__ = [
    "HYPERPARAMS",
    "HyperparamsError",
    "Learner",
    "ZooEntry",
    "algorithms",
    "learn_with_checkpoints",
    "make_learner",
    "read_entry",
    "silent_logger",
]
