"""The integrations beyond the core: Ray as the executor, Minari as the demo format, the RL and depth records."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SMALL = [
    "--experiments",
    "within",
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
    "--epochs",
    "2",
    "--min-steps",
    "0",
]


def _command(out: Path, *args: str) -> list[str]:
    return [sys.executable, str(ROOT / "benchmarks" / "run.py"), *args, "--out", str(out)]


def _cells(out: Path) -> dict[str, list]:
    return {p.name: json.loads(p.read_text())["episodes"] for p in sorted((out / "cells").glob("*.json"))}


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    result = subprocess.run(
        _command(out, *SMALL, "--workers", "2"), capture_output=True, text=True, timeout=600, cwd=ROOT
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return out


def _ray_workers_running_a_cell():
    import psutil

    return [p for p in psutil.process_iter(["cmdline"]) if (p.info["cmdline"] or [""])[0].startswith("ray::_run_cell")]


@pytest.mark.slow
def test_ray_gives_the_local_pools_cells_and_a_killed_worker_loses_no_finished_cell(local_run, tmp_path):
    """A real local Ray cluster: cell-for-cell the local pool's results, though one worker is killed mid-run."""
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    run = subprocess.Popen(
        _command(out, *SMALL, "--workers", "2", "--executor", "ray"),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    finished: dict[Path, int] = {}
    killed = None
    # Ray runs its workers at nice 15, so beside other work (a paper run) a cell can take minutes.
    deadline = time.monotonic() + 600
    while run.poll() is None and killed is None and time.monotonic() < deadline:
        done = list((out / "cells").glob("*.json")) if (out / "cells").is_dir() else []
        busy = _ray_workers_running_a_cell()
        if done and busy:
            finished = {p: p.stat().st_mtime_ns for p in done}
            killed = busy[0].pid
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.05)
    still_running = run.poll() is None
    stdout, stderr = run.communicate(timeout=600)
    assert run.returncode == 0, stderr[-3000:]
    assert killed is not None, (
        "no worker was seen mid-cell after a finished cell within 600 s"
        if still_running
        else "the run ended before a worker could be killed mid-cell"
    )
    assert {p: p.stat().st_mtime_ns for p in finished} == finished, "finished cells were not recomputed"
    assert _cells(out) == _cells(local_run)
    assert not _ray_workers_running_a_cell(), "no Ray worker outlives the run"


def test_minari_round_trip_gives_the_same_demos_and_the_same_weights(tmp_path, monkeypatch):
    minari = pytest.importorskip("minari")
    from policies import AgentConfig, collect_demos, train_bc
    from policies.minari_io import export_minari, load_minari

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    key = "SeqReach-panda-K2-NoHint-v0"
    dataset = export_minari(key, 3, seed=5, dataset_id="seqreach/panda-K2-NoHint-v0")
    assert dataset.total_episodes == 3
    loaded, demos = load_minari("seqreach/panda-K2-NoHint-v0"), collect_demos(key, 3, seed=5)
    for a, b in zip(loaded, demos, strict=True):
        np.testing.assert_array_equal(a.obs, b.obs)
        np.testing.assert_array_equal(a.acts, b.acts)
        assert [dict(i) for i in a.infos] == [dict(i) for i in b.infos]
    env = minari.load_dataset("seqreach/panda-K2-NoHint-v0").recover_environment()
    assert env.spec.id == key
    env.close()
    config = AgentConfig(n_epochs=2, min_gradient_steps=0)
    weights = [train_bc(key, d, seed=1, config=config).policy.state_dict() for d in (loaded, demos)]
    for name, tensor in weights[0].items():
        assert (tensor == weights[1][name]).all(), name


@pytest.mark.slow
def test_the_export_command_says_which_extra_it_needs_or_writes_the_dataset(tmp_path):
    env = {**os.environ, "MINARI_DATASETS_PATH": str(tmp_path)}
    command = [
        sys.executable,
        "-m",
        "policies.demos",
        "export",
        "--env-id",
        "SeqReach-panda-K1-Hint-v0",
        "--n",
        "2",
        "--dataset-id",
        "seqreach/panda-K1-Hint-v0",
    ]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)
    try:
        import minari  # noqa: F401
    except ImportError:
        assert result.returncode == 2 and "minari" in result.stderr
        return
    assert result.returncode == 0, result.stderr[-2000:]
    assert "wrote seqreach/panda-K1-Hint-v0: 2 episodes" in result.stdout
    bad = subprocess.run(
        [*command[:5], "SeqReach-nope-K1-Hint-v0", *command[6:]],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
        env=env,
    )
    assert bad.returncode == 2 and "nope" in bad.stderr and "panda" in bad.stderr


def test_depths_past_four_run_once_each():
    from benchmarks.experiments import EXPERIMENTS, make_cells
    from benchmarks.profiles import PROFILES, profile_from_args
    from benchmarks.run import build_parser

    def cells(*argv):
        return make_cells(
            profile_from_args(PROFILES["quick"], build_parser().parse_args(list(argv)), tuple(EXPERIMENTS))
        )

    both = cells("--experiments", "within,depth", "--arms", "panda", "--depths", "1,2,3,4,6,8")
    assert len({c.key for c in both}) == len(both)
    assert {c.depth for c in both} == {1, 2, 3, 4, 6, 8}
    assert {c.depth for c in cells("--experiments", "depth", "--arms", "panda", "--depths", "1,2")} == {6, 8}
    assert {c.depth for c in cells("--experiments", "depth", "--arms", "panda", "--depths", "1,10")} == {10}


@pytest.mark.slow
def test_tiny_rl_and_depth_runs_produce_their_records(tmp_path):
    out = tmp_path / "rl"
    args = [
        "--experiments",
        "rl,depth",
        "--arms",
        "panda",
        "--depths",
        "1,6",
        "--seeds",
        "0",
        "--episodes",
        "3",
        "--demos",
        "3",
        "--epochs",
        "2",
        "--min-steps",
        "0",
        "--rl-steps",
        "2048",
        "--workers",
        "2",
    ]
    result = subprocess.run(_command(out, *args), capture_output=True, text=True, timeout=1800, cwd=ROOT)
    assert result.returncode == 0, result.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    rl = [r for r in summary["cells"] if r["cell"]["experiment"] == "rl"]
    assert {r["cell"]["agent"] for r in rl} == {"rppo_scratch", "rppo_bc", "ppo_nohint", "ppo_hint"}
    assert all(r["env_steps"] >= 2048 and r["curve"] and 0.0 <= r["success"] <= 1.0 for r in rl)
    assert {r["cell"]["depth"] for r in summary["cells"] if r["cell"]["experiment"] == "within"} == {6}
    assert (out / "fig_rl_record.png").is_file()
    assert "RL for the recurrent gap at 100k env steps" in (out / "tables.md").read_text()
