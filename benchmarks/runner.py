"""Computing one cell: build its agent (training what is not cached), evaluate it, store the record.

Training artifacts that several cells share (demonstrations, a source agent, a
skill serving every depth, a tuning) are cached under the output folder and
built under a lock, so cells stay independent tasks that any executor can run
in any order.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable

import torch as th

from benchmarks.cells import Cell, CellStore
from benchmarks.experiments import get_experiment
from benchmarks.experiments.base import EVAL_SEED_BASE
from policies import AgentConfig, collect_demos, evaluate, load, load_demos, save, save_demos, train_bc, transfer
from policies.io import write_json_atomic
from seqreach_gym.errors import CheckpointError, DemoFormatError
from seqreach_gym.keys import TaskKey


class CellRunner:
    """Computes cells against a :class:`CellStore`; one instance per worker process."""

    def __init__(self, store: CellStore):
        self.store = store

    @staticmethod
    def tag(config: AgentConfig | dict) -> str:
        """A short hash of a config, for cache names."""
        data = config if isinstance(config, dict) else config.to_dict()
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:8]

    # ------------------------------------------------------------ caches
    def _cached(self, path, lock_name: str, build: Callable[[], None], read: Callable, unreadable: tuple):
        """``read(path)``, building the file first if absent; an unreadable file is set aside and rebuilt."""
        with self.store.lock(lock_name):
            if path.is_file():
                try:
                    return read(path)
                except unreadable as exc:
                    self.store.set_aside(path, str(exc))
            build()
            return read(path)

    def demos(self, key: TaskKey, n: int, seed: int):
        path = self.store.cache / "demos" / f"{key.env_id()}-n{n}-s{seed}.npz"
        return self._cached(
            path, path.stem, lambda: save_demos(collect_demos(key, n, seed=seed), path, key=key),
            lambda p: load_demos(p)[0], (DemoFormatError,),
        )

    def cached_agent(self, name: str, build: Callable):
        path = self.store.cache / "models" / f"{name}.safetensors"
        return self._cached(path, name, lambda: save(build(), path), load, (CheckpointError,))

    def cached_json(self, name: str, build: Callable[[], dict]) -> dict:
        path = self.store.cache / f"{name}.json"

        def read(p):
            data = json.loads(p.read_text())
            if not isinstance(data, dict):
                raise ValueError(f"a JSON {type(data).__name__}, not an object")
            return data

        return self._cached(path, name, lambda: write_json_atomic(path, build()), read, (ValueError, UnicodeDecodeError))

    def bc_agent(self, key: TaskKey, n: int, seed: int, config: AgentConfig):
        return self.cached_agent(
            f"bc-{key.view}-{key.arm}-K{key.depth}-n{n}-s{seed}-{self.tag(config)}",
            lambda: train_bc(key, self.demos(key, n, seed), seed=seed, config=config),
        )

    def transferred(self, source: str, key: TaskKey, n: int, seed: int, config: AgentConfig):
        return self.cached_agent(
            f"xfer-{key.view}-{source}-to-{key.arm}-K{key.depth}-n{n}-s{seed}-{self.tag(config)}",
            lambda: transfer(self.bc_agent(key.with_arm(source), n, seed, config), key, self.demos(key, n, seed), seed=seed),
        )

    def trained_for(self, cell: Cell, key: TaskKey, config: AgentConfig):
        """The BC agent on ``key`` with the cell's budget and seed: trained on the arm, or transferred to it."""
        if cell.source is None:
            return self.bc_agent(key, cell.budget, cell.seed, config)
        return self.transferred(cell.source, key, cell.budget, cell.seed, config)

    # ------------------------------------------------------------ cells
    def run(self, cell: Cell) -> dict:
        """Compute ``cell`` (training what is not cached) and store its result."""
        th.set_num_threads(1)  # results must not depend on how many workers share the machine
        start = time.perf_counter()
        config = AgentConfig.from_dict(dict(cell.config))
        built = get_experiment(cell.experiment).builders[cell.agent](self, cell, config)
        result = evaluate(built.agent, built.key, n_episodes=cell.n_episodes, seed=EVAL_SEED_BASE + cell.seed)
        record = {
            "success": result.success_rate,
            "n_episodes": result.n_episodes,
            "episodes": result.to_dict(),
            "seconds": time.perf_counter() - start,
            **built.extra,
        }
        self.store.write(cell, record)
        return record
