"""The benchmark end to end on a tiny run: every experiment, every output, resume, report-only."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from benchmarks.cells import CellStore
from benchmarks.experiments import EXPERIMENTS, make_cells
from benchmarks.profiles import PROFILES

ROOT = Path(__file__).resolve().parents[1]
TINY = [
    "--experiments",
    "within,cross,recurrent,budget,coding,pointer",
    "--arms",
    "panda,ur10e",
    "--depths",
    "1,2",
    "--seeds",
    "0",
    "--episodes",
    "3",
    "--demos",
    "3",
    "--budgets",
    "3,5",
    "--epochs",
    "2",
    "--min-steps",
    "0",
    "--tune-grid",
    "16:0.001:2:3",
    "--workers",
    "2",
]
OUTPUTS = ("summary.json", "tables.md", "gate.md", "fig1a.png", "fig1b.png", "fig2.png")


def _run(out: Path, *extra: str, timeout: int = 600) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), *TINY, "--out", str(out), *extra],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    result = _run(out)
    assert result.returncode == 0, result.stderr[-3000:]
    return out


def test_tiny_run_produces_every_output(tiny_run):
    for name in OUTPUTS:
        assert (tiny_run / name).is_file() and (tiny_run / name).stat().st_size > 0, name
    summary = json.loads((tiny_run / "summary.json").read_text())
    experiments = {r["cell"]["experiment"] for r in summary["cells"]}
    assert experiments == set(TINY[TINY.index("--experiments") + 1].split(","))
    for record in summary["cells"]:
        assert set(record["cell"]) >= {"experiment", "agent", "arm", "depth", "seed", "budget", "regime", "protocol"}
        assert 0.0 <= record["success"] <= 1.0 and record["n_episodes"] == 3
        if not record["cell"]["agent"].startswith("expert"):
            assert set(record["train"]) == {"n_trajectories", "n_samples", "n_epochs", "n_gradient_steps"}
    assert len(summary["gate"]) == 2 and all("passed" in row for row in summary["gate"])
    tables = (tiny_run / "tables.md").read_text()
    for title in ("Table 1 (upper)", "Table 1 (lower)", "Table 2", "Table 3", "Table 4"):
        assert title in tables
    assert "0.631" in tables, "the paper's values sit beside ours"
    assert "GRU (tuned): 2 arms x seeds [0] (4 cells)" in tables
    assert "| panda | 16 | 0.001 | 2 |" in tables, "each arm's tuned configuration is listed"
    assert "V2: 2 arms x seeds [0] (4 cells)" in tables and "oracle: 2 arms x seeds [0] (4 cells)" in tables
    assert tables.count("What the views add at K = 1") == 2, "within and cross each pair their K = 1 views"
    assert "| K | expert reading V1 | V2 | V3 | skill on V1 | V2 | V3 |" in tables
    assert "expert_V3: 2 arms x seeds [0] (4 cells)" in tables


def test_tables_rebuild_from_summary_alone(tiny_run, tmp_path):
    """summary.json holds every cell the tables read: the committed results rebuild without the cell cache."""
    from benchmarks.report import build_report, records_from_summary

    build_report(records_from_summary(tiny_run / "summary.json"), tmp_path)
    assert (tmp_path / "tables.md").read_text() == (tiny_run / "tables.md").read_text()
    assert (tmp_path / "gate.md").read_text() == (tiny_run / "gate.md").read_text()
    assert (tmp_path / "REPORT.md").read_bytes() == (tiny_run / "REPORT.md").read_bytes()


def test_skill_and_flat_cells_record_identical_supervision_at_depth_1(tiny_run):
    """At K = 1 the deliberative skill trains on exactly the flat agents' transitions and steps."""
    summary = json.loads((tiny_run / "summary.json").read_text())
    at_k1 = {}
    for r in summary["cells"]:
        c = r["cell"]
        if c["experiment"] == "within" and c["depth"] == 1 and c["agent"] in ("deliberative", "oracle", "reactive"):
            at_k1.setdefault((c["arm"], c["seed"]), {})[c["agent"]] = r["train"]
    assert at_k1
    for arm_seed, by_agent in at_k1.items():
        assert by_agent["deliberative"] == by_agent["oracle"] == by_agent["reactive"], arm_seed


@pytest.mark.slow
def test_report_only_rebuilds_identical_tables(tiny_run):
    before = {name: (tiny_run / name).read_bytes() for name in ("tables.md", "gate.md", "summary.json")}
    result = _run(tiny_run, "--report-only")
    assert result.returncode == 0, result.stderr[-2000:]
    for name, content in before.items():
        assert (tiny_run / name).read_bytes() == content, name


@pytest.mark.slow
def test_killed_run_resumes_without_recomputing(tiny_run, tmp_path):
    store = CellStore(tiny_run)
    records = sorted(store.cells.glob("*.json"))
    # a resumed run over an out folder with every cell done computes nothing
    stamps = {p: p.stat().st_mtime_ns for p in records}
    result = _run(tiny_run, "--workers", "1")
    assert result.returncode == 0, result.stderr[-2000:]
    assert {p: p.stat().st_mtime_ns for p in records} == stamps
    # remove two cells ("killed" before they finished): exactly those are recomputed, with the same result
    lost = records[:2]
    saved = {p: json.loads(p.read_text())["success"] for p in lost}
    for p in lost:
        p.unlink()
    result = _run(tiny_run, "--workers", "1")
    assert result.returncode == 0, result.stderr[-2000:]
    assert {p: p.stat().st_mtime_ns for p in records if p not in lost} == {
        p: s for p, s in stamps.items() if p not in lost
    }
    assert {p: json.loads(p.read_text())["success"] for p in lost} == saved


def test_cell_keys_are_unique_and_stable():
    cells = make_cells(PROFILES["paper"])
    keys = [c.key for c in cells]
    assert len(set(keys)) == len(keys)
    assert keys == [c.key for c in make_cells(PROFILES["paper"])]
    # the depth record's cells are within cells; the rl record left the paper profile (issue 50)
    assert {c.experiment for c in cells} == set(EXPERIMENTS) - {"depth", "rl"}


def test_neighbouring_cells_use_different_arms():
    """Two workers should not both wait on one arm's shared skill or GRU tuning."""
    cells = make_cells(PROFILES["paper"])
    same_arm = sum(a.arm == b.arm for a, b in zip(cells[:-1], cells[1:], strict=True))
    assert same_arm < len(cells) // 20
    tuned = [c for c in cells if c.agent == "gru_tuned"]
    assert cells[-len(tuned) :] == tuned, "the costly tuned GRU runs last"


def test_tuned_gru_trains_on_its_own_seeds():
    import dataclasses

    paper = PROFILES["paper"]
    # issue 32 item 3: the tuned GRU trains at every seed, so Table 2 pairs it with the deliberative agent
    assert {c.seed for c in make_cells(paper) if c.agent == "gru_tuned"} == {0, 1, 2}
    assert {c.seed for c in make_cells(paper) if c.agent == "gru_matched"} == {0, 1, 2}
    narrower = dataclasses.replace(paper, tuned_seeds=(0, 2))
    assert {c.seed for c in make_cells(narrower) if c.agent == "gru_tuned"} == {0, 2}
    # the tuned seeds constrain --seeds only where the tuned GRU runs
    known = tuple(EXPERIMENTS)
    assert dataclasses.replace(paper, seeds=(1, 2)).problems(known)
    assert not dataclasses.replace(paper, seeds=(1, 2), experiments=("within",)).problems(known)


def test_the_tuned_grid_contains_the_matched_configuration():
    """Tuning can never choose worse than the matched GRU on validation: its configuration is a candidate."""
    import inspect

    from policies import tune_recurrent_bc

    paper = PROFILES["paper"]
    grid, config = dict(paper.tuned_grid), paper.config
    select_every = inspect.signature(tune_recurrent_bc).parameters["select_every"].default
    assert config.trunk_sizes[0] in grid["hidden_sizes"]  # the matched GRU's hidden size
    assert config.learning_rate in grid["lrs"]
    # its epoch count is a scored checkpoint: every select_every epochs, and the last
    assert config.n_epochs <= grid["epochs"]
    assert config.n_epochs % select_every == 0 or config.n_epochs == grid["epochs"]
    assert grid["val_episodes"] == paper.n_episodes == 60


def test_the_tune_grid_flag_takes_validation_episodes():
    import dataclasses

    from benchmarks.profiles import _grid

    assert dict(_grid("16:0.001:2")) == {"hidden_sizes": (16,), "lrs": (0.001,), "epochs": 2, "val_episodes": 60}
    assert dict(_grid("16,32:0.001:2:5"))["val_episodes"] == 5
    with pytest.raises(ValueError, match=r"HIDDEN,..:LR,..:EPOCHS\[:VAL_EPISODES\]"):
        _grid("16:0.001")
    bad = dataclasses.replace(PROFILES["paper"], tuned_grid=_grid("16:0.001:2:0"))
    assert any("validation episodes" in p for p in bad.problems(tuple(EXPERIMENTS)))


def test_paper_profile_cell_keys_are_pinned():
    """The cells (and so the cached results) of the paper profile change only on purpose.

    Last changed for protocol 2 (issue 11: per-depth matched skills, the converged budget,
    regimes, the new experiments); the committed results/paper cells carry these keys. Then the
    coding experiment's scripted channel readers added 216 cells, leaving the 1,967 before them
    and their order as they were; then the RL experiments of issue 29 (rl_targets, rl_gap) added
    69, leaving the 2,183 before them and their order as they were. Then issue 32 added the
    NoHintOffsets diagnostic row (144 cells in within and cross) and grounding frame design 2
    (the one grounding cell's key), then the workspace demo sweep (ceiling, 30 cells); every other key and its
    order stayed as it was. Then issue 32 item 3 trained the tuned GRU at all three seeds, with the matched
    configuration in its grid and 60 validation episodes: 72 tuned cells, all with new keys, in place of 24. The
    digests of the earlier steps below leave the tuned cells out; every other key and its order stayed as it was.
    Then issue 50 took the rl record's 24 cells out; the digests below are of the profile with them put back, and
    the profile is that list without them. Then issue 51 gave SAC+HER its 100k grid at K = 1 and a K = 2 row (18
    cells in place of 9) and rl_gap its frame-stacked agent, a third arm and 4x the budget (45 cells in place of
    24); every key outside rl_targets and rl_gap stayed as it was. Then issue 52 ran the ceiling sweep at every
    seed (90 cells in place of 30): its seed-0 cells keep their keys and order.
    """
    import dataclasses
    import hashlib

    def digest(kept):
        return hashlib.sha256("\n".join(c.key for c in kept).encode()).hexdigest()[:16]

    paper = PROFILES["paper"]
    names = list(paper.experiments)
    names.insert(names.index("rl_targets"), "rl")
    cells = make_cells(dataclasses.replace(paper, experiments=tuple(names)))
    assert [c.key for c in make_cells(paper)] == [c.key for c in cells if c.experiment != "rl"]
    assert len(cells) == 2564 and len(make_cells(paper)) == 2540
    assert sum(c.experiment == "ceiling" for c in cells) == 90
    assert digest([c for c in cells if c.experiment == "ceiling" and c.seed == 0]) == "4c30467f1f96ef91"  # as before
    assert sum(c.experiment in ("rl_targets", "rl_gap") for c in cells) == 99
    assert sum(c.agent == "nohint_offsets" for c in cells) == 144
    tuned = [c for c in cells if c.agent == "gru_tuned"]
    assert len(tuned) == 72 and digest(tuned) == "8800e60e6a3b5e7b"
    cells = [c for c in cells if c.agent != "gru_tuned"]
    assert digest(cells) == "981a4edc8ca1124d"
    assert digest([c for c in cells if c.experiment not in ("rl_targets", "rl_gap", "ceiling")]) == "de3273a44bfa11df"
    later = ("rl_targets", "rl_gap", "ceiling")
    cells = [c for c in cells if c.experiment not in later and c.agent != "nohint_offsets"]
    assert digest(cells) == "dcd0ce038b2f803d"
    assert digest([c for c in cells if c.experiment != "grounding"]) == "052882865b5dee6d"  # as before issue 32
    # The ones before the scripted channel readers (grounding left out: design 2 changed its key).
    before = [c for c in cells if not c.agent.startswith("expert_V") and c.experiment != "grounding"]
    assert digest(before) == "65f2646b3bf4fb9a"


def test_every_experiment_is_in_the_paper_profile_and_builds_each_of_its_agents():
    assert set(PROFILES["paper"].experiments) == set(EXPERIMENTS) - {"rl"}  # superseded (issue 50); --experiments rl
    for name, experiment in EXPERIMENTS.items():
        cells = list(experiment.cells(PROFILES["paper"]))
        assert {c.agent for c in cells} == set(experiment.builders), name
        for cell in cells:  # every cell is computed by the record its experiment names
            assert cell.agent in EXPERIMENTS[cell.experiment].builders, (name, cell)


def test_cli_flags_derive_from_the_profile_fields():
    import dataclasses

    from benchmarks.profiles import Profile
    from benchmarks.run import build_parser

    dests = {a.dest for a in build_parser()._actions}
    assert {f.name for f in dataclasses.fields(Profile)} == {
        d.split("_", 1)[1].rsplit("_", 1)[0] for d in dests if d.startswith("profile_")
    }


@pytest.mark.slow
def test_results_do_not_depend_on_the_worker_count(tmp_path):
    """The same tiny run with one worker and with two gives identical cells."""
    outs = {}
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}"
        result = _run(out, "--workers", workers)
        assert result.returncode == 0, result.stderr[-2000:]
        outs[workers] = {p.name: json.loads(p.read_text())["episodes"] for p in sorted((out / "cells").glob("*.json"))}
    assert outs["1"] == outs["2"] and len(outs["1"]) == len(make_cells_for_tiny())


def make_cells_for_tiny():

    from benchmarks.profiles import profile_from_args
    from benchmarks.run import build_parser

    i = TINY.index("--workers")
    args = build_parser().parse_args(TINY[:i] + TINY[i + 2 :])  # the run's flags but its worker count
    return make_cells(profile_from_args(PROFILES["quick"], args, tuple(EXPERIMENTS)))


@pytest.mark.slow
def test_finished_cells_restore_from_a_committed_summary(tiny_run, tmp_path):
    """A fresh checkout holds summary.json but no cell cache: the run resumes from the summary.

    Each arm's GRU tuning comes back too, from the choice its tuned cells
    record, so the tuned cells still to run skip the search: the restored file
    equals the one the search wrote.
    """
    import shutil

    searched = {p.name: json.loads(p.read_text()) for p in (tiny_run / "cache" / "tuning").glob("*.json")}
    assert len(searched) == 2, searched
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    shutil.copy(tiny_run / "summary.json", fresh / "summary.json")
    result = _run(fresh, "--report-only")
    assert result.returncode == 0, result.stderr[-2000:]
    assert "restored" in result.stdout and "restored the GRU tunings of 2 arms " in result.stdout
    assert (fresh / "tables.md").read_text() == (tiny_run / "tables.md").read_text()
    assert {p.name: json.loads(p.read_text()) for p in (fresh / "cache" / "tuning").glob("*.json")} == searched


@pytest.mark.slow
def test_an_arm_whose_tuned_records_disagree_or_hold_no_choice_searches_again(tiny_run, tmp_path):
    summary = json.loads((tiny_run / "summary.json").read_text())
    tuned = [r for r in summary["cells"] if r["cell"]["agent"] == "gru_tuned"]
    odd = next(r for r in tuned if r["cell"]["depth"] == 2)
    odd["tuned_config"]["hidden_size"] += 1
    bad = next(r for r in tuned if r["cell"]["arm"] != odd["cell"]["arm"] and r["cell"]["depth"] == 2)
    bad["tuned_config"]["epochs"] = 0  # not a choice: its arm is not restored either, whatever the other says
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    result = _run(tmp_path, "--report-only")
    assert result.returncode == 0, result.stderr[-2000:]
    assert "restored" in result.stdout and "GRU tunings" not in result.stdout
    assert not (tmp_path / "cache" / "tuning").exists()


def test_the_shared_budget_is_the_convergence_studys_choice():
    """AgentConfig's defaults are what benchmarks/convergence.py's rule chose on the committed curves."""
    from benchmarks.convergence import choose_budget
    from policies import AgentConfig

    curves = json.loads((ROOT / "results" / "convergence" / "curves.json").read_text())
    budget = choose_budget(curves["runs"])
    assert (AgentConfig().n_epochs, AgentConfig().min_gradient_steps) == (
        budget["n_epochs"],
        budget["min_gradient_steps"],
    )
    assert budget == curves["budget"]


@pytest.mark.parametrize("published", ["paper", "paper-workspace"])
def test_committed_paper_tables_rebuild_from_the_committed_summary(tmp_path, published):
    from benchmarks.report import build_report, records_from_summary

    folder = ROOT / "results" / published
    if not (folder / "summary.json").is_file():
        pytest.skip(f"no published {published} run in this checkout")
    build_report(records_from_summary(folder / "summary.json"), tmp_path)
    for name in ("tables.md", "gate.md", "REPORT.md"):
        assert (tmp_path / name).read_bytes() == (folder / name).read_bytes(), name


@pytest.mark.parametrize("published", ["paper", "paper-workspace"])
def test_the_committed_report_links_only_figures_that_exist_and_reads_each_experiment(published):
    import re

    from benchmarks.report import records_from_summary

    folder = ROOT / "results" / published
    if not (folder / "REPORT.md").is_file():
        pytest.skip(f"no published {published} report in this checkout")
    report = (folder / "REPORT.md").read_text()
    linked = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert linked and all((folder / name).is_file() for name in linked), linked
    for target in re.findall(r"(?<!!)\[[^\]]*\]\(([^)]+)\)", report):
        assert (folder / target).exists(), target
    ran = {r["cell"]["experiment"] for r in records_from_summary(folder / "summary.json")}
    for name in ran:
        experiment = EXPERIMENTS[name]
        if experiment.findings is not None:
            assert f"## {experiment.title}" in report, name


@pytest.mark.parametrize(
    "keep",
    [lambda c: c["depth"] == 1, lambda c: c["agent"] not in ("deliberative", "expert")],
    ids=["one-depth", "no-deliberative"],
)
def test_a_partial_report_writes_without_error(tmp_path, keep):
    """A run holding some of each experiment's cells still gets its report: sections that lack what they read
    are left out, never a crash."""
    from benchmarks.report import build_report, records_from_summary

    summary = ROOT / "results" / "paper" / "summary.json"
    if not summary.is_file():
        pytest.skip("no published paper run in this checkout")
    build_report([r for r in records_from_summary(summary) if keep(r["cell"])], tmp_path)
    assert (tmp_path / "REPORT.md").read_text().startswith("# SeqReach report")


def test_report_sentences_follow_the_data(tiny_run, tmp_path):
    """Change one cell's success and the report's sentence about it changes with it: nothing in it is typed."""
    from benchmarks.report import build_report, records_from_summary

    records = records_from_summary(tiny_run / "summary.json")
    before = (tiny_run / "REPORT.md").read_text()
    for r in records:
        if r["cell"]["experiment"] == "within" and r["cell"]["agent"] == "reactive":
            r["success"] = 0.987654  # no success of the tiny run
    build_report(records, tmp_path)
    after = (tmp_path / "REPORT.md").read_text()
    assert after != before and "0.988" in after and "The reactive collapse does not reproduce" in after


@pytest.mark.slow
def test_the_workspace_demo_sweep_runs_end_to_end_and_reads_its_rule(tmp_path):
    """The ceiling experiment's tiny grid (1, 3 and 10 times 2 demos) trains, scores against the expert, and
    its table gives the pre-registered reading."""
    out = tmp_path / "ceiling"
    flags = ["--experiments", "ceiling", "--arms", "panda", "--demos", "2", "--workers", "1"]
    result = _run(out, *flags, "--agents", "deliberative,oracle,reactive,expert")
    assert result.returncode == 0, result.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    cells = {(r["cell"]["agent"], r["cell"]["budget"]) for r in summary["cells"]}
    assert cells == {("expert", 2)} | {(a, b) for a in ("deliberative", "oracle", "reactive") for b in (2, 6, 20)}
    assert {r["cell"]["regime"] for r in summary["cells"]} == {"workspace"}
    tables = (out / "tables.md").read_text()
    assert "deliberative / expert" in tables and "Reading (fixed before the cells ran" in tables
    assert "## Is the workspace regime's ceiling data?" in (out / "REPORT.md").read_text()


def test_a_one_arm_report_prints_no_interval_and_no_test(tmp_path):
    """Over one arm a bootstrap CI collapses to its mean and every sign pattern ties: the report says n/a."""
    import re

    from benchmarks.report import build_report, records_from_summary
    from benchmarks.results import ONE_ARM

    summary = ROOT / "results" / "paper" / "summary.json"
    if not summary.is_file():
        pytest.skip("no published paper run in this checkout")
    records = [
        r
        for r in records_from_summary(summary)
        if r["cell"]["arm"] == "panda" and r["cell"]["experiment"] in ("within", "cross", "coding")
    ]
    build_report(records, tmp_path)
    text = (tmp_path / "tables.md").read_text() + (tmp_path / "gate.md").read_text()
    assert ONE_ARM in text
    collapsed = re.findall(r"\[([+-]?\d+\.\d+), \1\]", text)  # an interval whose ends agree: [0.25, 0.25]
    assert not collapsed, collapsed[:5]
    assert "over 1 arms" not in text and "p 1.0000" not in text
    assert "1 arm x seeds" in text and "1 arms" not in text  # the coverage lines count in the singular too
    assert re.search(r"P\(deliberative > reactive\) at K ≥ 2: [\d.]+ \[n/a \(one arm\)\]", text)


def test_agents_flag_keeps_the_named_agents_and_names_the_choices():
    from benchmarks.profiles import ProfileError, profile_from_args
    from benchmarks.run import build_parser

    known = {name: tuple(e.agents) for name, e in EXPERIMENTS.items()}

    def cells(*argv):
        return make_cells(profile_from_args(PROFILES["quick"], build_parser().parse_args(list(argv)), known))

    kept = cells("--experiments", "within,feasibility", "--agents", "deliberative,expert", "--arms", "panda")
    assert {c.agent for c in kept if c.experiment == "within"} == {"deliberative", "expert"}
    assert {c.agent for c in kept if c.experiment == "feasibility"} == {"typed"}, (
        "an experiment without the named agents runs all its own"
    )
    assert {c.agent for c in make_cells(PROFILES["quick"])} == {"deliberative", "oracle", "reactive"}
    # The quick profile's own agent choice does not block other experiments picked on the command line.
    assert {c.agent for c in cells("--experiments", "zeroshot", "--arms", "panda")} == set(
        EXPERIMENTS["zeroshot"].agents
    )
    assert {
        c.agent for c in cells("--experiments", "within,zeroshot", "--arms", "panda") if c.experiment == "within"
    } == set(PROFILES["quick"].agents)
    with pytest.raises(ProfileError, match="'sage'.*choose from deliberative"):
        cells("--experiments", "within", "--agents", "sage")


def test_runner_reads_each_demo_file_once_per_view_and_sees_a_rebuilt_file(tmp_path, monkeypatch):
    """Cells of one worker share demos read back from the cache; a file that changes is read again."""
    import numpy as np

    import benchmarks.runner
    from benchmarks.runner import CellRunner
    from seqreach_gym.keys import TaskKey

    runner = CellRunner(CellStore(tmp_path))
    key = TaskKey("panda", 2, "NoHint")
    first = runner.demos(key, 3, 0)  # collects, saves, reads back
    reads = []
    real = benchmarks.runner.load_demos
    monkeypatch.setattr(benchmarks.runner, "load_demos", lambda path: reads.append(path) or real(path))
    again, fewer, hinted = runner.demos(key, 3, 0), runner.demos(key, 2, 0), runner.demos(key.with_view("Hint"), 3, 0)
    assert reads == []  # another slice and another view of the same file version: the file is not read again
    assert len(again) == 3 and len(fewer) == 2 and len(hinted) == 3 and again is not first
    for a, b in zip(first, again, strict=True):
        assert np.array_equal(a.obs, b.obs) and np.array_equal(a.acts, b.acts)
    path = next((tmp_path / "cache" / "demos" / "near_home").glob("*.npz"))
    import os

    stat = path.stat()
    path.write_bytes(path.read_bytes())  # rewritten in place: a new version of the file
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))  # whatever the filesystem's time resolution
    runner.demos(key, 3, 0)
    assert reads == [path]


@pytest.mark.slow
def test_twin_cells_reuse_their_finished_within_twin_and_equal_computing_it(tmp_path):
    """Budget cells at depth 3, the pointer check's agent side and the expert reading V1 are within
    cells under another name: reused when done, identical either way."""
    import dataclasses

    from benchmarks.experiments.base import make_cell
    from benchmarks.experiments.budget import twin as budget_twin
    from benchmarks.experiments.coding import twin as coding_twin
    from benchmarks.experiments.pointer import twin as pointer_twin
    from benchmarks.runner import CellRunner
    from policies import AgentConfig

    profile = dataclasses.replace(
        PROFILES["quick"],
        arms=("panda",),
        depths=(3,),
        n_episodes=3,
        n_demos=3,
        config=AgentConfig(n_epochs=2, min_gradient_steps=0),
    )
    assert budget_twin(make_cell(profile, "budget", "oracle", "panda", 2, 0, 3)) is None  # the sweep is at depth 3 only
    assert pointer_twin(make_cell(profile, "pointer", "env_side", "panda", 3, 0, 3)) is None  # what the check measures
    assert coding_twin(make_cell(profile, "coding", "expert_V2", "panda", 3, 0, 3, "ur10e")) is None  # a coded channel
    for experiment, agent, twin_agent, twin_of, source in (
        ("budget", "oracle", "oracle", budget_twin, None),
        ("budget", "deliberative", "deliberative_k4", budget_twin, None),  # the depth-4 skill
        ("pointer", "agent_side", "deliberative", pointer_twin, None),
        ("coding", "expert_V1", "expert", coding_twin, "ur10e"),  # the exact offset: the expert, no transfer
    ):
        cell = make_cell(profile, experiment, agent, "panda", 3, 0, 3, source)
        twin = twin_of(cell)
        fresh = CellRunner(CellStore(tmp_path / f"fresh-{agent}")).run(cell)
        runner = CellRunner(CellStore(tmp_path / f"shared-{agent}"))
        within = runner.run(twin)
        reused = runner.run(cell)
        assert (twin.experiment, twin.agent) == ("within", twin_agent)
        assert "twin" not in fresh and reused["twin"] == twin.key
        assert fresh["episodes"] == within["episodes"] == reused["episodes"] and fresh.get("train") == reused.get(
            "train"
        )
        assert CellStore(tmp_path / f"shared-{agent}").read(cell)["cell"]["experiment"] == experiment


def test_cross_sources_are_arms_the_run_trains_and_the_paper_pairs_are_unchanged():
    import dataclasses

    from benchmarks.experiments.base import CROSS_PAIRS, cross_source
    from seqreach_gym.arms import SOURCE_ARMS

    paper = {c.arm: c.source for c in make_cells(PROFILES["paper"]) if c.experiment == "cross"}
    assert paper == CROSS_PAIRS and set(paper) == set(SOURCE_ARMS)
    quick = {c.arm: c.source for c in make_cells(PROFILES["quick"]) if c.experiment == "cross"}
    assert set(quick.values()) == set(quick) and all(a != s for a, s in quick.items())  # a cycle over the run's arms
    reordered = dataclasses.replace(PROFILES["quick"], arms=tuple(reversed(PROFILES["quick"].arms)))
    assert {
        c.arm: c.source for c in make_cells(reordered) if c.experiment == "cross"
    } == quick  # flag order is irrelevant
    assert cross_source("panda", ("panda",)) == CROSS_PAIRS["panda"]


def test_throughput_agents_table_runs_and_reports_each_ratio():
    """The speed script's evaluation/demo table at a tiny size (what it measures is not asserted: no timed test)."""
    from benchmarks.throughput import agents_table
    from policies import AgentConfig

    table = agents_table("panda", 1, 2, 3, repeats=1, config=AgentConfig(n_epochs=2, min_gradient_steps=0))
    ratios, parts = table.split("\n\n")
    rows = [line for line in ratios.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert len(rows) == 5 and all(float(row.rstrip(" |").rsplit("|", 1)[1]) > 0 for row in rows), table
    assert "replaying those episodes' own commands" in table and "per-env path" in table
    shares = [line for line in parts.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert [row.split("|")[1].strip() for row in shares][:2] == ["physics", "batched step, the rest"], parts
    assert all(float(row.split("|")[2]) > 0 for row in shares[:3]) and "physics / total = 0." in shares[-1], parts


@pytest.mark.slow
def test_throughput_rl_and_scaling_tables_report_every_learner(tmp_path, monkeypatch):
    """The RL table (the stock LSTM policy alone takes most of a minute) and the two-process table, at small sizes."""
    import tempfile

    from benchmarks.throughput import rl_parts, rl_table, scaling_table

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # SB3's own logger makes an SB3-<time> folder there
    monkeypatch.delenv("SB3_LOGDIR", raising=False)  # else it goes where conftest points SB3, and this checks nothing
    table = rl_table("panda", 1, 2048, n_envs=4, repeats=1)
    rows = [line for line in table.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert len(rows) == 8 and all(float(row.rstrip(" |").rsplit("|", 1)[1]) > 0 for row in rows), table
    assert "MlpLstmPolicy" in rows[-1] and "as before" in rows[3], table
    parts = rl_parts("panda", 1, 2048)
    rows = [line for line in parts.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert len(rows) == 2 and all(float(cell) > 0 for row in rows for cell in row.strip(" |").split("|")[1:]), parts
    assert not [path.name for path in tmp_path.iterdir() if path.name.startswith("SB3-")]
    table = scaling_table("panda", 1, n_episodes=4, n_steps=2048, repeats=1)
    rows = [line for line in table.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert len(rows) == 3 and all(row.rstrip(" |").endswith("x") for row in rows) and "the limit" in rows[0], table


def test_throughput_gru_table_compares_the_engine_with_nn_gru():
    from benchmarks.throughput import gru_table

    table = gru_table("panda", n_demos=3, n_epochs=1)
    rows = [line for line in table.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert [row.split("|")[1].strip() for row in rows] == ["1", "4"], table
    assert all(float(row.rstrip(" |").rsplit(":", 1)[1].rstrip("×")) > 0 for row in rows), table


def test_throughput_resume_table_times_one_save_against_one_epoch():
    from benchmarks.throughput import resume_table

    table = resume_table("panda", 2, n_demos=3, n_epochs=1, n_saves=2)
    epoch, save, size, share = (cell.strip() for cell in table.splitlines()[-1].strip("| ").split("|"))
    assert epoch.endswith(" s") and save.endswith(" ms") and size.endswith(" MB") and float(share) > 0, table


@pytest.mark.slow
def test_a_subset_report_says_which_records_it_dropped_from_the_summary(tiny_run, tmp_path):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(tiny_run, out)
    subset = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "run.py"),
            *TINY,
            "--out",
            str(out),
            "--report-only",
            "--experiments",
            "within",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert subset.returncode == 0, subset.stderr[-2000:]
    assert "records this run's flags do not cover" in subset.stdout and "--report-only" in subset.stdout
    full = _run(out, "--report-only")
    assert full.returncode == 0 and "do not cover" not in full.stdout
    assert (out / "summary.json").read_text() == (tiny_run / "summary.json").read_text()


def test_cost_counts_spent_cpu_and_estimates_what_is_left_from_finished_cells_of_its_class():
    from benchmarks.cost import cost_rows
    from benchmarks.experiments import get_experiment

    cells = make_cells_for_tiny()
    done, pending = [c for c in cells if c.experiment == "within" and c.agent == "oracle" and c.depth == 1]
    assert {done.arm, pending.arm} == {"panda", "ur10e"}
    row = cost_rows(cells, {done.key: {"seconds": 9.0, "cpu_seconds": 4.0}})["within"]
    assert row["done"] == 1 and row["spent"] == 4.0 and row["wall_only"] == 0
    assert row["left"] == row["cells"] - 1 and row["estimate"] == 4.0  # the other arm's cell, from its class
    assert row["unmeasured"] == row["left"] - 1
    # an old record without a CPU figure counts its wall seconds, flagged
    old = cost_rows(cells, {done.key: {"seconds": 9.0}})["within"]
    assert old["spent"] == 9.0 and old["wall_only"] == 1
    # a cell whose twin is finished (or scheduled) costs nothing: the runner reuses the twin's record
    budget = [c for c in cells if c.experiment == "budget"]
    twins = {get_experiment("budget").twin(c).key: {"seconds": 1.0} for c in budget if c.arm == "panda"}
    assert cost_rows(cells, {})["budget"]["unmeasured"] == len(budget)
    assert cost_rows(cells, twins)["budget"]["unmeasured"] == len(budget) - len(twins) > 0


def test_cost_turns_the_cpu_left_into_wall_time_at_the_workers_measured_share():
    from benchmarks.cost import cost_table, cpu_share

    cells = make_cells_for_tiny()
    done = [c for c in cells if c.experiment == "within" and c.agent == "oracle" and c.depth == 1][0]
    records = {
        done.key: {"seconds": 3600.0 * 4 / 3, "cpu_seconds": 3600.0},
        "twin": {"seconds": 1.0, "cpu_seconds": 0.0, "twin": "x"},
    }
    assert cpu_share(records) == pytest.approx(0.75)  # a twin's copy is not a measurement
    assert (
        cpu_share({**records, "a": {"seconds": 10.0, "cpu_seconds": 9.0}, "b": {"seconds": 1e4, "cpu_seconds": 1.0}})
        == 0.75
    )
    table = cost_table(cells, records, workers=2)
    # 1 CPU-h / (2 x 0.75), and at least: the other classes have no finished cell
    assert "Wall time left at 2 workers: at least 0.7 h, at the 0.75 CPU per wall second" in table
    assert "Wall time left" not in cost_table(cells, records) and cpu_share({}) is None


def test_cost_flag_reports_a_finished_run_and_runs_nothing(tiny_run):
    stamps = {p: p.stat().st_mtime_ns for p in (tiny_run / "cells").glob("*.json")}
    result = _run(tiny_run, "--cost")
    assert result.returncode == 0, result.stderr[-2000:]
    total = next(line for line in result.stdout.splitlines() if line.startswith("| **total**"))
    n = len(make_cells_for_tiny())
    assert f"| {n} / {n} |" in total and total.split("|")[4].strip() == "0"
    floor = result.stdout.split("Against the compute floor:")[1]
    spent, floor_h, ratio = next(line for line in floor.splitlines() if line.startswith("| **total**")).split("|")[2:5]
    assert float(floor_h) > 0 and float(ratio) >= 1.0  # nothing computes faster than its floor
    assert {p: p.stat().st_mtime_ns for p in (tiny_run / "cells").glob("*.json")} == stamps


def test_the_floor_counts_a_training_once_however_many_cells_share_it():
    from benchmarks.floor import bc_flops_per_sample, floor_by_experiment, transfer_flops_per_sample
    from policies import AgentConfig

    config = AgentConfig()  # 10 observations, 7 actions: the products of 10-256-256-256-7
    macs, first = 10 * 256 + 2 * 256 * 256 + 256 * 7, 10 * 256
    assert bc_flops_per_sample(10, 7, config) == 2 * (3 * macs - first)
    assert transfer_flops_per_sample(10, 7, config) == 2 * (3 * macs - first) - 2 * 2 * 256 * 256

    cells = make_cells_for_tiny()
    skill = [c for c in cells if c.experiment == "pointer" and c.arm == "panda" and c.depth == 1]
    assert len(skill) == 2  # the agent-side and env-side checks evaluate one skill
    train = {"n_epochs": 1, "n_gradient_steps": 100, "n_samples": 1000, "n_trajectories": 10}
    records = {c.key: {"seconds": 1.0, "train": train, "episodes": {"lengths": []}} for c in skill}
    once, _ = floor_by_experiment(skill[:1], {skill[0].key: records[skill[0].key]})
    shared, _ = floor_by_experiment(skill, records)
    assert shared["pointer"] == pytest.approx(once["pointer"]) and once["pointer"] > 0


def test_init_spread_retrains_each_view_on_the_cells_own_demos(tmp_path):
    """One demo set, several training seeds: a seed repeats exactly, the demos are the cache's, bad names are
    refused."""
    import numpy as np

    from benchmarks.init_spread import init_spread, spread_table
    from benchmarks.runner import CellRunner
    from policies import AgentConfig
    from seqreach_gym.errors import InvalidArgumentError

    runner = CellRunner(CellStore(tmp_path))
    config = AgentConfig(n_epochs=3, min_gradient_steps=0)
    args = dict(arm="panda", depth=1, demo_seed=0, n_demos=3, n_episodes=4, regime="near_home", config=config)
    spreads = init_spread(runner, views=("AgentPointer", "NoHint"), train_seeds=(5, 6, 5), **args)
    assert [s.view for s in spreads] == ["AgentPointer", "NoHint"]
    for s in spreads:
        assert s.episodes.shape == (3, 4) and np.allclose(s.success, s.episodes.mean(axis=1))
        assert np.array_equal(s.episodes[0], s.episodes[2])  # the same training seed, the same model
    assert (
        len(list((tmp_path / "cache" / "demos" / "near_home").glob("*-n3-s0.npz"))) == 1
    )  # recorded once, for both views
    table = spread_table(spreads)
    assert table.count("\n") == 3 and "| AgentPointer |" in table
    with pytest.raises(InvalidArgumentError, match="unknown view 'Hnit'.*NoHint"):
        init_spread(runner, views=("Hnit",), train_seeds=(0,), **args)
    with pytest.raises(InvalidArgumentError, match="regime must be one of"):
        init_spread(runner, views=("NoHint",), train_seeds=(0,), **{**args, "regime": "far"})


def test_depth1_views_table_pairs_the_three_views_at_depth_1_over_arms():
    """The K = 1 contrasts are paired per arm (means over seeds), and a run without K = 1 has no such table."""
    from benchmarks.experiments.table1 import depth1_views_table
    from benchmarks.results import Results

    success = {"reactive": (0.2, 0.4), "oracle": (0.6, 0.6), "deliberative": (0.7, 0.5)}
    records = [
        {
            "cell": {"experiment": "cross", "agent": agent, "arm": arm, "depth": 1, "budget": 100, "seed": seed},
            "success": value + shift,
        }
        for agent, values in success.items()
        for seed, value in enumerate(values)
        for arm, shift in (("panda", 0.0), ("ur10e", 0.2), ("sawyer", -0.1))
    ]
    text, out = depth1_views_table(Results(records), "cross")
    assert out["oracle-reactive"]["mean"] == pytest.approx(0.3) and out["deliberative-oracle"]["mean"] == pytest.approx(
        0.0
    )
    assert (
        "| deliberative − reactive | the offset (this is the gate's depth-1 control) | +0.300 [+0.30, +0.30] | 0.2500 |"
        in text
    )
    assert out["oracle-reactive"]["sign_flip_p"] == pytest.approx(0.25) and "2/2^3 = 0.2500" in text
    assert "difference in differences" not in text, "no K = 2..4 cells, no gap beyond K = 1"
    deeper = [{**r, "cell": {**r["cell"], "depth": 2}} for r in records]
    assert depth1_views_table(Results(deeper), "cross") == ("", {})
    multi = [
        {
            "cell": {**r["cell"], "depth": 2},
            "success": {"deliberative": 0.9, "reactive": 0.1}.get(r["cell"]["agent"], 0.5),
        }
        for r in records
    ]
    text, out = depth1_views_table(Results(records + multi), "cross")
    assert out["delib-reactive_pooled_less_K1"]["mean"] == pytest.approx(0.8 - 0.3)
    assert "(a difference in differences over 3 arms; not a gate row): +0.500" in text
    disjoint = [
        r
        for r in records
        if not (r["cell"]["agent"] == "oracle" and r["cell"]["arm"] != "panda")
        and not (r["cell"]["agent"] == "reactive" and r["cell"]["arm"] == "panda")
    ]
    text, out = depth1_views_table(Results(disjoint), "cross")
    assert (
        out["oracle-reactive"] is None
        and "| oracle − reactive | the offset, and a subgoal index that is always 0 at K = 1 | n/a | n/a |" in text
    )


@pytest.mark.parametrize("tool", ["throughput", "init_spread", "expert_success"])
def test_benchmark_tools_drop_gymnasium_robotics_notice(tool):
    """Each tool imports gymnasium (and so gymnasium-robotics) at start-up; the package drops its Adroit notice."""
    result = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / f"{tool}.py"), "--help"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert result.returncode == 0 and "usage:" in result.stdout, result.stderr[-2000:]
    assert "AdroitHand" not in result.stderr


def test_budget_ratios_compare_the_agents_on_the_arms_both_have():
    """A partial sweep with the deliberative agent on more arms than the oracle reads both on their common arms."""
    from benchmarks.experiments.budget import BUDGET_DEPTH, ratios
    from benchmarks.results import Results

    def record(agent, arm, budget, success):
        return {
            "cell": {
                "experiment": "budget",
                "agent": agent,
                "arm": arm,
                "depth": BUDGET_DEPTH,
                "budget": budget,
                "seed": 0,
            },
            "success": success,
        }

    records = [
        record("deliberative", "panda", 10, 0.5),
        record("deliberative", "ur10e", 10, 0.1),
        record("deliberative", "panda", 30, 0.9),
        record("deliberative", "ur10e", 30, 0.3),
        record("oracle", "panda", 10, 0.25),
        record("oracle", "panda", 30, 0.5),
    ]
    r = ratios(Results(records))
    assert r["at10_values"] == (0.5, 0.25) and r["at10"] == 2.0  # ur10e has no oracle cell and is left out
    assert r["oracle_best"] == 0.5 and r["delib_budget"] == 10 and r["raw"] == 3.0


def test_the_one_scheduler_loop_puts_busy_cells_off_then_waits_for_them_in_order():
    from benchmarks.workers import schedule

    held = {"b", "d"}  # claimed by another run: busy until waited for
    calls, outcomes = [], []

    def submit(cell, block):
        calls.append((cell, block))
        return object()  # a handle, as a future or an ObjectRef would be

    def wait_any(handles):
        handle = handles[0]
        cell, block = calls[len(outcomes)]
        return [(handle, "busy" if cell in held and not block else "done")]

    schedule(["a", "b", "c", "d"], submit, wait_any, lambda outcome: outcomes.append(outcome) or outcome)
    assert calls == [("a", False), ("b", False), ("c", False), ("d", False), ("b", True), ("d", True)]
    assert outcomes == ["done", "busy", "done", "busy", "done", "done"]


def test_table2_pairs_the_deliberative_agent_and_the_tuned_gru_seed_by_seed():
    from benchmarks.experiments.recurrent import table2
    from benchmarks.results import Results, diff

    def record(experiment, agent, arm, seed, success):
        cell = {"experiment": experiment, "agent": agent, "arm": arm, "depth": 2, "seed": seed, "budget": 100}
        return {"cell": cell, "success": success}

    delib = {("a", 0): 0.9, ("a", 1): 0.1, ("a", 2): 0.2, ("b", 0): 0.8, ("b", 1): 0.3, ("b", 2): 0.1, ("c", 0): 0.7}
    tuned = {("a", 0): 0.5, ("b", 0): 0.4, ("c", 0): 0.6}
    records = [record("within", "deliberative", arm, s, v) for (arm, s), v in delib.items()]
    records += [record("recurrent", "gru_tuned", arm, s, v) for (arm, s), v in tuned.items()]
    records += [record("recurrent", "gru_matched", arm, s, 0.0) for arm, s in delib]
    results = Results(records)
    a, b = results.paired_by_seed(("within", "deliberative", 2), ("recurrent", "gru_tuned", 2))
    np.testing.assert_allclose(a, [0.9, 0.8, 0.7])  # seed 0 alone: the seeds both rows have
    np.testing.assert_allclose(b, [0.5, 0.4, 0.6])
    _, aggregates = table2(results)
    assert aggregates["K2"]["delib-tuned"] == diff(a, b).to_dict()
    assert abs(aggregates["K2"]["delib-tuned"]["mean"] - 0.3) < 1e-12  # every seed's per-arm means would give 0.0


def test_table2s_report_section_says_the_tuned_cells_are_missing_rather_than_vanishing():
    from benchmarks.experiments.recurrent import findings, table2
    from benchmarks.results import Results

    def record(agent, arm, depth, success):
        cell = {"experiment": "recurrent", "agent": agent, "arm": arm, "depth": depth, "seed": 0, "budget": 100}
        return {"cell": cell, "success": success}

    matched = [record("gru_matched", arm, k, 0.5 if k == 1 else 0.02) for arm in "abc" for k in (1, 2)]
    results = Results(matched)
    found = findings(results, table2(results)[1])
    assert "GRU tuned: no cells" in found.ours and "waits for the tuned GRU's cells" in found.reading
    assert "at most 0.020 from K = 2" in found.reading
    both = Results(matched + [record("gru_tuned", arm, k, 0.0) for arm in "abc" for k in (1, 2)])
    assert "waits" not in findings(both, table2(both)[1]).reading


def test_table2s_matched_vs_tuned_note_says_tuning_helped_only_when_the_ci_excludes_zero():
    from benchmarks.experiments.recurrent import findings, table2
    from benchmarks.results import Results

    def record(agent, arm, success):
        cell = {"experiment": "recurrent", "agent": agent, "arm": arm, "depth": 1, "seed": 0, "budget": 100}
        return {"cell": cell, "success": success}

    def note(tuned):
        results = Results(
            [record("gru_matched", arm, 0.5) for arm in "abc"]
            + [record("gru_tuned", arm, v) for arm, v in zip("abc", tuned, strict=True)]
        )
        (line,) = [n for n in findings(results, table2(results)[1]).notes if "matched − tuned" in n]
        return line

    assert note([0.8, 0.7, 0.9]).endswith("tuning helped.")
    assert note([0.2, 0.3, 0.1]).endswith("tuning did worse than the shared budget.")
    assert note([0.8, 0.3, 0.6]).endswith("does not resolve whether tuning helped.")


def test_the_offsets_rows_readings_are_fixed_and_read_the_cis():
    from benchmarks.experiments.table1 import OFFSETS_COLLAPSE, offsets_readings
    from benchmarks.results import Results
    from benchmarks.stats import CONTROL_MARGIN

    assert (CONTROL_MARGIN, OFFSETS_COLLAPSE) == (0.05, 0.10)  # the pre-registration: changing it is a new row

    def record(agent, arm, depth, success):
        cell = {"experiment": "cross", "agent": agent, "arm": arm, "depth": depth, "seed": 0, "budget": 100}
        return {"cell": cell, "success": success}

    arms = ("a", "b", "c")
    base = [record("deliberative", arm, k, 0.6) for arm in arms for k in (1, 2)]
    assert offsets_readings(Results(base), "cross") == []  # no row, nothing to read (the quick profile's case)
    near = base + [record("nohint_offsets", arm, 1, 0.62) for arm in arms]
    near += [record("nohint_offsets", arm, 2, 0.02) for arm in arms]
    (first, second) = offsets_readings(Results(near), "cross")
    assert "(i)" in first and "**holds**" in first and "(ii)" in second and "**holds**" in second
    far = base + [record("nohint_offsets", arm, k, 0.3) for arm in arms for k in (1, 2)]
    assert all("**fails**" in line for line in offsets_readings(Results(far), "cross"))


def test_the_offsets_rows_readings_reach_the_report_beside_its_row():
    from benchmarks.experiments.within import WITHIN
    from benchmarks.results import Results

    def record(agent, arm, depth, success):
        cell = {"experiment": "within", "agent": agent, "arm": arm, "depth": depth, "seed": 0, "budget": 100}
        return {"cell": cell, "success": success}

    views = {"deliberative": 0.6, "oracle": 0.6, "reactive": 0.5}
    base = [record(agent, arm, k, v) for agent, v in views.items() for arm in "abc" for k in (1, 2)]

    def notes(records):
        results = Results(records)
        return list(WITHIN.findings(results, WITHIN.table(results)[1]).notes)

    assert not any("pre-registered readings" in n for n in notes(base))  # the quick profile has no such row
    offsets = [record("nohint_offsets", arm, k, 0.58 if k == 1 else 0.2) for arm in "abc" for k in (1, 2)]
    (line,) = [n for n in notes(base + offsets) if "pre-registered readings" in n]
    assert "(i) NoHintOffsets − deliberative at K = 1 is -0.020" in line and "read on the CI: **holds**" in line
    assert "(ii) NoHintOffsets pooled over K = 2..4 is 0.200" in line and "≤ 0.1: **fails**" in line
    assert "within:" not in line  # gate.md's block prefix is dropped inside the within section


COMMITTED_RUNS = sorted(p.parent.relative_to(ROOT).as_posix() for p in (ROOT / "results").rglob("summary.json"))


@pytest.mark.slow
@pytest.mark.parametrize("folder", COMMITTED_RUNS)
def test_every_committed_report_rebuilds_from_its_summary(folder, tmp_path):
    """The report is generated: each committed run's tables, gate, report and leaderboard are what its
    ``summary.json`` alone gives, byte for byte (the oracle for any change to the records or the report code)."""
    from benchmarks.report import build_report
    from benchmarks.summary import records_from_summary

    build_report(records_from_summary(ROOT / folder / "summary.json"), tmp_path)
    for name in ("tables.md", "gate.md", "REPORT.md", "leaderboard.md"):
        if (ROOT / folder / name).exists():
            assert (tmp_path / name).read_text() == (ROOT / folder / name).read_text(), f"{folder}/{name}"
