"""A run's lifecycle: killed, resumed and shared runs, their workers and their temporaries.

Each test keeps the number of the defect it pins in its docstring (round one: 1-12, round two: D1-D27)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from runs import ROOT, SMALL


def _n_cells(argv: list[str]) -> int:
    """How many cells the run with these arguments has."""
    from benchmarks.experiments import EXPERIMENTS, make_cells
    from benchmarks.profiles import PROFILES, profile_from_args
    from benchmarks.run import build_parser

    flags = [a for a in argv[argv.index(str(ROOT / "benchmarks" / "run.py")) + 1 :]]
    args = build_parser().parse_args(flags)
    return len(make_cells(profile_from_args(PROFILES[args.profile], args, tuple(EXPERIMENTS))))


def _alive(pid: int) -> bool:
    """Running (a zombie waiting for its reaper counts as gone)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "State:\tZ" not in status


def _maps(pid: int, library: str) -> bool:
    """Whether ``pid`` has a shared object named ``library`` mapped (False once it is gone)."""
    try:
        return library in Path(f"/proc/{pid}/maps").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return False


def _children(pid: int) -> set[int]:
    out = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        text = (task / "children").read_text().split()
        out |= {int(c) for c in text}
    return out


@pytest.mark.parametrize(
    "how",
    [  # SIGTERM by default; the two others (a minute each) in the slow run
        pytest.param(signal.SIGKILL, marks=pytest.mark.slow),
        signal.SIGTERM,
        pytest.param(signal.SIGINT, marks=pytest.mark.slow),
    ],
)
def test_killed_main_process_leaves_no_worker_and_resumes(tmp_path, how):
    """Round one, 1: workers die with their parent; Ctrl-C and SIGTERM stop a run cleanly with how to resume."""
    out = tmp_path / "run"
    args = [
        sys.executable,
        str(ROOT / "benchmarks" / "run.py"),
        *SMALL,
        "--experiments",
        "within,cross",
        "--arms",
        "panda,ur10e",
        "--workers",
        "2",
        "--out",
        str(out),
    ]
    # A job started in the background of a non-interactive shell (as CI scripts may start pytest)
    # inherits SIGINT ignored, and Python keeps it so; Ctrl-C at a terminal is what this checks.
    main = subprocess.Popen(
        args,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline, workers = time.time() + 120, set()
    while time.time() < deadline and len(workers) < 2:
        time.sleep(0.5)
        workers = {
            c for c in _children(main.pid) if "spawn_main" in Path(f"/proc/{c}/cmdline").read_text(errors="replace")
        }
    assert len(workers) >= 2, "the pool did not start"
    time.sleep(3)  # the workers are inside cells now
    main.send_signal(how)
    _, stderr = main.communicate(timeout=60)
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.2)
    assert not [w for w in workers if _alive(w)], "a worker outlived the main process"
    if how != signal.SIGKILL:
        assert main.returncode == 130
        assert "run the same command again to resume" in stderr and "Traceback" not in stderr
        assert "leaked semaphore" not in stderr, stderr[-2000:]  # a stopped worker's tqdm lock, once
    if how == signal.SIGTERM:  # stopped by the same handler as SIGINT, whose resume is checked: 40 s saved
        return
    resumed = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert len(list((out / "cells").glob("*.json"))) == _n_cells(args)


@pytest.mark.slow
def test_a_run_killed_mid_training_resumes_that_training_with_the_same_result(tmp_path):
    """Round one, 1: SIGKILL inside a cell's BC training: the rerun goes on from the resume point and gives the
    uninterrupted run's record (the same episodes), leaving no resume file behind."""
    args = [
        "--experiments",
        "within",
        "--agents",
        "reactive",
        "--arms",
        "panda",
        "--depths",
        "1",
        "--seeds",
        "0",
        "--episodes",
        "4",
        "--demos",
        "20",
        "--epochs",
        "400",
        "--min-steps",
        "0",
        "--workers",
        "1",
    ]
    env = {**os.environ, "SEQREACH_RESUME_EVERY_S": "0"}
    command = [sys.executable, str(ROOT / "benchmarks" / "run.py"), *args]
    killed = tmp_path / "killed"
    run = subprocess.Popen(
        [*command, "--out", str(killed)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.time() + 240
    while time.time() < deadline and run.poll() is None and not list((killed / "cache" / "resume").rglob("*.pt")):
        time.sleep(0.05)
    assert run.poll() is None, "the training ended before a resume point was seen"
    time.sleep(0.5)
    os.killpg(run.pid, signal.SIGKILL)
    run.wait(timeout=30)
    points = list((killed / "cache" / "resume").rglob("*.pt"))
    assert len(points) == 1 and not list((killed / "cells").glob("*.json")), "killed inside the training"
    from policies.resume import load_point

    assert 0 < load_point(points[0])["next_epoch"] < 400
    resumed = subprocess.run([*command, "--out", str(killed)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    through = subprocess.run(
        [*command, "--out", str(tmp_path / "through")], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert resumed.returncode == 0 and through.returncode == 0, resumed.stderr[-2000:] + through.stderr[-2000:]
    assert not list((killed / "cache" / "resume").rglob("*.pt"))
    records = [json.loads(next((out / "cells").glob("*.json")).read_text()) for out in (killed, tmp_path / "through")]
    assert records[0]["episodes"] == records[1]["episodes"] and records[0]["train"] == records[1]["train"]


@pytest.mark.slow
def test_concurrent_runs_share_cells(tmp_path):
    """Round one, 5: two runs on one folder share the work: every cell is computed once."""
    out = tmp_path / "shared"
    args = [
        sys.executable,
        str(ROOT / "benchmarks" / "run.py"),
        *SMALL,
        "--arms",
        "panda,ur10e",
        "--workers",
        "1",
        "--out",
        str(out),
    ]
    runs = [
        subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)
    ]
    outputs = [r.communicate(timeout=600) for r in runs]
    assert all(r.returncode == 0 for r in runs), [e[-1500:] for _, e in outputs]
    computed = [int(line.split()[1]) for o, _ in outputs for line in o.splitlines() if line.startswith("computed ")]
    assert len(computed) == 2 and sum(computed) == _n_cells(args), computed


def test_d21_a_worker_stopped_early_in_its_start_still_dies_with_the_main_process(tmp_path):
    """Round two, D21."""
    args = [
        sys.executable,
        str(ROOT / "benchmarks" / "run.py"),
        *SMALL,
        "--workers",
        "2",
        "--out",
        str(tmp_path / "run"),
    ]
    main = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline, workers = time.time() + 60, set()
        while time.time() < deadline and not workers:
            time.sleep(0.05)
            workers = {
                c for c in _children(main.pid) if "spawn_main" in Path(f"/proc/{c}/cmdline").read_text(errors="replace")
            }
        assert workers, "the pool did not start"
        # Stopped while it re-imports run.py, once NumPy is loaded (after `import benchmarks`, before the pool's
        # initializer, which ties it too): a worker tied only by the initializer outlives the run here. A fixed
        # sleep read a worker the loaded host had not yet let reach `import benchmarks` as one that outlived it.
        deadline = time.time() + 60
        while time.time() < deadline and not all(_maps(w, "_multiarray_umath") for w in workers):
            time.sleep(0.005)
        assert all(_maps(w, "_multiarray_umath") for w in workers), "a worker never loaded NumPy"
        for w in workers:
            os.kill(w, signal.SIGSTOP)
        main.kill()
        main.wait(timeout=30)
        deadline = time.time() + 10
        while time.time() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.2)
        assert not [w for w in workers if _alive(w)], "a stopped worker outlived the main process"
    finally:
        for w in workers:
            if _alive(w):
                os.kill(w, signal.SIGKILL)


def test_d20_a_killed_writers_temporaries_are_swept_at_start_and_a_live_ones_kept(tmp_path):
    """Round two, D20."""
    from policies.io import _host, atomic_path

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "out"
    (out / "cache" / "models").mkdir(parents=True)
    (out / "summary.json").write_text("{}")
    stale = [
        out / f".fig1a.png.{_host()}-{dead.pid}.x1y2.tmp",
        out / "cache" / "models" / f".m.st.{_host()}-{dead.pid}.abc.tmp",
    ]
    live = out / f".fig2.png.{_host()}-{os.getpid()}.q9.tmp"
    for path in (*stale, live):
        path.write_text("half")
    with atomic_path(out / "x.json") as tmp:
        assert f".{_host()}-{os.getpid()}." in tmp.name  # a temporary names its writer
    result = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), *SMALL, "--report-only", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )
    assert result.returncode == 2  # nothing to report; the sweep ran first
    assert not any(p.exists() for p in stale) and live.exists()
    assert result.stderr.count("left by a writer that was killed") == 2


def test_d2_an_unreachable_ray_address_is_one_line_within_seconds(tmp_path):
    """Round two, D2."""
    start = time.monotonic()
    result = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "run.py"),
            *SMALL,
            "--executor",
            "ray",
            "--ray-address",
            "127.0.0.1:1",
            "--out",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )
    assert result.returncode == 2 and "--ray-address: no Ray cluster answers at 127.0.0.1:1" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and time.monotonic() - start < 30
