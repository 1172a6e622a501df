"""Expert demonstrations: recorded through imitation's rollout API, stored without pickle."""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from imitation.data import rollout
from imitation.data.types import DictObs, Trajectory
from imitation.data.wrappers import RolloutInfoWrapper
from stable_baselines3.common.vec_env import DummyVecEnv

from policies.expert import DLSExpert
from policies.io import atomic_path
from seqreach_gym.errors import DemoFormatError
from seqreach_gym.keys import TaskKey
from seqreach_gym.registration import make

DEMO_FORMAT_VERSION = 1
# The per-step info kept with each demonstration: small ints, enough to split
# multi-step rollouts into per-subgoal segments.
KEPT_INFO_KEYS = ("active_index", "agent_pointer")


def make_rollout_venv(key: TaskKey, n_envs: int = 1, **env_kwargs) -> DummyVecEnv:
    """A ``DummyVecEnv`` whose sub-envs record their own (wrapped) observations for imitation."""
    return DummyVecEnv([lambda: RolloutInfoWrapper(make(key, **env_kwargs)) for _ in range(n_envs)])


def collect_demos(key: TaskKey | str, n_episodes: int, *, seed: int, **env_kwargs) -> list[Trajectory]:
    """``n_episodes`` successful DLS-expert episodes of ``key``, in its observation space.

    Failed episodes are dropped and replaced, so ``n_episodes`` counts kept
    episodes. The same seed gives the same demonstrations.
    """
    if not isinstance(n_episodes, int) or n_episodes < 1:
        raise ValueError(f"n_episodes must be an int >= 1, got {n_episodes!r}")
    key = TaskKey.coerce(key)
    venv = make_rollout_venv(key, **env_kwargs)
    venv.seed(seed)
    expert = DLSExpert(venv)
    rng = np.random.default_rng(seed)
    kept: list[Trajectory] = []
    for _ in range(20):  # a bounded number of rounds: an expert failing this often is a bug
        missing = n_episodes - len(kept)
        trajectories = rollout.rollout(
            expert, venv, rollout.make_min_episodes(missing), rng, exclude_infos=False, verbose=False
        )
        for traj in trajectories:
            if traj.infos[-1].get("is_success", False):
                infos = np.array([{k: int(i[k]) for k in KEPT_INFO_KEYS if k in i} for i in traj.infos])
                kept.append(Trajectory(obs=traj.obs, acts=traj.acts, infos=infos, terminal=traj.terminal))
        if len(kept) >= n_episodes:
            venv.close()
            return kept[:n_episodes]
    venv.close()
    raise RuntimeError(f"the expert kept only {len(kept)} of {n_episodes} episodes on {key}")


def split_at_pointer_advances(trajectory: Trajectory) -> list[Trajectory]:
    """The depth-1 reach segments of a multi-step plan-wrapper rollout.

    A segment ends with the action whose step advanced ``info["agent_pointer"]``
    (its last observation already shows the next subgoal and is never a BC
    input); the next segment starts from that mid-trajectory pose.
    """
    if trajectory.infos is None or "agent_pointer" not in trajectory.infos[0]:
        raise ValueError("segments need per-step info['agent_pointer']: record demos on a plan-wrapper id")
    pointers = np.array([info["agent_pointer"] for info in trajectory.infos])
    previous = np.concatenate(([0], pointers[:-1]))
    ends = list(np.flatnonzero(pointers != previous)) + [len(pointers) - 1]
    segments, start = [], 0
    for end in sorted(set(int(e) for e in ends)):
        if end < start:
            continue
        segments.append(
            Trajectory(
                obs=trajectory.obs[start : end + 2],
                acts=trajectory.acts[start : end + 1],
                infos=trajectory.infos[start : end + 1],
                terminal=True,
            )
        )
        start = end + 1
    return segments


def _obs_arrays(prefix: str, obs) -> dict[str, np.ndarray]:
    if isinstance(obs, DictObs):
        return {f"{prefix}obs/{key}": np.asarray(value) for key, value in obs.items()}
    return {f"{prefix}obs": np.asarray(obs)}


def save_demos(trajectories: Sequence[Trajectory], path: str | os.PathLike, *, key: TaskKey | str) -> Path:
    """Writes ``trajectories`` of task ``key`` to an ``.npz`` atomically (a temp file, then a rename)."""
    path = Path(path)
    arrays: dict[str, np.ndarray] = {}
    for i, traj in enumerate(trajectories):
        arrays.update(_obs_arrays(f"{i}/", traj.obs))
        arrays[f"{i}/acts"] = np.asarray(traj.acts)
        arrays[f"{i}/terminal"] = np.asarray(traj.terminal)
        if traj.infos is not None:
            for name in KEPT_INFO_KEYS:
                if name in traj.infos[0]:
                    arrays[f"{i}/info/{name}"] = np.array([info[name] for info in traj.infos], dtype=np.int64)
    meta = {"format": DEMO_FORMAT_VERSION, "env_id": TaskKey.coerce(key).env_id(), "n_trajectories": len(trajectories)}
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    return path


def load_demos(path: str | os.PathLike) -> tuple[list[Trajectory], TaskKey]:
    """Reads ``(trajectories, key)`` written by :func:`save_demos`; never unpickles."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            files = {name: npz[name] for name in npz.files}
        meta = json.loads(files.pop("meta").tobytes().decode())
        if meta.get("format") != DEMO_FORMAT_VERSION:
            raise DemoFormatError(f"{path}: demo format {meta.get('format')!r}, expected {DEMO_FORMAT_VERSION}")
        trajectories = []
        for i in range(int(meta["n_trajectories"])):
            dict_keys = sorted(k[len(f"{i}/obs/"):] for k in files if k.startswith(f"{i}/obs/"))
            obs = DictObs({k: files[f"{i}/obs/{k}"] for k in dict_keys}) if dict_keys else files[f"{i}/obs"]
            info_keys = [k for k in KEPT_INFO_KEYS if f"{i}/info/{k}" in files]
            infos = None
            if info_keys:
                columns = {k: files[f"{i}/info/{k}"] for k in info_keys}
                infos = np.array([{k: int(columns[k][t]) for k in info_keys} for t in range(len(files[f"{i}/acts"]))])
            trajectories.append(
                Trajectory(obs=obs, acts=files[f"{i}/acts"], infos=infos, terminal=bool(files[f"{i}/terminal"]))
            )
    except DemoFormatError:
        raise
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, UnicodeDecodeError) as exc:
        raise DemoFormatError(f"{path}: not a readable SeqReach demo file ({type(exc).__name__}: {exc})") from exc
    return trajectories, TaskKey.parse(meta["env_id"])
