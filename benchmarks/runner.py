"""Computing one cell: build its agent (training what is not cached), evaluate it, store the record.

Training artifacts that several cells share (demonstrations, a source agent, a
skill serving every depth, a tuning) are cached under the output folder and
built under a lock, so cells stay independent tasks that any executor can run
in any order. Every cache name carries the cell's regime, so the two target
samplings never share an artifact.
"""

from __future__ import annotations

import contextlib
import json
import time
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import torch as th

from benchmarks.cells import Cell, CellStore, config_tag
from benchmarks.experiments import get_experiment, twin_of
from benchmarks.experiments.base import EVAL_SEED_BASE, TrainingGroup
from benchmarks.plugins import is_plugin_cell, run_plugin_cell
from benchmarks.provenance import math_tag, provenance
from policies import (
    AgentConfig,
    collect_demos,
    evaluate,
    load,
    load_demos,
    save,
    save_demos,
    train_bc,
    transfer,
)
from policies.bc import train_bc_group
from policies.config import TrainStats
from policies.demos import view_demos
from policies.io import write_json_atomic
from policies.resume import take_carried_cpu
from seqreach_gym.errors import CacheFormatError, CheckpointError, DemoFormatError
from seqreach_gym.keys import TaskKey


class CellRunner:
    """Computes cells against a :class:`CellStore`; one instance per worker process."""

    # Demonstrations read back from the cache, by file identity and view: cells of one worker
    # reuse them instead of re-reading and re-validating the file.
    MEMO_SIZE = 16

    def __init__(self, store: CellStore):
        self.store = store
        self._memo: OrderedDict[tuple, list] = OrderedDict()
        self._charged = 0.0  # CPU seconds spent outside this cell's own process time (a group's share), for it

    tag = staticmethod(config_tag)  # a short hash of a config, for cache names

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

    def demos(self, key: TaskKey, n: int, seed: int, regime: str = "near_home"):
        """``n`` successful expert rollouts of ``key`` from ``seed`` in ``regime``.

        The bare task's rollouts are recorded once and cached; every view's are
        derived from them (the same episodes, seen differently), and fewer
        rollouts of a stream are the first ones of a larger cached file.
        """
        bare = key.bare
        folder = self.store.cache / "demos" / regime
        for larger in sorted(
            folder.glob(f"{bare.env_id()}-n*-s{seed}.npz"), key=lambda p: int(p.stem.split("-n")[-1].split("-s")[0])
        ):
            if int(larger.stem.split("-n")[-1].split("-s")[0]) >= n:
                try:
                    return self._viewed(larger, n, key)
                except DemoFormatError:
                    continue  # the lookup below sets an unreadable file aside when it is the exact one
        path = folder / f"{bare.env_id()}-n{n}-s{seed}.npz"
        return self._cached(
            path,
            f"demos-{regime}-{path.stem}",
            lambda: save_demos(collect_demos(bare, n, seed=seed, target_sampling=regime), path, key=bare),
            lambda p: self._viewed(p, n, key),
            (DemoFormatError,),
        )

    def _viewed(self, path, n: int, key: TaskKey) -> list:
        """The first ``n`` rollouts of the demo file ``path``, seen through ``key``'s view; memoized per file version
        (the file's own read too, so the views of one task read it once)."""
        stat = path.stat()
        version = (str(path), stat.st_mtime_ns, stat.st_size)
        memo_key = (*version, n, key)
        if memo_key not in self._memo:
            trajectories, held = self._remembered(version, lambda: load_demos(path))
            if held != key.bare:  # a file of another task under this one's name: set aside and rebuilt
                raise DemoFormatError(f"{path} holds demonstrations of {held}, not of {key.bare}")
            trajectories = trajectories[:n]
            self._remember(memo_key, trajectories if key.view is None else view_demos(trajectories, key))
        self._memo.move_to_end(memo_key)
        return list(self._memo[memo_key])

    def _remembered(self, memo_key: tuple, read: Callable[[], Any]) -> Any:
        if memo_key not in self._memo:
            self._remember(memo_key, read())
        self._memo.move_to_end(memo_key)
        return self._memo[memo_key]

    def _remember(self, memo_key: tuple, value: list) -> None:
        self._memo[memo_key] = value
        while len(self._memo) > self.MEMO_SIZE:
            self._memo.popitem(last=False)

    def cached_agent(self, name: str, build: Callable, key: TaskKey | None = None):
        """The agent cached as ``name``, built and saved first if absent. With ``key``, a cached agent for
        another task (a file copied over this one's) is set aside and rebuilt like an unreadable one."""
        path = self._model_path(name)

        def read(p):
            agent = load(p) if key is None else load(p, arm=key.arm)
            if key is not None and getattr(agent, "key", key) != key:
                raise CheckpointError(f"{p} holds an agent for {agent.key}, not for {key}")
            self._charge(_cost_path(p))
            return agent

        return self._cached(path, f"model-{name}", lambda: save(build(), path), read, (CheckpointError,))

    def _model_path(self, name: str):
        return self.store.cache / "models" / math_tag() / f"{name}.safetensors"  # never another math path's

    def _charge(self, cost_path) -> None:
        """Add the CPU seconds a group training left for this agent to the cell being computed, once."""
        try:
            seconds = float(json.loads(cost_path.read_text())["cpu_seconds"])
        except (OSError, ValueError, KeyError, TypeError):
            return
        cost_path.unlink(missing_ok=True)
        self._charged += seconds

    def resume_path(self, name: str, suffix: str = ".pt"):
        """Where the training of cached artifact ``name`` keeps its resume point while it runs (built under
        its lock)."""
        return self.store.cache / "resume" / math_tag() / f"{name}{suffix}"

    def cached_training(self, name: str, train: Callable, key: TaskKey | None = None):
        """:meth:`cached_agent` for a training: ``train(resume_path)`` builds it, resuming from that point if killed."""
        return self.cached_agent(name, lambda: train(self.resume_path(name)), key)

    def cached_json(self, name: str, build: Callable[[], dict]) -> dict:
        path = self.store.cache / f"{name}.json"

        def read(p):
            data = json.loads(p.read_text())
            if not isinstance(data, dict):
                raise CacheFormatError(f"a JSON {type(data).__name__}, not an object")
            return data

        return self._cached(
            path, f"json-{name}", lambda: write_json_atomic(path, build()), read, (ValueError, UnicodeDecodeError)
        )

    def bc_name(self, key: TaskKey, n: int, seed: int, config: AgentConfig, regime: str = "near_home") -> str:
        """The cache name of the BC agent :meth:`bc_agent` trains."""
        return f"bc-{regime}-{key.view}-{key.arm}-K{key.depth}-n{n}-s{seed}-{self.tag(config)}"

    def bc_agent(self, key: TaskKey, n: int, seed: int, config: AgentConfig, regime: str = "near_home"):
        return self.cached_training(
            self.bc_name(key, n, seed, config, regime),
            lambda resume: train_bc(key, self.demos(key, n, seed, regime), seed=seed, config=config, resume=resume),
            key,
        )

    def train_group(self, group: TrainingGroup) -> str:
        """Train the group's BC agents that are not cached yet in one stack (:func:`policies.bc.train_bc_group`: the
        same weights as each trained alone) and cache each as it ends, with its share of the group's CPU seconds
        for the first cell that reads it (:meth:`cached_agent`). Returns ``"trained"``."""
        th.set_num_threads(1)
        cpu_start = time.process_time()
        names = [self.bc_name(t.key, t.n, t.seed, t.config, t.regime) for t in group.trainings]
        locks = {name: contextlib.ExitStack() for name in sorted(set(names))}
        try:
            for name, lock in locks.items():  # one order for every worker: no two groups wait on each other
                lock.enter_context(self.store.lock(f"model-{name}"))
            unique = dict(zip(names, group.trainings, strict=True))
            todo = [(t, name) for name, t in unique.items() if not self._model_path(name).is_file()]
            if not todo:
                return "trained"
            given = [(t.key, self.demos(t.key, t.n, t.seed, t.regime), t.seed) for t, _ in todo]
            ledger = _CostLedger(len(todo), cpu_start)

            def trained(i: int, agent) -> None:
                name = todo[i][1]
                path = self._model_path(name)
                ledger.add(take_carried_cpu())  # what a killed group had spent on the points this one resumed
                write_json_atomic(_cost_path(path), {"cpu_seconds": ledger.finished(i)})
                save(agent, path)
                locks[name].close()  # a cell waiting for this model goes on while the rest train

            train_bc_group(
                given,
                config=todo[0][0].config,
                on_trained=trained,
                resume=[self.resume_path(name) for _, name in todo],
            )
        finally:
            for lock in locks.values():
                lock.close()
        return "trained"

    def transferred(self, source: str, key: TaskKey, n: int, seed: int, config: AgentConfig, regime: str = "near_home"):
        return self.cached_training(
            f"xfer-{regime}-{key.view}-{source}-to-{key.arm}-K{key.depth}-n{n}-s{seed}-{self.tag(config)}",
            lambda resume: transfer(
                self.bc_agent(key.with_arm(source), n, seed, config, regime),
                key,
                self.demos(key, n, seed, regime),
                seed=seed,
                resume=resume,
            ),
            key,
        )

    def trained_for(self, cell: Cell, key: TaskKey, config: AgentConfig):
        """The BC agent on ``key`` with the cell's budget, seed and regime: trained on the arm, or transferred to it."""
        if cell.source is None:
            return self.bc_agent(key, cell.budget, cell.seed, config, cell.regime)
        return self.transferred(cell.source, key, cell.budget, cell.seed, config, cell.regime)

    # ------------------------------------------------------------ cells
    def _elapsed(self, start: float, cpu_start: float) -> dict:
        """A cell's wall seconds and CPU seconds: this process's since the cell began, plus what group trainings
        spent on the agents it read (:meth:`train_group`) and what killed trainings it resumed had spent.

        The CPU figure is what the cost estimates add up: unlike wall time, it does not
        grow when other work shares the cores or the run is paused.
        """
        cpu = time.process_time() - cpu_start + self._charged + take_carried_cpu()
        return {"seconds": time.perf_counter() - start, "cpu_seconds": cpu}

    def run(self, cell: Cell) -> dict:
        """Compute ``cell`` (training what is not cached) and store its result."""
        th.set_num_threads(1)  # results must not depend on how many workers share the machine
        origin = provenance()  # before the clock: a process's first call runs the math canary
        self._charged = 0.0
        start, cpu_start = time.perf_counter(), time.process_time()
        config = cell.config
        experiment = get_experiment(cell.experiment)
        twin = twin_of(cell)
        if twin is not None and (done := self.store.read(twin)) is not None:
            # the same computation, finished under another experiment's name: its record, not a second run
            kept = {k: v for k, v in done.items() if k not in ("cell", "key", "seconds", "cpu_seconds", "twin")}
            record = {**kept, "twin": twin.key, **self._elapsed(start, cpu_start)}
            self.store.write(cell, record)
            return record
        if experiment.compute is not None:
            # n_episodes is the profile's evaluation size; an analysis records what it rests on under its own names
            record = {
                **experiment.compute(self, cell, config),
                "n_episodes": cell.n_episodes,
                **self._elapsed(start, cpu_start),
                "provenance": origin,
            }
            self.store.write(cell, record)
            return record
        if is_plugin_cell(cell):  # an outside agent's row (benchmarks.plugins): its errors name it and the cell
            built, result = run_plugin_cell(self, cell, config, _evaluate_built)
        else:
            built = experiment.builders[cell.agent](self, cell, config)
            result = _evaluate_built(built, cell)
        stats = _train_stats(getattr(built.agent, "train_stats", None))
        record = {
            "success": result.success_rate,
            "n_episodes": result.n_episodes,
            "episodes": result.to_dict(),
            **self._elapsed(start, cpu_start),
            **({"train": stats} if stats is not None else {}),
            **built.extra,
            "provenance": origin,
        }
        self.store.write(cell, record)
        return record


def _evaluate_built(built, cell: Cell):
    """The cell's held-out evaluation of a built agent: its episodes, seeds and regime."""
    return evaluate(
        built.agent,
        built.key,
        n_episodes=cell.n_episodes,
        seed=EVAL_SEED_BASE + cell.seed,
        env_kwargs={"target_sampling": cell.regime, **built.env_kwargs},
    )


def _train_stats(stats) -> dict | None:
    """What an agent reports of its training, as a record keeps it: a :class:`~policies.config.TrainStats`
    (anything else, such as a plugin's own object, is not recorded)."""
    if not isinstance(stats, TrainStats):
        return None
    return stats.to_dict()


class _CostLedger:
    """Shares a group training's CPU seconds among its models: each stretch between two models ending is split
    evenly among the models still training in it (so the shares add up to the group's whole CPU time)."""

    def __init__(self, n: int, cpu_start: float):
        self.running, self.owed, self.last = n, [0.0] * n, cpu_start
        self.extra = 0.0

    def add(self, seconds: float) -> None:
        """CPU seconds spent outside this process (a killed group's, on the points it resumes), shared out alike."""
        self.extra += seconds

    def finished(self, i: int) -> float:
        now = time.process_time()
        share = (now - self.last + self.extra) / self.running
        self.extra = 0.0
        self.owed = [owed + share for owed in self.owed]
        self.last, self.running = now, self.running - 1
        return self.owed[i]


def _cost_path(model_path):
    """Where a group training leaves a cached agent's share of its CPU seconds, until a cell takes it."""
    return model_path.with_suffix(".cpu.json")
