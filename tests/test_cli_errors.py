"""The command line: bad flags, folders and settings fail in one line, before any work.

Each test keeps the number of the defect it pins in its docstring (round one: 1-12, round two: D1-D27)."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from runs import ROOT, SMALL, run_benchmark


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--episodes", "0"], "--episodes: must be >= 1, got 0"),
        (["--demos", "0"], "--demos: must be >= 1, got 0"),
        (["--demos", "-3"], "--demos: must be >= 1, got -3"),
        (["--epochs", "-1"], "--epochs: n_epochs must be an int >= 0, got -1"),
        (["--workers", "0"], "--workers: must be >= 1, got 0"),
        (["--workers", "-2"], "--workers: must be >= 1, got -2"),
        (["--arms", "panda,ur11"], "--arms: unknown 'ur11'; known arms: panda"),
        (["--depths", "0"], "--depths: each K must be in 1..64"),
        (["--budgets", "0"], "--budgets: each budget must be >= 1"),
        (["--seeds", "-1"], "--seeds: seeds must be integers >= 0"),
        (["--episodes", "many"], "--episodes: cannot read 'many'"),
        (["--experiments", "within,zeroshots"], "--experiments: unknown 'zeroshots'"),
    ],
)
def test_bad_flags_fail_fast_with_one_line_each(tmp_path, flags, message):
    """Round one, 4: every bad flag is one line, exit status 2, before any work."""
    out = tmp_path / "never"
    result = run_benchmark(out, *SMALL, *flags, timeout=60)
    assert result.returncode == 2
    assert message in result.stderr and "Traceback" not in result.stderr
    assert not (out / "cells").exists(), "no work started"


def test_several_bad_flags_are_all_reported(tmp_path):
    """Round one, 4: every bad flag is one line, exit status 2, before any work."""
    result = run_benchmark(tmp_path / "never", "--episodes", "0", "--demos", "-1", "--arms", "x", timeout=60)
    errors = [line for line in result.stderr.splitlines() if line.startswith("error: ")]
    assert result.returncode == 2 and len(errors) == 3, result.stderr


def test_bad_output_folders_and_empty_report_only(tmp_path):
    """Round one, 4: every bad flag is one line, exit status 2, before any work."""
    a_file = tmp_path / "file"
    a_file.write_text("")
    result = run_benchmark(a_file, *SMALL, timeout=60)
    assert result.returncode == 2 and "is a file, not a folder" in result.stderr
    result = run_benchmark(Path("/proc/seqreach-cannot-write-here"), *SMALL, timeout=60)
    assert result.returncode == 2 and "cannot write to" in result.stderr
    result = run_benchmark(tmp_path / "missing", "--report-only", timeout=60)
    assert result.returncode == 2 and "holds no cells and no summary.json" in result.stderr


@pytest.mark.parametrize(
    "setup, flags, message",
    [
        ("cells-file", [], "cells is a file, not a folder"),
        ("locks-file", [], "locks is a file, not a folder"),
        ("cache-file", ["--report-only"], "cache is a file, not a folder"),
        ("none", ["--ray-address", "127.0.0.1:1"], "--ray-address: only read with --executor ray"),
        ("resume-every", [], "SEQREACH_RESUME_EVERY_S in the environment) must be a number of seconds >= 0, got 'abc'"),
    ],
)
def test_d12_d22_d23_unusable_out_folders_flags_and_settings_fail_in_one_line_before_any_work(
    tmp_path, setup, flags, message
):
    """Round two, D12, D22, D23."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    if setup.endswith("-file"):
        (out / setup.removesuffix("-file")).write_text("")
    env = {**os.environ, "SEQREACH_RESUME_EVERY_S": "abc"} if setup == "resume-every" else None
    result = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), *SMALL, *flags, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
        env=env,
    )
    assert result.returncode == 2 and message in result.stderr and "Traceback" not in result.stderr, result.stderr[
        -2000:
    ]
    assert len(result.stderr.strip().splitlines()) == 1


def test_d23_an_empty_out_is_refused():
    """Round two, D23."""
    result = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), *SMALL, "--out", ""],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )
    assert result.returncode == 2 and "an empty --out would write into the current directory" in result.stderr


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes to read-only folders")
def test_d12_a_read_only_cells_folder_is_a_one_line_error(tmp_path):
    """Round two, D12."""
    out = tmp_path / "out"
    (out / "cells").mkdir(parents=True)
    (out / "cells").chmod(0o555)
    result = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), *SMALL, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )
    assert result.returncode == 2 and "--out: cannot write to" in result.stderr


@pytest.mark.parametrize(
    "dataset_id, n, message",
    [
        pytest.param("seqreach/exists-v0", "1", "already exists locally", marks=pytest.mark.slow),  # writes one first
        ("../../x", "1", "is not a Minari id of the form"),
        ("plainname", "1", "is not a Minari id of the form"),
        ("seqreach/fresh-v0", "0", "n_episodes (--n) must be an int >= 1, got 0"),
    ],
)
def test_d13_demo_export_checks_its_id_and_count_before_collecting(tmp_path, dataset_id, n, message):
    """Round two, D13."""
    pytest.importorskip("minari")
    env = {**os.environ, "MINARI_DATASETS_PATH": str(tmp_path)}
    if dataset_id.endswith("exists-v0"):
        made = subprocess.run(
            [
                sys.executable,
                "-m",
                "policies.demos",
                "export",
                "--env-id",
                "SeqReach-panda-K1-NoHint-v0",
                "--n",
                "1",
                "--dataset-id",
                dataset_id,
            ],
            env=env,
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert made.returncode == 0, made.stderr[-2000:]
    start = time.monotonic()
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "policies.demos",
            "export",
            "--env-id",
            "SeqReach-panda-K1-NoHint-v0",
            "--n",
            n,
            "--dataset-id",
            dataset_id,
        ],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and message in result.stderr and "Traceback" not in result.stderr, result.stderr[
        -2000:
    ]
    assert time.monotonic() - start < 30
