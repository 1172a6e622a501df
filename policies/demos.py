"""Expert demonstrations: a batched, index-seeded DLS-expert stream as imitation Trajectories, stored without pickle."""

from __future__ import annotations

import json
import os
import sys
import zipfile
import zlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from policies._imitation import DictObs, Trajectory
from policies.config import check_seed
from policies.evaluation import EpisodeBatch
from policies.expert import EXPERTS
from policies.io import atomic_path, regular_file_problem
from policies.progress import bar
from seqreach_gym.errors import (
    DemoFormatError,
    DemoMismatchError,
    ExpertFailureError,
    InvalidArgumentError,
    SeqReachError,
)
from seqreach_gym.keys import TaskKey
from wrappers.batch import make_batch
from wrappers.table import get_wrapper_spec, make_wrapped_env

DEMO_FORMAT_VERSION = 1
MAX_ATTEMPTS_PER_DEMO = 100  # an expert below 1% success cannot give demonstrations
# The per-step info kept with each demonstration: small ints, enough to split
# multi-step rollouts into per-subgoal segments.
KEPT_INFO_KEYS = ("active_index", "agent_pointer")


def episode_seed(seed: int, index: int) -> int:
    """The reset seed of episode ``index`` of the demonstration stream ``seed``."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


def _stack_obs(observations: list):
    if isinstance(observations[0], dict):
        return DictObs({k: np.stack([o[k] for o in observations]) for k in observations[0]})
    return np.stack(observations)


def expert_episodes(
    key: TaskKey, seed: int, indices: range, *, batch: int = 16, **env_kwargs
) -> list[tuple[Trajectory, bool]]:
    """Episodes ``indices`` of stream ``seed`` by the family's expert, ``batch`` side by side.

    Returns ``(trajectory, success)`` per episode.

    Episode ``j`` is reset with :func:`episode_seed` ``(seed, j)``, so each
    episode is the same whatever the batch size or which other episodes run.
    The episodes run as one batch (:func:`wrappers.batch.make_batch`): a
    :class:`~wrappers.batch.ViewBatch` where the task allows, else its ``gym.make``
    envs stepped one by one behind the same interface; one loop serves both.
    """
    views = make_batch(key, min(batch, len(indices)), **env_kwargs)
    try:
        return _expert_episodes(views, key, seed, indices)
    finally:
        views.close()


def _trajectory_of(episode: dict, terminated: bool) -> Trajectory:
    return Trajectory(
        obs=_stack_obs(episode["obs"]),
        acts=np.stack(episode["acts"]),
        infos=np.array(episode["infos"]),
        terminal=bool(terminated),
    )


def _row(observation, j: int):
    return {k: v[j] for k, v in observation.items()} if isinstance(observation, dict) else observation[j]


def _expert_episodes(views, key: TaskKey, seed: int, indices: range) -> list[tuple[Trajectory, bool]]:

    pending = list(indices)
    results: dict[int, tuple[Trajectory, bool]] = {}
    running: dict[int, dict] = {}  # row -> the episode it is playing
    active = EpisodeBatch(views.envs)
    expert = EXPERTS[key.task](active)
    while pending or running:
        free = [row for row in range(views.n) if row not in running][: len(pending)]
        if free:
            starting = [pending.pop(0) for _ in free]
            observation, _ = views.reset(free, seeds=[episode_seed(seed, j) for j in starting])
            for k, (row, j) in enumerate(zip(free, starting, strict=True)):
                running[row] = {"index": j, "obs": [_row(observation, k)], "acts": [], "infos": []}
        rows = np.array(sorted(running))
        active.active = rows
        actions, _ = expert.predict(None)
        out = views.step(actions, rows)
        kept = {k: out.info[k].tolist() for k in KEPT_INFO_KEYS if k in out.info}
        done, success = out.done.tolist(), out.info["is_success"].tolist()
        for j, row in enumerate(rows.tolist()):
            episode = running[row]
            episode["obs"].append(_row(out.observation, j))
            episode["acts"].append(actions[j])
            episode["infos"].append({k: column[j] for k, column in kept.items()})
            if done[j]:
                results[episode["index"]] = (_trajectory_of(episode, out.terminated[j]), bool(success[j]))
                del running[row]
    return [results[j] for j in indices]


def collect_demos(
    key: TaskKey | str, n_episodes: int, *, seed: int, batch: int = 16, progress: bool | None = None, **env_kwargs
) -> list[Trajectory]:
    """``n_episodes`` successful DLS-expert episodes of ``key``, in its observation space.

    They are the first ``n_episodes`` successful episodes of the stream
    ``seed`` (:func:`expert_episodes`): the same seed gives the same
    demonstrations whatever ``batch``, fewer demonstrations are a prefix of more,
    and every view sees the same episodes (:func:`view_demos` derives one view's
    from the bare task's). Failed episodes are dropped, as the paper does; more
    than ``MAX_ATTEMPTS_PER_DEMO`` attempts per kept episode raise
    :class:`ExpertFailureError`.
    """
    return [
        traj
        for _, traj in collect_indexed_demos(key, n_episodes, seed=seed, batch=batch, progress=progress, **env_kwargs)
    ]


def collect_indexed_demos(
    key: TaskKey | str, n_episodes: int, *, seed: int, batch: int = 16, progress: bool | None = None, **env_kwargs
) -> list[tuple[int, Trajectory]]:
    """:func:`collect_demos` with each demo's episode index in the stream (its reset seed is
    ``episode_seed(seed, index)``)."""
    if isinstance(n_episodes, bool) or not isinstance(n_episodes, int) or n_episodes < 1:
        raise InvalidArgumentError(f"n_episodes must be an int >= 1, got {n_episodes!r}")
    seed = check_seed(seed)
    key, env_kwargs = TaskKey.resolve(key, env_kwargs)
    kept: list[tuple[int, Trajectory]] = []
    attempted = 0
    shown = bar(n_episodes, f"demos {key}", progress, unit="demo")
    while len(kept) < n_episodes:
        if attempted >= MAX_ATTEMPTS_PER_DEMO * n_episodes:
            raise ExpertFailureError(
                f"the expert succeeded in only {len(kept)} of {attempted} episodes of {key} "
                f"({env_kwargs or 'default task'}); too few to collect {n_episodes} demonstrations"
            )
        chunk = range(attempted, attempted + max(batch, n_episodes - len(kept)))
        for index, (traj, success) in zip(
            chunk, expert_episodes(key, seed, chunk, batch=batch, **env_kwargs), strict=True
        ):
            if success and len(kept) < n_episodes:
                kept.append((index, traj))
                shown.update()
        attempted = chunk.stop
    shown.close()
    return kept


def view_demos(trajectories: Sequence[Trajectory], key: TaskKey | str, **wrapper_kwargs) -> list[Trajectory]:
    """Bare-task demonstrations as seen through view ``key.view``, replaying the view's wrapper step by step.

    The result equals recording the same episodes through the wrapper (tested):
    the views are functions of the bare observations (the plan views' pointer
    included), so the physics need not be simulated once per view.
    """

    key = TaskKey.coerce(key)
    spec = get_wrapper_spec(key.view)
    wrapper = make_wrapped_env(key.arm, key.depth, key.view, task=key.task, **wrapper_kwargs)
    if not spec.plan_driven and not hasattr(wrapper, "observation"):
        raise DemoMismatchError(
            f"view {key.view!r} is not a function of single observations; record its demos through it"
        )
    out = []
    for traj in trajectories:
        if not isinstance(traj.obs, DictObs):
            raise DemoMismatchError(
                f"view_demos needs bare-task demonstrations (Dict observations), got {type(traj.obs).__name__}"
            )
        bare = [{k: v[t] for k, v in traj.obs.items()} for t in range(len(traj.obs))]
        infos = [dict(i) for i in traj.infos] if traj.infos is not None else [{} for _ in range(len(traj))]
        if spec.plan_driven:
            first = wrapper.start(bare[0])
            rest = []
            for t, observation in enumerate(bare[1:]):
                rest.append(wrapper.advance_and_observe(observation))
                infos[t]["agent_pointer"] = wrapper.plan.active_index
            obs = np.stack([first, *rest])
        else:
            obs = np.stack([wrapper.observation(o) for o in bare])
        out.append(Trajectory(obs=obs, acts=traj.acts, infos=np.array(infos), terminal=traj.terminal))
    return out


def split_at_pointer_advances(trajectory: Trajectory) -> list[Trajectory]:
    """The depth-1 reach segments of a multi-step plan-wrapper rollout.

    A segment ends with the action whose step advanced ``info["agent_pointer"]``
    (its last observation already shows the next subgoal and is never a BC
    input); the next segment starts from that mid-trajectory pose.
    """
    if trajectory.infos is None or "agent_pointer" not in trajectory.infos[0]:
        raise DemoMismatchError("segments need per-step info['agent_pointer']: record demos on a plan-wrapper id")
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


MAX_DEMO_BYTES = 1 << 31  # declared uncompressed size of a whole demo file; far above any real one


_HEADER_READERS = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}


class _Bad(Exception):
    """A problem with a demo file, raised inside the reader and reported with its path."""


def _read_members(path: Path) -> dict[str, np.ndarray]:
    """Every ``.npy`` member of the ``.npz`` at ``path``, each size checked against its header before it is read."""
    arrays = {}
    with zipfile.ZipFile(path) as archive:
        infos = archive.infolist()
        total = sum(info.file_size for info in infos)
        if total > MAX_DEMO_BYTES:
            raise _Bad(f"members declare {total:,} bytes uncompressed, more than the {MAX_DEMO_BYTES:,} allowed")
        for info in infos:
            if not info.filename.endswith(".npy"):
                raise _Bad(f"member {info.filename!r} is not a .npy array")
            with archive.open(info) as member:
                version = np.lib.format.read_magic(member)
                read_header = _HEADER_READERS.get(version)
                if read_header is None:
                    raise _Bad(f"member {info.filename!r} is .npy version {version}, not one save_demos writes")
                shape, fortran, dtype = read_header(member)
                if dtype.hasobject:
                    raise _Bad(f"member {info.filename!r} holds Python objects (a pickle), which are never loaded")
                expected = member.tell() + int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
                if expected != info.file_size:
                    raise _Bad(
                        f"member {info.filename!r} declares shape {shape} of {dtype} ({expected:,} bytes with "
                        f"its header) but holds {info.file_size:,} bytes"
                    )
            with archive.open(info) as member:
                arrays[info.filename[: -len(".npy")]] = np.lib.format.read_array(member, allow_pickle=False)
    return arrays


def _meta(files: dict[str, np.ndarray]) -> dict:
    raw = files.pop("meta", None)
    if raw is None or raw.dtype != np.uint8 or raw.ndim != 1:
        raise _Bad("no meta record (a uint8 JSON header written by save_demos)")
    meta = json.loads(raw.tobytes().decode())
    if not isinstance(meta, dict):
        raise _Bad(f"meta must be a JSON object, got {type(meta).__name__}")
    if meta.get("format") != DEMO_FORMAT_VERSION:
        raise _Bad(f"demo format {meta.get('format')!r}, expected {DEMO_FORMAT_VERSION}")
    if not isinstance(meta.get("env_id"), str):
        raise _Bad("meta has no env_id string")
    n = meta.get("n_trajectories")
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise _Bad(f"meta n_trajectories must be an int >= 0, got {n!r}")
    groups = {name.split("/", 1)[0] for name in files}
    if groups != {str(i) for i in range(n)}:
        raise _Bad(f"meta says {n} trajectories but the file holds groups {sorted(groups, key=str)[:10]}")
    return meta


def _float_array(files: dict, name: str, ndim: int) -> np.ndarray:
    if name not in files:
        raise _Bad(f"member {name!r} is missing")
    array = files[name]
    if array.dtype.kind != "f" or array.ndim != ndim:
        raise _Bad(f"member {name!r} must be a {ndim}-D float array, got {array.dtype} of shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise _Bad(f"member {name!r} holds NaN or inf values")
    return array


def _trajectory(files: dict, i: int) -> Trajectory:
    acts = _float_array(files, f"{i}/acts", 2)
    dict_keys = sorted(k[len(f"{i}/obs/") :] for k in files if k.startswith(f"{i}/obs/"))
    if dict_keys:
        columns = {k: files[f"{i}/obs/{k}"] for k in dict_keys}
        bad = [k for k, v in columns.items() if v.dtype.kind not in "fiu" or not np.all(np.isfinite(v))]
        if bad:
            raise _Bad(f"observation keys {bad} of trajectory {i} are not finite numbers")
        obs = DictObs(columns)
    else:
        obs = _float_array(files, f"{i}/obs", 2)
    lengths = {len(v) for v in (obs.values() if dict_keys else [obs])}
    if lengths != {len(acts) + 1}:
        raise _Bad(f"trajectory {i}: {len(acts)} actions need {len(acts) + 1} observations, got {sorted(lengths)}")
    terminal = files.get(f"{i}/terminal")
    if terminal is None or terminal.shape != () or terminal.dtype != np.bool_:
        raise _Bad(f"trajectory {i}: member {i}/terminal must be a boolean scalar")
    info_keys = [k for k in KEPT_INFO_KEYS if f"{i}/info/{k}" in files]
    infos = None
    if info_keys:
        columns = {k: files[f"{i}/info/{k}"] for k in info_keys}
        for k, column in columns.items():
            if column.dtype.kind not in "iu" or column.shape != (len(acts),):
                raise _Bad(
                    f"trajectory {i}: info column {k!r} must be {len(acts)} integers, got {column.dtype} {column.shape}"
                )
        infos = np.array([{k: int(columns[k][t]) for k in info_keys} for t in range(len(acts))])
    return Trajectory(obs=obs, acts=acts, infos=infos, terminal=bool(terminal))


def load_demos(path: str | os.PathLike) -> tuple[list[Trajectory], TaskKey]:
    """Reads ``(trajectories, key)`` written by :func:`save_demos`; never unpickles.

    Any problem (corrupt or truncated file, a pickle, sizes that disagree with
    their headers, missing or malformed members, NaN values) raises
    :class:`DemoFormatError` naming the path and the problem; sizes are checked
    against the headers before anything is decompressed.
    """
    path = Path(path)
    if (problem := regular_file_problem(path)) is not None:
        raise DemoFormatError(f"{path}: {problem}")
    try:
        files = _read_members(path)
        meta = _meta(files)
        key = TaskKey.parse(meta["env_id"])
        trajectories = [_trajectory(files, i) for i in range(meta["n_trajectories"])]
    except _Bad as exc:
        raise DemoFormatError(f"{path}: {exc}") from None
    except SeqReachError as exc:  # an env id that does not parse
        raise DemoFormatError(f"{path}: {exc}") from exc
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error, UnicodeDecodeError) as exc:
        raise DemoFormatError(f"{path}: not a readable SeqReach demo file ({type(exc).__name__}: {exc})") from exc
    return trajectories, key


if __name__ == "__main__":  # ``python -m policies.demos export ...``: the Minari export's command (policies.minari_io)
    from policies.minari_io import main

    sys.exit(main())
