"""Benchmark cells: one independent (experiment, agent, arm, depth, seed, budget) task each.

A cell's result is a JSON file under ``<out>/cells/``, named by a hash of the
cell's full config and written atomically, so a rerun skips finished cells and
a killed run loses only the cells in flight.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

from policies.io import write_json_atomic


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
        config: The shared ``AgentConfig`` as sorted (name, value) pairs (part of the key).
        tuning: The recurrent tuning grid, for ``gru_tuned`` cells (part of the key).
    """

    experiment: str
    agent: str
    arm: str
    depth: int
    seed: int
    budget: int
    n_episodes: int
    source: str | None
    config: tuple[tuple[str, object], ...]
    tuning: tuple[tuple[str, object], ...] = ()

    def to_dict(self) -> dict:
        out = asdict(self)
        out["config"] = dict(self.config)
        out["tuning"] = dict(self.tuning)
        return out

    @property
    def key(self) -> str:
        digest = hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]
        return f"{self.experiment}-{self.agent}-{self.arm}-K{self.depth}-s{self.seed}-n{self.budget}-{digest}"


class CellStore:
    """Finished cells under ``<root>/cells``; caches (demos, models) under ``<root>/cache``."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self.cells = self.root / "cells"
        self.cache = self.root / "cache"

    def path(self, cell: Cell) -> Path:
        return self.cells / f"{cell.key}.json"

    def is_done(self, cell: Cell) -> bool:
        return self.path(cell).is_file()

    def write(self, cell: Cell, result: dict) -> None:
        write_json_atomic(self.path(cell), {"cell": cell.to_dict(), "key": cell.key, **result})

    def read_all(self) -> list[dict]:
        """Every finished cell's record, in key order (so reports do not depend on completion order)."""
        if not self.cells.is_dir():
            return []
        return [json.loads(p.read_text()) for p in sorted(self.cells.glob("*.json"))]

    @contextlib.contextmanager
    def lock(self, name: str):
        """An exclusive lock on a cache entry, so that two workers never build it twice."""
        self.cache.mkdir(parents=True, exist_ok=True)
        with open(self.cache / f"{name}.lock", "w") as handle:
            fcntl.flock(handle, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)
