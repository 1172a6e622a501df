"""The experiment record, and the agent builders several experiments share.

An :class:`Experiment` is everything the benchmark knows about one paper
experiment: which cells it needs, how each of its agents is built for a cell,
its table, its figures, its gate rows and the paper's values. The runner, the
report and the CLI are loops over the registry of these records
(:data:`benchmarks.experiments.EXPERIMENTS`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from benchmarks.cells import Cell
from benchmarks.narrative import Finding
from benchmarks.profiles import Profile
from benchmarks.results import Results
from policies.config import AgentConfig
from seqreach_gym.arms import SOURCE_ARMS
from seqreach_gym.keys import TaskKey

if TYPE_CHECKING:
    from benchmarks.runner import CellRunner

EVAL_SEED_BASE = 1_000_000  # held-out evaluation episodes; demos use the training seed itself
VAL_SEED_BASE = 2_000_000  # recurrent checkpoint selection; never the evaluation seed
# The rollout depth of the experiments whose one skill serves every depth (budget, zeroshot, composition: the
# paper's accounting); within and cross train each cell's skill on its own depth-K rollouts (see deliberative).
SKILL_DEPTH = 4
# Cross-morphology pairing of the six source arms: each transfers to the next one in the table.
CROSS_PAIRS: dict[str, str] = {t: s for s, t in zip(SOURCE_ARMS, SOURCE_ARMS[1:] + SOURCE_ARMS[:1], strict=True)}


def cross_source(arm: str, arms: tuple[str, ...]) -> str:
    """The arm whose trunk ``arm`` receives: the one before it among the run's arms, in the table's order
    and cyclically, so every source is an arm the run trains anyway (over all six arms this is
    :data:`CROSS_PAIRS`); a run of one arm takes its pair from :data:`CROSS_PAIRS`."""
    ordered = [a for a in SOURCE_ARMS if a in arms] + [a for a in arms if a not in SOURCE_ARMS]
    if len(ordered) >= 2 and arm in ordered:
        return ordered[ordered.index(arm) - 1]
    return CROSS_PAIRS.get(arm, arms[0])


@dataclass(frozen=True)
class Built:
    """An agent built for a cell, the key it is evaluated in, and what else the cell records.

    ``env_kwargs`` go to every evaluation env (beside the cell's regime).
    """

    agent: Any
    key: TaskKey
    extra: dict = field(default_factory=dict)
    env_kwargs: dict = field(default_factory=dict)


Builder = Callable[["CellRunner", Cell, AgentConfig], Built]


@dataclass(frozen=True)
class Experiment:
    """One paper experiment, declared once.

    Attributes:
        name: The ``--experiments`` name and the cells' ``experiment`` field.
        title: Its section heading in ``tables.md``.
        builders: Agent name (a cell's ``agent``) to how that agent is built for a cell;
            the order is the table's (the schedule orders agents by where each name first appears over the
            experiments in run order, :func:`benchmarks.experiments.schedule_key`).
        cells: Every cell a profile needs of this experiment.
        table: ``(markdown, aggregates)`` from the results.
        note: Text printed under the heading.
        figures: File name to a function drawing it (None: nothing to draw in this run).
        gate: The gate rows this experiment certifies.
        paper: The paper's values its table and figures show beside ours.
        run_order: Lower runs earlier (the quick evaluation-only and analysis records first, the costly recurrent
            tuning last).
        compute: For an analysis rather than an agent evaluation (diagnosis, grounding,
            feasibility): computes a cell's whole record (with ``success``: its
            headline score, and what it rests on under names of its own).
        budget_unit: What a cell's ``budget`` counts, for the report's budget line
            (None: a sweep its own table lists).
        readings: Pre-registered readings of diagnostic rows (not gate rows): sentences for ``gate.md`` (which
            labels each with the experiment's name),
            each with its prediction, fixed in code before the row's cells ran, and whether it held.
        findings: Its section of ``REPORT.md`` (the paper's claim, ours, the reading) from the results and the
            aggregates its table returned (None: nothing to report from this run).
        twin: For a cell, the cell of another experiment that is computed exactly as
            this one is (the same builder on the same task, seed, budget, config and
            evaluation), or None; a finished twin's record is reused, not recomputed.
    """

    name: str
    title: str
    builders: Mapping[str, Builder]
    cells: Callable[[Profile], Iterator[Cell]]
    table: Callable[[Results], tuple[str, dict]]
    note: str = ""
    figures: Mapping[str, Callable[[Results], Any]] = field(default_factory=dict)
    gate: Callable[[Results], list] | None = None
    paper: Mapping[str, Any] = field(default_factory=dict)
    run_order: int = 0
    compute: Callable[[CellRunner, Cell, AgentConfig], dict] | None = None
    budget_unit: str | None = "expert rollouts per agent"
    twin: Callable[[Cell], Cell | None] | None = None
    readings: Callable[[Results], list[str]] | None = None
    findings: Callable[[Results, dict], Finding | None] | None = None

    @property
    def agents(self) -> tuple[str, ...]:
        return tuple(self.builders)


def make_cell(
    profile: Profile,
    experiment: str,
    agent: str,
    arm: str,
    depth: int,
    seed: int,
    budget: int,
    source: str | None = None,
    tuning: tuple = (),
) -> Cell:
    """A cell of ``profile`` (its episodes and shared config are part of the cell's key)."""
    return Cell(
        experiment, agent, arm, depth, seed, budget, profile.n_episodes, source, profile.config, tuning, profile.regime
    )


@dataclass(frozen=True)
class BCTraining:
    """One BC training a cell's agent rests on (:meth:`benchmarks.runner.CellRunner.bc_agent`'s arguments): what the
    runner can train together with others of its shape before the cells that need them run."""

    key: TaskKey
    n: int
    seed: int
    config: AgentConfig
    regime: str


@dataclass(frozen=True)
class TrainingGroup:
    """BC trainings of one shape that a worker runs as one stack before the cells that need them: a unit of work
    the executors schedule as they do a cell (:meth:`benchmarks.runner.CellRunner.train_group`)."""

    trainings: tuple[BCTraining, ...]


def bc_trainings(cell: Cell, key: TaskKey) -> list[BCTraining]:
    """The BC training behind a cell's agent on ``key``: the arm's own, or for a transferred agent its source's (the
    transfer itself trains after it, in the cell)."""
    arm = cell.arm if cell.source is None else cell.source
    return [BCTraining(key.with_arm(arm), cell.budget, cell.seed, cell.config, cell.regime)]


def deliberative(view: str, skill_depth: int | None = None, pointer: str = "agent") -> Builder:
    """The plan plus one skill on ``view`` (transferred from the cell's source if it has one).

    The skill trains on the reach segments of the cell's own depth-K rollouts
    (``skill_depth`` None: the same demonstrations as the flat agents of that
    cell), or of depth-``skill_depth`` rollouts (4: one skill serving every
    depth, the paper's accounting). ``pointer="env"`` evaluates the same skill
    with the env's active subgoal instead of the plan's.
    """

    def build(runner: CellRunner, cell: Cell, config: AgentConfig) -> Built:
        from policies import DeliberativeAgent  # lazy: loads torch

        key = TaskKey(cell.arm, skill_depth or cell.depth, view)
        agent = DeliberativeAgent(runner.trained_for(cell, key, config))
        return Built(agent, agent.key_for(cell.depth), env_kwargs={} if pointer == "agent" else {"pointer": pointer})

    build.view = view  # what the agent sees, for the leaderboard
    build.trainings = lambda cell: bc_trainings(cell, TaskKey(cell.arm, skill_depth or cell.depth, view))
    return build


def flat(view: str) -> Builder:
    """A flat agent on ``view`` at the cell's depth (transferred from the cell's source if it has one)."""

    def build(runner: CellRunner, cell: Cell, config: AgentConfig) -> Built:
        key = TaskKey(cell.arm, cell.depth, view)
        return Built(runner.trained_for(cell, key, config), key)

    build.view = view
    build.trainings = lambda cell: bc_trainings(cell, TaskKey(cell.arm, cell.depth, view))
    return build


def expert(runner: CellRunner, cell: Cell, config: AgentConfig) -> Built:
    """The DLS expert itself on the cell's task: what the demonstrations can possibly be."""
    from policies import DLSExpert  # lazy: loads torch

    return Built(DLSExpert, TaskKey(cell.arm, cell.depth))


def agent_sweep(profile: Profile, experiment: str, agents: tuple[str, ...], *, transfer: bool) -> Iterator[Cell]:
    """Every agent on every arm, depth and seed (the within, cross and coding layout)."""
    for seed in profile.seeds:
        for arm in profile.arms:
            source = cross_source(arm, profile.arms) if transfer else None
            for agent in agents:
                for depth in profile.depths:
                    yield make_cell(profile, experiment, agent, arm, depth, seed, profile.n_demos, source)
