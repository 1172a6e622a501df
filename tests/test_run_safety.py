"""The runner and its report tools on bad folders and files: nothing lost, nothing hangs, every error one line.

Each test names the defect it holds (issue 47's H numbers) in its docstring.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from seqreach_gym import compat

ROOT = Path(__file__).resolve().parents[1]
# issue 47's slice: one arm, K = 1, seed 0, two episodes and demos, one epoch, one worker
F = "--experiments within --arms panda --depths 1 --seeds 0 --episodes 2 --demos 2 --epochs 1 --min-steps 0".split()
F += ["--workers", "1"]


def _run(out: Path, *args: str, grid=F, timeout: int = 300, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), *grid, "--out", str(out), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
        **kwargs,
    )


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    out = tmp_path_factory.mktemp("base")
    result = _run(out, "--agents", "reactive,deliberative")
    assert result.returncode == 0, result.stderr[-3000:]
    return out


def _records(out: Path) -> dict[str, dict]:
    return {r["key"]: r for r in json.loads((out / "summary.json").read_text())["cells"]}


@pytest.mark.slow
def test_h1_a_narrower_report_never_leaves_the_summary_its_only_copy(base, tmp_path):
    """H1: a report-only run on a slice of a folder holding only a summary keeps every record: all are restored as
    cells first, and the full flags write the whole summary back."""
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    shutil.copy(base / "summary.json", fresh / "summary.json")
    before = _records(base)
    narrow = _run(fresh, "--report-only", "--agents", "reactive")
    assert narrow.returncode == 0, narrow.stderr[-2000:]
    assert len(_records(fresh)) == 1, "the narrower report's summary holds its own cell"
    assert len(list((fresh / "cells").glob("*.json"))) == len(before), "every record lives on as a cell file"
    assert "1 of them are cells in" in narrow.stdout and "writes them all back" in narrow.stdout
    full = _run(fresh, "--report-only", "--agents", "reactive,deliberative")
    assert full.returncode == 0, full.stderr[-2000:]
    assert _records(fresh) == before


@pytest.mark.slow
def test_h4_a_fifo_in_the_cells_folder_is_set_aside_not_read(base, tmp_path):
    """H4: a FIFO among the cells, or at a cell's own path, would block every read of it: it is set aside unread."""
    out = tmp_path / "fifo"
    shutil.copytree(base, out)
    os.mkfifo(out / "cells" / "stray.json")
    own = next((out / "cells").glob("within-reactive-*.json"))
    own.unlink()
    os.mkfifo(own)
    report = _run(out, "--report-only", "--agents", "reactive,deliberative", timeout=120)
    assert report.returncode == 0, report.stderr[-2000:]
    assert "not a regular file" in report.stderr and "a FIFO" in report.stderr
    assert not (out / "cells" / "stray.json").exists()
    assert len(list((out / "corrupt").glob("stray.json.*"))) == 1
    rerun = _run(out, "--agents", "reactive,deliberative", timeout=120)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    assert own.is_file() and "computed 0 cells" not in rerun.stdout


@pytest.mark.slow
def test_h4_sigterm_while_a_cell_runs_beside_a_fifo_stops_with_the_resume_message(base, tmp_path):
    """H4: the interrupt handler counts the saved cells; a FIFO among them no longer hangs it."""
    out = tmp_path / "term"
    shutil.copytree(base, out)
    os.mkfifo(out / "cells" / "stray.json")
    grid = [*F[:5], "1,2", *F[6:]]
    process = subprocess.Popen(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), *grid, "--out", str(out), "--agents", "reactive"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    for line in process.stdout:  # the run's announcement comes just before its SIGTERM handler is set
        if "cells (within" in line:
            break
    time.sleep(2.0)  # into the K = 2 cell
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr[-2000:]
    assert "run the same command again to resume" in stderr


@pytest.mark.parametrize("name", ["summary.json", "tables.md"])
def test_h32_a_report_file_that_is_a_folder_is_one_line(base, tmp_path, name):
    """H32: a report output that is a folder cannot be replaced: one line, rc 2, nothing written."""
    out = tmp_path / "dir"
    shutil.copytree(base, out)
    (out / name).unlink()
    (out / name).mkdir()
    result = _run(out, "--report-only", "--agents", "reactive,deliberative")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert f"cannot write the report's {name}" in result.stderr and "a directory" in result.stderr


def test_h34_cost_on_an_unreadable_summary_writes_nothing(base, tmp_path):
    """H34: --cost runs nothing and writes nothing, a truncated summary included (no copy in corrupt/ per call)."""
    out = tmp_path / "cost"
    out.mkdir()
    (out / "summary.json").write_text((base / "summary.json").read_text()[:100])
    for _ in range(2):
        result = _run(out, "--cost")
        assert result.returncode == 0, result.stderr[-2000:]
        assert "is not read" in result.stderr
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]


def test_h35_cost_counts_in_the_singular():
    """H35: one wall-only cell is "1 cell", not "1 cells"."""
    from benchmarks.cost import cost_table
    from benchmarks.experiments import make_cells
    from benchmarks.profiles import PROFILES

    cells = [c for c in make_cells(PROFILES["quick"]) if c.experiment == "within"][:2]
    table = cost_table(cells, {cells[0].key: {"seconds": 3.0}})
    assert "(1 cell: wall time)" in table and "1 cells" not in table


def _a_record() -> dict:
    return json.loads((ROOT / "results" / "paper" / "summary.json").read_text())["cells"][0]


def _bad_summaries(tmp_path: Path) -> dict[str, Path]:
    """H29/H30: a missing file, a folder, truncated JSON, a list, a record without a cell, bad success values."""
    cases = {"missing": tmp_path / "none.json", "folder": tmp_path / "folder"}
    cases["folder"].mkdir()
    texts = {
        "truncated": '{"cells": [{"key": ',
        "list": "[]",
        "no cell": json.dumps({"cells": [{"key": "x", "success": 0.5}]}),
        **{
            f"success {value!r}": json.dumps({"cells": [{**_a_record(), "success": value}]})
            for value in (float("nan"), 7.0, "0.5")
        },
    }
    for name, text in texts.items():
        cases[name] = tmp_path / f"{len(cases)}.json"
        cases[name].write_text(text)
    return cases


def test_h29_h30_the_leaderboard_on_a_bad_summary_is_one_line(tmp_path, capsys):
    """H29/H30: the leaderboard reads a summary as the report does: each bad one is one line, rc 2, nothing written."""
    from benchmarks.leaderboard import main

    out = tmp_path / "lb.md"
    for name, path in _bad_summaries(tmp_path).items():
        assert main(["--summary", str(path), "--out", str(out)]) == 2, name
        err = capsys.readouterr().err.strip()
        assert err.startswith("error: --summary:") and "\n" not in err and str(path) in err, (name, err)
        if name.startswith("success"):
            assert "success must be a number in [0, 1]" in err
    assert not out.exists()
    assert main(["--summary", str(ROOT / "results" / "paper" / "summary.json"), "--out", str(out)]) == 0
    assert out.read_text() == (ROOT / "results" / "leaderboard.md").read_text()


def test_h31_the_readme_check_on_a_bad_summary_is_one_line(tmp_path, capsys):
    """H31: ``readme --check`` on a missing, truncated or aggregate-less summary: one line, rc 2."""
    from benchmarks.readme import main

    cases = _bad_summaries(tmp_path)
    cases["no aggregates"] = tmp_path / "agg.json"
    cases["no aggregates"].write_text(json.dumps({"cells": []}))
    for name in ("missing", "truncated", "list", "no aggregates"):
        assert main(["--check", "--summary", str(cases[name])]) == 2, name
        err = capsys.readouterr().err.strip()
        assert err.startswith("error:") and "\n" not in err and str(cases[name]) in err, (name, err)
    assert main(["--check"]) == 0  # the committed README agrees with the committed summary


@pytest.mark.parametrize(
    "grid, problem",
    [
        ("100000000:1e-3:1:1", "hidden sizes must be in 1.."),
        ("8:inf:1:1", "learning rates finite in (0, 1]"),
        ("8:1e300:1:1", "learning rates finite in (0, 1]"),
    ],
)
def test_h33_a_tune_grid_out_of_bounds_is_refused_before_any_work(tmp_path, grid, problem):
    """H33: an absurd width or a non-finite or huge learning rate is refused at the flags, not after the demos."""
    out = tmp_path / "grid"
    result = _run(out, "--tune-grid", grid, timeout=60)
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr[-2000:]
    assert "--tune-grid" in result.stderr and problem in result.stderr
    assert not out.exists()


def test_h42_a_plugins_paper_cost_is_estimated_from_the_cells_it_mirrors(tmp_path):
    """H42: ``--cost`` of a plugin on the paper profile estimated nothing ("0.00 CPU-h left" for 252 cells): each
    cell now stands in as the paper agent's cell it mirrors, it says so, and it writes nothing."""
    out = tmp_path / "plugin"
    grid = ["--profile", "paper", "--experiments", "within,cross,budget"]
    plugin = ["--agent-plugin", "examples/history_mlp.py:build", "--agent-name", "history_mlp"]
    result = _run(out, *plugin, "--cost", "--workers", "2", grid=grid, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    total = next(line for line in result.stdout.splitlines() if line.startswith("| **total**"))
    cells = total.split("|")
    assert cells[2].strip() == "0 / 252" and float(cells[5]) > 1.0 and cells[6].strip() == "0", total
    assert "252 cells of a plugin are estimated from the paper agent's cell each mirrors" in result.stdout
    assert "Wall time left at 2 workers: about" in result.stdout
    assert not out.exists()


def test_h42_unestimated_cells_are_named_beside_the_estimate():
    """H42: a class with no finished cell adds "+ N not estimated" to the estimate, and the wall time is a floor."""
    from benchmarks.cost import cost_table
    from benchmarks.experiments import make_cells
    from benchmarks.profiles import PROFILES

    cells = [c for c in make_cells(PROFILES["quick"]) if c.experiment == "within"]
    table = cost_table(cells, {cells[0].key: {"seconds": 3.0, "cpu_seconds": 3.0}}, workers=1)
    unestimated = sum(1 for c in cells[1:] if (c.agent, c.depth) != (cells[0].agent, cells[0].depth))
    assert f"+ {unestimated} not estimated" in table and f"{unestimated} cells left have no estimate" in table
    assert "Wall time left at 1 workers: at least" in table


def test_h36_h41_h42_the_readme_says_what_a_newcomer_needs():
    """H36: a script's own wrappers.py hides the view ids (said where users start); H41: the RL call in full;
    H42: durations of both commands and PyTorch's CPU index."""
    readme = " ".join((ROOT / "README.md").read_text().split())  # line breaks are the editor's
    assert "`wrappers.py` beside your script" in readme and "no view id" in readme
    assert 'make_learner("ppo", "SeqReach-panda-K2-Hint-v0", seed=0)' in readme
    assert "learner.model.learn(learner.entry.n_timesteps)" in readme
    assert "--index-url https://download.pytorch.org/whl/cpu" in readme
    setup = readme[readme.index("## Set-up") : readme.index("## First five minutes")]
    assert "{{" not in setup and "about four minutes" in setup and "the slow ones, about 25" in setup
    architecture = (ROOT / "docs" / "architecture.md").read_text()
    assert "Its view ids do not" in architecture


def test_h37_ci_runs_the_slow_tests_too():
    """H37: ``.ci/run`` runs the default tests and then the slow ones (pyproject's default deselects them)."""
    steps = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert "python -m pytest -q" in steps and "python -m pytest -q -m slow" in steps
    # issue 53: the default tests again on the gymnasium 1.x stack, installed as the README says
    assert steps.count("python -m pytest -q") == 2 and 'pip install -q -e ".[gymnasium1,test]"' in steps
    assert 'pip install -q --no-deps "imitation==1.0.0"' in steps
    assert "every test" not in (ROOT / "pyproject.toml").read_text()


def test_h44_a_users_script_prints_no_adroit_notice(tmp_path):
    """H44: gymnasium-robotics' Adroit notice is dropped in a user's process too: whatever it imports first on 0.29
    (the plugin hook runs ours before gymnasium-robotics prints), and on 1.x where it imports seqreach_gym first as
    1.x asks (a gymnasium-robotics imported before it has printed its notice before any code of ours runs)."""
    first = (
        "gymnasium_robotics, gymnasium as gym, seqreach_gym" if compat.PLUGIN_HOOK else "seqreach_gym, gymnasium as gym"
    )
    code = f"import {first}\ngym.make('SeqReach-panda-K1-NoHint-v0').reset(seed=0)\n"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "Adroit" not in result.stderr + result.stdout


def test_every_committed_cell_keeps_its_key_through_its_cell():
    """A :class:`~benchmarks.cells.Cell` holds its ``AgentConfig`` (not its pairs): every committed record's cell,
    made back into a Cell, gives the key it was stored under (the one key derivation), and a config short of an
    ``AgentConfig``'s fields is refused, not keyed anew."""
    from benchmarks.cells import Cell
    from policies.config import AgentConfig
    from seqreach_gym.errors import InvalidArgumentError

    records = [r for p in sorted((ROOT / "results").rglob("summary.json")) for r in json.loads(p.read_text())["cells"]]
    assert len(records) > 1000
    assert [r["key"] for r in records if Cell.from_dict(r["cell"]).key != r["key"]] == []
    cell = Cell.from_dict(records[0]["cell"])
    assert isinstance(cell.config, AgentConfig) and Cell.from_dict(cell.to_dict()) == cell
    with pytest.raises(InvalidArgumentError, match="n_epochs"):
        Cell.from_dict({**records[0]["cell"], "config": {"n_epochs": 1}})
