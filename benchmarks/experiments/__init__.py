"""The experiment registry: one record per paper experiment, in the paper's (report) order.

Adding an experiment means adding one module with one :class:`Experiment` record
and listing it here; the runner, the report and ``--experiments`` loop over
:data:`EXPERIMENTS`.
"""

from __future__ import annotations

from benchmarks.cells import Cell
from benchmarks.experiments.base import BCTraining, Built, Experiment, TrainingGroup
from benchmarks.experiments.budget import BUDGET
from benchmarks.experiments.ceiling import CEILING
from benchmarks.experiments.coding import CODING
from benchmarks.experiments.composition import COMPOSITION
from benchmarks.experiments.cross import CROSS
from benchmarks.experiments.depth import DEPTH
from benchmarks.experiments.diagnosis import DIAGNOSIS
from benchmarks.experiments.feasibility import FEASIBILITY
from benchmarks.experiments.grounding import GROUNDING
from benchmarks.experiments.pointer import POINTER
from benchmarks.experiments.recurrent import RECURRENT
from benchmarks.experiments.rl import RL
from benchmarks.experiments.rl_gap import RL_GAP
from benchmarks.experiments.rl_targets import RL_TARGETS
from benchmarks.experiments.within import WITHIN
from benchmarks.experiments.zeroshot import ZEROSHOT
from benchmarks.profiles import Profile
from seqreach_gym.arms import get_arm
from seqreach_gym.errors import SeqReachError

EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        WITHIN,
        CROSS,
        RECURRENT,
        BUDGET,
        CODING,
        POINTER,
        ZEROSHOT,
        COMPOSITION,
        DIAGNOSIS,
        GROUNDING,
        FEASIBILITY,
        RL,
        RL_TARGETS,
        RL_GAP,
        DEPTH,
        CEILING,
    )
}


class UnknownExperimentError(SeqReachError, KeyError):
    def __str__(self) -> str:
        return self.args[0]


def get_experiment(name: str) -> Experiment:
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise UnknownExperimentError(f"unknown experiment {name!r}; choose from {', '.join(EXPERIMENTS)}") from None


def twin_of(cell):
    """The cell of another experiment that computes the same thing as ``cell`` (its record is reused), or None."""
    twin = get_experiment(cell.experiment).twin
    return twin(cell) if twin is not None else None


def _trainings(cell: Cell) -> list[BCTraining]:
    trainings = getattr(get_experiment(cell.experiment).builders.get(cell.agent), "trainings", None)
    return trainings(cell) if trainings is not None else []


def training_groups(cells: list[Cell], size: int, minimum: int = 2) -> list[TrainingGroup]:
    """The BC trainings ``cells``' agents rest on, grouped where they can share a stack (one view, depth, config,
    regime and joint count) and at least ``minimum`` do, in stacks of at most ``size`` and sizes as even as can be
    (so that two workers get work of a size), in the order the cells first need them. The rest are left to their
    cells, which train them alone."""
    shapes: dict[tuple, dict[BCTraining, None]] = {}
    for cell in cells:
        for training in _trainings(cell):
            key = training.key
            shape = (key.view, key.depth, training.config, training.regime, get_arm(key.arm).n_joints)
            shapes.setdefault(shape, {})[training] = None
    groups = []
    for trainings in shapes.values():
        if len(trainings) < minimum:
            continue
        ordered = list(trainings)
        chunks = -(-len(ordered) // size)
        groups += [TrainingGroup(tuple(ordered[i::chunks])) for i in range(chunks)]
    return groups


def grouped_work(cells: list[Cell], size: int, minimum: int = 2) -> list:
    """What a run submits: the :func:`training_groups` first, then the cells whose trainings no group holds (they
    need nothing being trained), then the others in the order their groups run (a worker that finds its
    cell's model still in training waits for it)."""
    groups = training_groups(cells, size, minimum)
    where = {training: i for i, group in enumerate(groups) for training in group.trainings}

    def after(cell: Cell) -> int:
        return max((where.get(t, -1) for t in _trainings(cell)), default=-1)

    return [*groups, *sorted(cells, key=after)]  # sorted() is stable: the run order holds within each group


def run_order() -> list[Experiment]:
    return sorted(EXPERIMENTS.values(), key=lambda e: e.run_order)


def make_cells(profile: Profile) -> list[Cell]:
    """Every cell of ``profile``, once each, in the order :func:`schedule_key` gives.

    Two experiments may name the same cell (``depth`` and ``within`` both hold
    the within cells at K = 6 when ``--depths`` includes 6); it runs once.
    """
    cells = {cell.key: cell for name in profile.experiments for cell in _chosen_agents(get_experiment(name), profile)}
    return sorted(cells.values(), key=schedule_key(profile))


def _chosen_agents(experiment: Experiment, profile: Profile):
    """The experiment's cells, kept to ``profile.agents`` when it names any of the experiment's agents."""
    keep = [a for a in experiment.agents if a in profile.agents]
    return (c for c in experiment.cells(profile) if not keep or c.agent in keep)


def schedule_key(profile: Profile):
    """Run order: experiments by their ``run_order`` (the quick evaluation-only and analysis records first, then
    within, the gate's cross and coding, the sweeps, the RL records, and the costly recurrent tuning last); within
    one, agents by where each first appears in that order; then seed, depth and budget; arms innermost.

    Neighbouring cells then belong to different arms, so two workers rarely
    wait on the same shared artifact (a skill serving every depth, or one
    arm's GRU tuning) while a core idles. Order never changes a result.
    """
    experiments = {e.name: i for i, e in enumerate(run_order())}
    agents = {}
    for experiment in run_order():
        for agent in experiment.agents:
            agents.setdefault(agent, len(agents))
    arms = {a: i for i, a in enumerate(profile.arms)}  # experiments on other bodies (unseen arms, the G1) come after
    return lambda c: (
        experiments[c.experiment],
        agents[c.agent],
        c.seed,
        c.depth,
        c.budget,
        arms.get(c.arm, len(arms)),
        c.arm,
    )


__all__ = ["EXPERIMENTS", "Built", "Experiment", "get_experiment", "make_cells", "run_order", "schedule_key", "twin_of"]
