"""The five experiments as lists of cells, and the runner that computes one cell.

Training artifacts that several cells share (demonstrations, a source agent, a
skill serving every depth) are cached under the output folder and built under
a lock, so cells stay independent tasks that any executor can run in any order.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass

import torch as th

from benchmarks.cells import Cell, CellStore, write_json_atomic
from policies import (
    AgentConfig,
    DeliberativeAgent,
    collect_demos,
    evaluate,
    load,
    load_demos,
    save,
    save_demos,
    train_bc,
    train_recurrent_bc,
    transfer,
    tune_recurrent_bc,
)
from seqreach_gym import SOURCE_ARMS, env_id

EXPERIMENTS = ("within", "cross", "recurrent", "budget", "coding")
DEPTHS = (1, 2, 3, 4)
SKILL_DEPTH = 4  # the deliberative skill's segments come from depth-4 rollouts (the paper's accounting)
BUDGET_DEPTH = 3
BUDGETS = (3, 10, 30, 100)
EVAL_SEED_BASE = 1_000_000  # held-out evaluation episodes; demos use the training seed itself
VAL_SEED_BASE = 2_000_000  # recurrent checkpoint selection; never the evaluation seed
# Cross-morphology pairing, fixed: each source arm transfers to the next one in the table.
CROSS_PAIRS: dict[str, str] = {t: s for s, t in zip(SOURCE_ARMS, SOURCE_ARMS[1:] + SOURCE_ARMS[:1])}
CODING_VIEWS = {"V1": "AgentPointer", "V2": "Token", "V3": "Latent"}
FLAT_VIEWS = {"oracle": "Hint", "reactive": "NoHint"}
AGENTS = ("deliberative", *FLAT_VIEWS)  # the three agents of Tables 1 and 3
RECURRENT_AGENTS = ("gru_matched", "gru_tuned")
RUN_ORDER = ("within", "cross", "coding", "budget", "recurrent")  # the gate's experiments first
TUNED_GRID = {"hidden_sizes": (128, 256, 512), "lrs": (1e-3, 3e-4), "epochs": 200}


@dataclass(frozen=True)
class Profile:
    """How big a run is."""

    experiments: tuple[str, ...]
    arms: tuple[str, ...]
    depths: tuple[int, ...]
    seeds: tuple[int, ...]
    n_episodes: int
    n_demos: int
    budgets: tuple[int, ...] = BUDGETS
    config: AgentConfig = AgentConfig()
    tuned_grid: tuple = tuple(sorted(TUNED_GRID.items()))  # (name, value) pairs of TUNED_GRID's keys
    # The paper trains the tuned GRU's chosen config once per depth; the tuning itself uses seed 0.
    tuned_seeds: tuple[int, ...] = (0,)


PROFILES = {
    "quick": Profile(("within",), ("panda", "kinova_gen3", "ur10e"), DEPTHS, (0,), n_episodes=30, n_demos=50),
    "paper": Profile(EXPERIMENTS, SOURCE_ARMS, DEPTHS, (0, 1, 2), n_episodes=60, n_demos=100),
}


def make_cells(profile: Profile) -> list[Cell]:
    """Every cell of ``profile``, in the order :func:`_schedule_key` gives."""
    config = tuple(sorted(profile.config.to_dict().items()))
    cells = []

    def add(experiment, agent, arm, depth, seed, budget, source=None):
        tuning = profile.tuned_grid if agent == "gru_tuned" else ()
        cells.append(Cell(experiment, agent, arm, depth, seed, budget, profile.n_episodes, source, config, tuning))

    for experiment in profile.experiments:
        for seed in profile.seeds:
            for arm in profile.arms:
                source = CROSS_PAIRS.get(arm, profile.arms[0]) if experiment in ("cross", "coding") else None
                if experiment in ("within", "cross"):
                    for agent in AGENTS:
                        for depth in profile.depths:
                            add(experiment, agent, arm, depth, seed, profile.n_demos, source)
                elif experiment == "coding":
                    for agent in CODING_VIEWS:
                        for depth in profile.depths:
                            add(experiment, agent, arm, depth, seed, profile.n_demos, source)
                elif experiment == "budget":
                    for budget in profile.budgets:
                        for agent in AGENTS:
                            add(experiment, agent, arm, BUDGET_DEPTH, seed, budget)
                elif experiment == "recurrent":
                    for agent in RECURRENT_AGENTS:
                        if agent == "gru_tuned" and seed not in profile.tuned_seeds:
                            continue
                        for depth in profile.depths:
                            add(experiment, agent, arm, depth, seed, profile.n_demos)
    return sorted(cells, key=_schedule_key(profile))


def _schedule_key(profile: Profile):
    """Run order: experiments the gate needs first, recurrent tuning last; arms innermost.

    Neighbouring cells then belong to different arms, so two workers rarely
    wait on the same shared artifact (a skill serving every depth, or one
    arm's GRU tuning) while a core idles. Order never changes a result.
    """
    experiments = {e: i for i, e in enumerate(RUN_ORDER)}
    agents = {a: i for i, a in enumerate((*AGENTS, *CODING_VIEWS, *RECURRENT_AGENTS))}
    arms = {a: i for i, a in enumerate(profile.arms)}
    return lambda c: (experiments[c.experiment], agents[c.agent], c.seed, c.depth, c.budget, arms[c.arm])


class CellRunner:
    """Computes cells against a :class:`CellStore`; one instance per worker process."""

    def __init__(self, store: CellStore):
        self.store = store

    # ------------------------------------------------------------ caches
    def demos(self, name: str, n: int, seed: int):
        path = self.store.cache / "demos" / f"{name}-n{n}-s{seed}.npz"
        with self.store.lock(path.stem):
            if not path.is_file():
                save_demos(collect_demos(name, n, seed=seed), path, env_id=name)
        return load_demos(path)[0]

    def _cached_agent(self, name: str, build):
        path = self.store.cache / "models" / f"{name}.safetensors"
        with self.store.lock(name):
            if not path.is_file():
                save(build(), path)
        return load(path)

    def bc_agent(self, view: str, arm: str, depth: int, n: int, seed: int, config: AgentConfig):
        name = env_id(arm, depth, view)
        return self._cached_agent(
            f"bc-{view}-{arm}-K{depth}-n{n}-s{seed}-{_config_tag(config)}",
            lambda: train_bc(name, self.demos(name, n, seed), seed=seed, config=config),
        )

    def transferred(self, view: str, source: str, target: str, depth: int, n: int, seed: int, config: AgentConfig):
        name = env_id(target, depth, view)
        return self._cached_agent(
            f"xfer-{view}-{source}-to-{target}-K{depth}-n{n}-s{seed}-{_config_tag(config)}",
            lambda: transfer(self.bc_agent(view, source, depth, n, seed, config), name, self.demos(name, n, seed), seed=seed),
        )

    def tuned_gru_config(self, arm: str, n: int, grid: dict) -> dict:
        """Per-arm tuning at K=1 on seed 0's demos, selected on a validation seed; cached as JSON."""
        path = self.store.cache / "tuning" / f"gru-{arm}-n{n}-{_config_tag(grid)}.json"
        with self.store.lock(path.stem):
            if not path.is_file():
                name = env_id(arm, 1, "NoHint")
                _, chosen = tune_recurrent_bc(
                    name, self.demos(name, n, 0), val_seed=VAL_SEED_BASE, seed=0,
                    hidden_sizes=grid["hidden_sizes"], lrs=grid["lrs"], epochs=grid["epochs"],
                )
                write_json_atomic(path, chosen.__dict__)
        return json.loads(path.read_text())

    # ------------------------------------------------------------ cells
    def agent_for(self, cell: Cell, config: AgentConfig):
        """``(agent, env id it is evaluated in)`` for ``cell``."""
        arm, depth, seed, n = cell.arm, cell.depth, cell.seed, cell.budget
        if cell.agent in ("deliberative", *CODING_VIEWS):
            view = CODING_VIEWS.get(cell.agent, "AgentPointer")
            if cell.source is None:
                skill = self.bc_agent(view, arm, SKILL_DEPTH, n, seed, config)
            else:
                skill = self.transferred(view, cell.source, arm, SKILL_DEPTH, n, seed, config)
            agent = DeliberativeAgent(skill)
            return agent, agent.env_id(depth)
        if cell.agent in FLAT_VIEWS:
            view = FLAT_VIEWS[cell.agent]
            if cell.source is None:
                return self.bc_agent(view, arm, depth, n, seed, config), env_id(arm, depth, view)
            return self.transferred(view, cell.source, arm, depth, n, seed, config), env_id(arm, depth, view)
        name = env_id(arm, depth, "NoHint")
        if cell.agent == "gru_matched":
            return self._cached_agent(
                f"gru-matched-{arm}-K{depth}-n{n}-s{seed}-{_config_tag(config)}",
                lambda: train_recurrent_bc(
                    name, self.demos(name, n, seed), cell="gru", hidden_size=config.trunk_sizes[0],
                    lr=config.learning_rate, epochs=config.n_epochs, seed=seed,
                ),
            ), name
        if cell.agent == "gru_tuned":
            chosen = self.tuned_gru_config(arm, n, dict(cell.tuning))
            return self._cached_agent(
                f"gru-tuned-{arm}-K{depth}-n{n}-s{seed}-h{chosen['hidden_size']}-lr{chosen['lr']}-e{chosen['epochs']}",
                lambda: train_recurrent_bc(
                    name, self.demos(name, n, seed), cell="gru", hidden_size=chosen["hidden_size"],
                    lr=chosen["lr"], epochs=chosen["epochs"], seed=seed,
                ),
            ), name
        raise ValueError(f"unknown agent {cell.agent!r}")

    def run(self, cell: Cell) -> dict:
        """Compute ``cell`` (training what is not cached) and store its result."""
        th.set_num_threads(1)  # results must not depend on how many workers share the machine
        start = time.perf_counter()
        config = AgentConfig.from_dict(dict(cell.config))
        agent, eval_id = self.agent_for(cell, config)
        result = evaluate(agent, eval_id, n_episodes=cell.n_episodes, seed=EVAL_SEED_BASE + cell.seed)
        record = {
            "success": result.success_rate,
            "n_episodes": result.n_episodes,
            "episodes": result.to_dict(),
            "seconds": time.perf_counter() - start,
        }
        if cell.agent == "gru_tuned":  # the report lists what each arm's tuning chose
            record["tuned_config"] = self.tuned_gru_config(cell.arm, cell.budget, dict(cell.tuning))
        self.store.write(cell, record)
        return record


def _config_tag(config: AgentConfig | dict) -> str:
    data = config if isinstance(config, dict) else config.to_dict()
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:8]
