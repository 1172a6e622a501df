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

ROOT = Path(__file__).resolve().parents[1]
F = [
    "--experiments",
    "within",
    "--arms",
    "panda",
    "--depths",
    "1",
    "--seeds",
    "0",
    "--episodes",
    "2",
    "--demos",
    "2",
    "--epochs",
    "1",
    "--min-steps",
    "0",
    "--workers",
    "1",
]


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
