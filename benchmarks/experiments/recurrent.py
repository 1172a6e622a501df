"""Recurrent reactive controls (paper §4.3): Table 2, a matched-budget GRU and a per-arm tuned GRU."""

from __future__ import annotations

import dataclasses

from benchmarks.cells import config_tag, record_problem
from benchmarks.experiments.base import VAL_SEED_BASE, Built, Experiment, make_cell
from benchmarks.narrative import (
    DIFFERENT,
    EQUIVALENT,
    UNRESOLVED,
    Finding,
    depths_text,
    equivalence,
    est,
    excludes_zero,
    mean,
    series,
)
from benchmarks.results import Results, beside_paper, diff, estimate, fmt, markdown_table, paper_value
from benchmarks.stats import CONTROL_MARGIN
from policies.config import AgentConfig
from seqreach_gym.keys import TaskKey

TUNING_DEPTH = 1  # the paper tunes each arm's GRU at depth 1, then trains the chosen config at every depth

PAPER = {
    "gru_matched": (0.467, 0.003, 0.000, 0.000),
    "gru_tuned": (0.606, 0.006, 0.000, 0.000),
    "deliberative": (0.631, 0.592, 0.569, 0.558),
    "delib-tuned": ("+0.025 [-0.01, +0.06]", "+0.586 [+0.36, +0.80]", "+0.569 [+0.31, +0.82]", "+0.558 [+0.28, +0.83]"),
}


def matched(runner, cell, config: AgentConfig) -> Built:
    """The GRU under the shared budget: hidden = the trunk width, the shared lr and epochs."""
    from policies import train_recurrent_bc  # lazy: loads torch

    key = TaskKey(cell.arm, cell.depth, "NoHint")
    agent = runner.cached_training(
        f"gru-matched-{cell.regime}-{cell.arm}-K{cell.depth}-n{cell.budget}-s{cell.seed}-{runner.tag(config)}",
        lambda resume: train_recurrent_bc(
            key,
            runner.demos(key, cell.budget, cell.seed, cell.regime),
            cell="gru",
            hidden_size=config.trunk_sizes[0],
            lr=config.learning_rate,
            epochs=config.n_epochs,
            seed=cell.seed,
            resume=resume,
        ),
    )
    return Built(agent, key)


def _tuned_name(regime: str, arm: str, depth: int, n: int, seed: int, chosen: dict) -> str:
    return (
        f"gru-tuned-{regime}-{arm}-K{depth}-n{n}-s{seed}-h{chosen['hidden_size']}-lr{chosen['lr']}-e{chosen['epochs']}"
    )


def _tuning_name(regime: str, arm: str, n: int, grid: dict) -> str:
    return f"tuning/gru-{regime}-{arm}-n{n}-{config_tag(grid)}"


def restore_tunings(runner, cells, records: dict[str, dict]) -> int:
    """Write back each arm's tuning from the ``tuned_config`` its finished tuned cells record, where absent.

    A fresh checkout restores the committed cells but has no cache, so the
    cells still to run would search the grid again (about 12 CPU-min an arm)
    to choose what the committed records already say the search chose: the
    search is deterministic, so this is the same choice. An arm whose records
    disagree, or hold no valid choice, is not restored: its tuning runs.
    """

    from policies.recurrent import TunedRecurrentConfig  # lazy: loads torch

    store = runner.store
    chosen: dict[str, list] = {}
    for cell in cells:
        record = records.get(cell.key)
        if cell.agent != "gru_tuned" or record is None or record_problem(record, store.path(cell)) is not None:
            continue
        try:
            config = dataclasses.asdict(TunedRecurrentConfig(**record.get("tuned_config")))
        except TypeError:
            config = None
        if config is not None and not _valid_choice(config):
            config = None
        chosen.setdefault(_tuning_name(cell.regime, cell.arm, cell.budget, dict(cell.tuning)), []).append(config)
    restored = 0
    for name, configs in chosen.items():
        if None in configs or any(c != configs[0] for c in configs) or (store.cache / f"{name}.json").is_file():
            continue
        runner.cached_json(name, lambda config=configs[0]: config)
        restored += 1
    return restored


def _valid_choice(config: dict) -> bool:
    def positive(value, kinds) -> bool:
        return isinstance(value, kinds) and not isinstance(value, bool) and value > 0

    return (
        positive(config["hidden_size"], int)
        and positive(config["epochs"], int)
        and positive(config["lr"], (int, float))
        and isinstance(config["val_success"], (int, float))
        and 0 <= config["val_success"] <= 1
    )


def tuned_config(runner, arm: str, n: int, grid: dict, regime: str) -> dict:
    """Per-arm tuning at K = 1 on seed 0's demos, selected on a validation seed; cached as JSON.

    The selected checkpoint is exactly what the K = 1 seed-0 tuned cell would
    retrain (same demos, seed and epoch count), so it is cached as that cell's
    model instead of being trained twice.
    """
    key = TaskKey(arm, TUNING_DEPTH, "NoHint")
    name = _tuning_name(regime, arm, n, grid)

    def tune() -> dict:
        from policies import tune_recurrent_bc  # lazy: loads torch

        agent, chosen = tune_recurrent_bc(
            key,
            runner.demos(key, n, 0, regime),
            val_seed=VAL_SEED_BASE,
            seed=0,
            hidden_sizes=grid["hidden_sizes"],
            lrs=grid["lrs"],
            epochs=grid["epochs"],
            n_val_episodes=grid["val_episodes"],
            env_kwargs={"target_sampling": regime},
            resume=runner.resume_path(name, suffix=""),
        )
        runner.cached_agent(_tuned_name(regime, arm, TUNING_DEPTH, n, 0, chosen.__dict__), lambda: agent)
        return chosen.__dict__

    return runner.cached_json(name, tune)


def tuned(runner, cell, config: AgentConfig) -> Built:
    """The GRU with its arm's tuned config, trained at the cell's depth."""
    from policies import train_recurrent_bc  # lazy: loads torch

    chosen = tuned_config(runner, cell.arm, cell.budget, dict(cell.tuning), cell.regime)
    key = TaskKey(cell.arm, cell.depth, "NoHint")
    agent = runner.cached_training(
        _tuned_name(cell.regime, cell.arm, cell.depth, cell.budget, cell.seed, chosen),
        lambda resume: train_recurrent_bc(
            key,
            runner.demos(key, cell.budget, cell.seed, cell.regime),
            cell="gru",
            hidden_size=chosen["hidden_size"],
            lr=chosen["lr"],
            epochs=chosen["epochs"],
            seed=cell.seed,
            resume=resume,
        ),
    )
    return Built(agent, key, {"tuned_config": chosen})  # the report lists what each arm's tuning chose


AGENTS = {"gru_matched": matched, "gru_tuned": tuned}


def cells(profile):
    for seed in profile.seeds:
        for arm in profile.arms:
            for agent in AGENTS:
                if agent == "gru_tuned" and seed not in profile.tuned_seeds:
                    continue
                tuning = profile.tuned_grid if agent == "gru_tuned" else ()
                for depth in profile.depths:
                    yield make_cell(profile, "recurrent", agent, arm, depth, seed, profile.n_demos, tuning=tuning)


def table2(results: Results) -> tuple[str, dict]:
    header = (
        "K",
        "GRU (matched)",
        "paper",
        "GRU (tuned)",
        "paper",
        "Delib. (within)",
        "paper",
        "Δ delib−tuned",
        "paper",
    )
    rows, aggregates = [], {}
    for k in results.depths("recurrent"):
        est_matched = estimate(results.units("recurrent", "gru_matched", k).values())
        est_tuned = estimate(results.units("recurrent", "gru_tuned", k).values())
        delib = estimate(results.units("within", "deliberative", k).values())
        # seed by seed: the tuned GRU runs at --tuned-seeds only, and the deliberative mean over more seeds would
        # mix training-seed variance into the gap
        d = diff(*results.paired_by_seed(("within", "deliberative", k), ("recurrent", "gru_tuned", k)))
        ours = (fmt(est_matched), fmt(est_tuned), fmt(delib), fmt(d, True))
        theirs = (paper_value(PAPER[c], k - 1) for c in ("gru_matched", "gru_tuned", "deliberative", "delib-tuned"))
        rows.append((k, *beside_paper(ours, theirs)))
        aggregates[f"K{k}"] = {
            "gru_matched": est_matched and est_matched.to_dict(),
            "gru_tuned": est_tuned and est_tuned.to_dict(),
            "delib-tuned": d and d.to_dict(),
        }
    lines = [
        markdown_table(header, rows),
        "",
        f"GRU (matched): {results.coverage('recurrent', 'gru_matched')}; "
        f"GRU (tuned): {results.coverage('recurrent', 'gru_tuned')}. Δ delib−tuned is paired seed by seed: each "
        "arm's mean over the seeds both rows have, then paired over arms (the Delib. column is every seed's mean).",
    ]
    chosen = {r["cell"]["arm"]: r["tuned_config"] for r in results.records if "tuned_config" in r}
    if chosen:
        rows = [
            (arm, c["hidden_size"], f"{c['lr']:g}", c["epochs"], f"{c['val_success']:.2f}")
            for arm, c in sorted(chosen.items())
        ]
        lines += ["", markdown_table(("arm", "tuned hidden", "lr", "epochs", "validation success (K=1)"), rows)]
    return "\n".join(lines), aggregates


def findings(results: Results, agg: dict) -> Finding | None:
    """Table 2's section of ``REPORT.md``."""
    depths = [k for k in results.depths("recurrent") if k <= len(PAPER["gru_tuned"]) and agg.get(f"K{k}")]
    if not depths:
        return None
    at = lambda row, k: mean(agg[f"K{k}"].get(row))  # noqa: E731
    paper = lambda row: series([PAPER[row][k - 1] for k in depths])  # noqa: E731
    claim = (
        f"A recurrent reactive agent does not recover progress tracking from demos: a GRU on the reactive view, at "
        f"the shared budget ({paper('gru_matched')} at {depths_text(depths)}) or tuned per arm "
        f"({paper('gru_tuned')}), matches the deliberative agent at K = 1 only (Δ {PAPER['delib-tuned'][0]})."
    )
    matched = series([at("gru_matched", k) for k in depths])
    if not all(agg[f"K{k}"].get("gru_tuned") for k in depths):  # the matched row alone: say what is missing
        if not all(agg[f"K{k}"].get("gru_matched") for k in depths):
            return None
        deep = [at("gru_matched", k) for k in depths if k >= 2]
        return Finding(
            claim,
            f"GRU matched {matched} ({results.coverage('recurrent', 'gru_matched')}); GRU tuned: "
            f"{results.coverage('recurrent', 'gru_tuned')} of this run's grid yet.",
            (f"The matched GRU scores at most {max(deep):.3f} from K = 2 on. " if deep else "")
            + "The tuned comparison waits for the tuned GRU's cells.",
        )
    ours = (
        f"GRU matched {matched}, tuned "
        f"{series([at('gru_tuned', k) for k in depths])} ({results.coverage('recurrent', 'gru_tuned')}); "
        f"deliberative − tuned, paired seed by seed: {est(agg[f'K{depths[0]}']['delib-tuned'], True)} at "
        f"K = {depths[0]}."
    )
    deep = [k for k in depths if k >= 2]
    worst = max((at("gru_tuned", k) for k in deep), default=None)
    reading = (
        f"The recurrent collapse reproduces: the tuned GRU scores at most {worst:.3f} from K = 2 on."
        if worst is not None and worst < 0.1
        else f"The tuned GRU holds up to {worst:.3f} from K = 2 on."
        if worst is not None
        else ""
    ) + {
        EQUIVALENT: f" At K = {depths[0]} it is at parity with the deliberative agent (the paired gap's CI lies inside "
        f"the protocol's ±{CONTROL_MARGIN} margin).",
        DIFFERENT: f" At K = {depths[0]} it does not reach parity with the deliberative agent (the paired gap's CI "
        "excludes 0).",
        UNRESOLVED: f" At K = {depths[0]} parity with the deliberative agent is unresolved: the paired gap's CI "
        f"includes 0 but reaches past the protocol's ±{CONTROL_MARGIN} margin.",
    }[equivalence(agg[f"K{depths[0]}"]["delib-tuned"], CONTROL_MARGIN)]
    notes = []
    first = depths[0]
    matched_vs_tuned = diff(
        *results.paired_by_seed(("recurrent", "gru_matched", first), ("recurrent", "gru_tuned", first))
    )
    if matched_vs_tuned is not None:
        gap = matched_vs_tuned.to_dict()
        notes.append(
            f"On the tuned GRU's own seeds, matched − tuned at K = {first} is {est(gap, True)}: "
            + (
                ("tuning helped." if gap["mean"] < 0 else "tuning did worse than the shared budget.")
                if excludes_zero(gap)
                else "its CI includes 0, so this run does not resolve whether tuning helped."
            )
        )
    chosen = [r["tuned_config"] for r in results.records if "tuned_config" in r]
    if chosen:
        notes.append(
            f"The tuning chose hidden {', '.join(sorted({str(c['hidden_size']) for c in chosen}, key=int))}, lr "
            f"{', '.join(sorted({format(c['lr'], 'g') for c in chosen}))}, {min(c['epochs'] for c in chosen)}–"
            f"{max(c['epochs'] for c in chosen)} epochs, with validation success "
            f"{min(c['val_success'] for c in chosen):.2f}–{max(c['val_success'] for c in chosen):.2f} at K = "
            f"{TUNING_DEPTH} (per arm: `tables.md`)."
        )
    return Finding(claim, ours, reading.strip(), tuple(notes))


RECURRENT = Experiment(
    name="recurrent",
    title="Table 2: recurrent reactive controls",
    builders=AGENTS,
    cells=cells,
    table=table2,
    paper=PAPER,
    run_order=14,  # last: the costly tuning
    findings=findings,
)
