"""Benchmark cells: one independent (experiment, agent, arm, depth, seed, budget) task each.

A cell's result is a JSON file under ``<out>/cells/``, named by a hash of the
cell's full config and written atomically, so a rerun skips finished cells and
a killed run loses only the cells in flight. A cell file that does not parse or
does not match its cell is moved aside to ``<out>/corrupt/`` (never deleted) and
the cell computed again. A run claims a cell before computing it, so two runs
on one folder share the work instead of doing it twice.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import filelock

from policies.config import AgentConfig
from policies.io import regular_file_problem, write_json_atomic
from seqreach_gym.errors import InvalidArgumentError

# Bumped whenever what a cell means changes (2: per-depth matched skills, the
# shared budget with its gradient-step floor, regimes), so a folder's old
# results are never taken for new ones.
PROTOCOL = 2


@dataclass(frozen=True)
class Cell:
    """One benchmark task.

    Attributes:
        experiment: A name of the experiment registry (``within``, ``cross``, ...).
        agent: One of that experiment's agents (``deliberative``, ``gru_tuned``, ``V2``, ...).
        arm: The arm evaluated on (the target arm under transfer).
        depth: Task depth K evaluated.
        seed: Training seed (demos and weights); evaluation uses a held-out seed.
        budget: Expert rollouts given to the agent (per arm it trains on).
        n_episodes: Evaluation episodes.
        source: The source arm under transfer, else None.
        config: The shared :class:`~policies.config.AgentConfig` the cell's agents train under (part of the key).
        tuning: The recurrent tuning grid, for ``gru_tuned`` cells (part of the key).
        regime: The env's ``target_sampling`` (``near_home`` or ``workspace``).
        protocol: :data:`PROTOCOL` when the cell was made.
    """

    experiment: str
    agent: str
    arm: str
    depth: int
    seed: int
    budget: int
    n_episodes: int
    source: str | None
    config: AgentConfig
    tuning: tuple[tuple[str, object], ...] = ()
    regime: str = "near_home"
    protocol: int = PROTOCOL

    @classmethod
    def from_dict(cls, data: dict) -> Cell:
        """The cell of a record's ``cell`` dict (:meth:`to_dict`'s inverse); :class:`InvalidArgumentError` where its
        config is not an ``AgentConfig``'s every field (the cell would not keep its key)."""
        config = data["config"]
        expected = {f.name for f in fields(AgentConfig)}
        if not isinstance(config, dict) or set(config) != expected:
            raise InvalidArgumentError(f"a cell's config must have the fields {sorted(expected)}, got {config!r}")
        return cls(**{**data, "config": AgentConfig(**config), "tuning": tuple(sorted(data["tuning"].items()))})

    def to_dict(self) -> dict:
        """The cell as JSON-ready data, what its record keeps and its :attr:`key` hashes."""
        return {**asdict(self), "config": self.config.to_dict(), "tuning": dict(self.tuning)}

    @property
    def key(self) -> str:
        """The cell's file name: readable fields plus a digest of :meth:`to_dict` (:func:`cell_key`)."""
        return cell_key(self.to_dict())


def digest(data, length: int) -> str:
    """The one key derivation: the first ``length`` hex digits of the SHA-256 of ``data`` as canonical JSON (sorted
    keys; tuples as lists)."""
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:length]


def config_tag(config) -> str:
    """A short :func:`digest` of a config (an ``AgentConfig`` or its dict, a tuning grid), for cache names."""
    return digest(config if isinstance(config, dict) else config.to_dict(), 8)


def cell_key(cell: dict) -> str:
    """The file name of a cell, from its dict form: readable fields plus a :func:`digest` of the whole cell."""
    fields_ = f"{cell['experiment']}-{cell['agent']}-{cell['arm']}-K{cell['depth']}-s{cell['seed']}-n{cell['budget']}"
    return f"{fields_}-{digest(cell, 16)}"


CELL_FIELDS = tuple(f.name for f in fields(Cell))


def record_problem(record: object, path: Path | None) -> str | None:
    """Why ``record`` (a parsed cell file at ``path``, or a summary's record: None) is not a finished cell, or None if
    it is one."""
    if not isinstance(record, dict):
        return f"a JSON {type(record).__name__}, not an object"
    cell = record.get("cell")
    if not isinstance(cell, dict) or set(cell) != set(CELL_FIELDS):
        return "no cell description with the fields " + ", ".join(CELL_FIELDS)
    try:
        key = cell_key(cell)
    except (TypeError, KeyError, ValueError):
        return "a cell description that cannot be keyed"
    if record.get("key") != key or (path is not None and path.stem != key):
        return f"its key does not match its cell (expected {key})"
    success, n = record.get("success"), record.get("n_episodes")
    if (
        not isinstance(success, (int, float))
        or isinstance(success, bool)
        or not (math.isfinite(success) and 0 <= success <= 1)
    ):
        return f"success must be a number in [0, 1], got {success!r}"
    if not isinstance(n, int) or isinstance(n, bool) or n != cell.get("n_episodes"):
        return f"n_episodes must equal the cell's {cell.get('n_episodes')!r}, got {n!r}"
    if "episodes" in record:  # per-episode outcomes, which the tables read
        episodes = record["episodes"]
        if not isinstance(episodes, dict):
            return f"episodes must be an object, got {type(episodes).__name__}"
        for name in EPISODE_FIELDS:
            column = episodes.get(name)
            if not isinstance(column, list) or len(column) != n or not all(_is_int(v) and v >= 0 for v in column):
                return f"episodes.{name} must be a list of {n} ints >= 0"
    if "train" in record:  # what training used, which the supervision tables read
        train = record["train"]
        if not isinstance(train, dict) or not all(_is_int(train.get(f)) and train[f] >= 0 for f in TRAIN_FIELDS):
            return f"train must be an object of ints >= 0 with {', '.join(TRAIN_FIELDS)}"
    return None


EPISODE_FIELDS = ("lengths", "subgoals_reached")
TRAIN_FIELDS = ("n_trajectories", "n_samples", "n_epochs", "n_gradient_steps")


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@contextlib.contextmanager
def file_lock(path: Path, block: bool = True) -> Iterator[bool]:
    """``with file_lock(p) as held:``, an exclusive ``filelock.FileLock`` on ``p`` that leaves no file behind.

    ``held`` is False only when ``block`` is False and another process holds it. The
    lock file is unlinked while still held: a process that opened it just before finds
    its inode unlinked once it gets the lock, and filelock tries again on the new file,
    so two holders never coexist. Where the filesystem has no ``flock`` (some network
    filesystems), filelock falls back to its soft lock.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = filelock.FileLock(path)
    try:
        lock.acquire(blocking=block)
    except filelock.Timeout:
        yield False
        return
    try:
        yield True
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
        lock.release()


class CellStore:
    """Finished cells under ``<root>/cells``; caches (demos, models) under ``<root>/cache``."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self.cells = self.root / "cells"
        self.cache = self.root / "cache"
        self.locks = self.root / "locks"
        self.corrupt = self.root / "corrupt"

    def path(self, cell: Cell) -> Path:
        return self.cells / f"{cell.key}.json"

    def set_aside(self, path: Path, reason: str) -> Path:
        """Move a bad file to ``<root>/corrupt/`` (never delete it) and say so on stderr."""
        self.corrupt.mkdir(parents=True, exist_ok=True)
        target = self.corrupt / f"{path.name}.{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"
        os.replace(path, target)
        print(f"warning: {path} is unusable ({reason}); moved to {target}, it will be rebuilt", file=sys.stderr)
        return target

    def _load(self, path: Path) -> dict | None:
        """The record at ``path`` if it is a valid finished cell; a bad one is set aside.

        Anything but a regular file (a FIFO would block the read, a device never end it) is set aside unread.
        """
        if not os.path.lexists(path):
            return None
        if (problem := regular_file_problem(path)) is not None:
            self.set_aside(path, f"it {problem}")
            return None
        try:
            record = json.loads(path.read_text())
        except FileNotFoundError:
            return None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            self.set_aside(path, f"not JSON: {exc}")
            return None
        problem = record_problem(record, path)
        if problem:
            self.set_aside(path, problem)
            return None
        return record

    def read(self, cell: Cell) -> dict | None:
        return self._load(self.path(cell))

    def is_done(self, cell: Cell) -> bool:
        return self.read(cell) is not None

    def write(self, cell: Cell, result: dict) -> None:
        write_json_atomic(self.path(cell), {"cell": cell.to_dict(), "key": cell.key, **result})

    def read_all(self) -> list[dict]:
        """Every valid finished cell's record, in key order (so reports do not depend on completion order)."""
        if not self.cells.is_dir():
            return []
        records = (self._load(p) for p in sorted(self.cells.glob("*.json")))
        return [r for r in records if r is not None]

    def claim(self, cell: Cell, block: bool = True):
        """A lock on computing ``cell``: ``with store.claim(cell, block=False) as mine:``."""
        return file_lock(self.locks / f"cell-{cell.key}.lock", block)

    def lock(self, name: str):
        """An exclusive lock on a cache entry, so that two workers never build it twice."""
        return file_lock(self.locks / f"{name.replace('/', '-')}.lock")
