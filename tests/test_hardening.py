"""Regression tests for the runner's robustness and the typed-error contract: one per defect found."""

import copy
import json
import os
import pickle
import shutil
import signal
import stat
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from safetensors.torch import load_file, save_file

from policies import AgentConfig, collect_demos, evaluate, load, save, save_demos, train_bc, train_recurrent_bc
from policies import evaluation as evaluation_module
from policies.demos import load_demos
from policies.morphology_transfer import transfer
from seqreach_gym import SeqReachEnv, env_id
from seqreach_gym.errors import (
    AgentEnvMismatchError,
    CheckpointError,
    DemoFormatError,
    InvalidActionError,
    InvalidArgumentError,
    InvalidDepthError,
    ModelCompileError,
    ModelNotFoundError,
    ResetNeededError,
)

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "menagerie"
SMALL = [
    "--experiments",
    "within",
    "--arms",
    "panda",
    "--depths",
    "1,2",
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
]


def _run(out: Path, *args: str, timeout: int = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), *args, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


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


def _children(pid: int) -> set[int]:
    out = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        text = (task / "children").read_text().split()
        out |= {int(c) for c in text}
    return out


# 1. Workers die with their parent; Ctrl-C and SIGTERM stop a run cleanly with how to resume.
@pytest.mark.parametrize(
    "how",
    [  # SIGTERM by default; the two others (a minute each) in the slow run
        pytest.param(signal.SIGKILL, marks=pytest.mark.slow),
        signal.SIGTERM,
        pytest.param(signal.SIGINT, marks=pytest.mark.slow),
    ],
)
def test_killed_main_process_leaves_no_worker_and_resumes(tmp_path, how):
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
    """SIGKILL inside a cell's BC training: the rerun goes on from the resume point and gives the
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


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("small")
    result = _run(out, *SMALL, "--workers", "1")
    assert result.returncode == 0, result.stderr[-2000:]
    return out


# 2. A corrupt cell file or cached artifact is moved aside (by path) and recomputed.
@pytest.mark.slow
def test_corrupt_cell_and_cache_files_are_set_aside_and_rebuilt(small_run, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(small_run, out)
    (out / "summary.json").unlink()  # else the deleted cells are restored from it instead of recomputed
    cells = sorted((out / "cells").glob("*.json"))
    good = json.loads(cells[0].read_text())
    cells[0].write_text('{"cell": {"truncated')
    cells[1].write_text(json.dumps({**json.loads(cells[1].read_text()), "success": 7.0}))
    model = sorted((out / "cache" / "models").rglob("*.safetensors"))[0]
    model.write_bytes(model.read_bytes()[:300])
    for cell in cells:  # every cell needs its model again
        if "reactive" in cell.name or "oracle" in cell.name or "deliberative" in cell.name:
            cell.unlink(missing_ok=True)
    result = _run(out, *SMALL, "--workers", "1")
    assert result.returncode == 0, result.stderr[-2000:]
    assert str(model) in result.stderr and "moved to" in result.stderr
    assert len(list((out / "corrupt").iterdir())) >= 1
    assert json.loads(cells[0].read_text())["success"] == good["success"]
    # the report path also sets a corrupt cell aside instead of crashing
    cells[0].write_text("not json")
    report = _run(out, *SMALL, "--report-only")
    assert report.returncode == 0 and str(cells[0]) in report.stderr


# 3. The report uses exactly the profile's cells and says when the folder holds others.
@pytest.mark.slow
def test_report_does_not_mix_configurations(small_run, tmp_path):
    out = tmp_path / "mixed"
    shutil.copytree(small_run, out)
    result = _run(out, *SMALL, "--episodes", "3", "--workers", "1")
    assert result.returncode == 0, result.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert {c["n_episodes"] for c in summary["cells"]} == {3}
    assert "belong to other configurations" in result.stdout
    again = _run(out, *SMALL, "--report-only")
    assert {c["n_episodes"] for c in json.loads((out / "summary.json").read_text())["cells"]} == {2}, again.stderr


# 4. Every bad flag is one line, exit status 2, before any work.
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
    out = tmp_path / "never"
    result = _run(out, *SMALL, *flags, timeout=60)
    assert result.returncode == 2
    assert message in result.stderr and "Traceback" not in result.stderr
    assert not (out / "cells").exists(), "no work started"


def test_several_bad_flags_are_all_reported(tmp_path):
    result = _run(tmp_path / "never", "--episodes", "0", "--demos", "-1", "--arms", "x", timeout=60)
    errors = [line for line in result.stderr.splitlines() if line.startswith("error: ")]
    assert result.returncode == 2 and len(errors) == 3, result.stderr


def test_bad_output_folders_and_empty_report_only(tmp_path):
    a_file = tmp_path / "file"
    a_file.write_text("")
    result = _run(a_file, *SMALL, timeout=60)
    assert result.returncode == 2 and "is a file, not a folder" in result.stderr
    result = _run(Path("/proc/seqreach-cannot-write-here"), *SMALL, timeout=60)
    assert result.returncode == 2 and "cannot write to" in result.stderr
    result = _run(tmp_path / "missing", "--report-only", timeout=60)
    assert result.returncode == 2 and "holds no cells and no summary.json" in result.stderr


# 5. Two runs on one folder share the work: every cell is computed once.
@pytest.mark.slow
def test_concurrent_runs_share_cells(tmp_path):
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


# 6. Outputs are written atomically (a rename) and honour the umask.
def test_outputs_are_renamed_into_place_with_umask_permissions(small_run):
    before = {name: (small_run / name).stat().st_ino for name in ("tables.md", "gate.md", "summary.json")}
    result = _run(small_run, *SMALL, "--report-only")
    assert result.returncode == 0
    mask = os.umask(0)
    os.umask(mask)
    for path in [*(small_run / n for n in before), *(small_run / "cells").glob("*.json"), small_run / "fig1a.png"]:
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask, path
    assert all((small_run / n).stat().st_ino != ino for n, ino in before.items()), "rewritten in place, not renamed"
    assert not list(small_run.rglob("*.tmp")) and not list(small_run.rglob("*.lock"))


# 7. Demo files: every malformed file is a DemoFormatError naming the path and the problem.
@pytest.fixture(scope="module")
def demo_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "demos.npz"
    save_demos(
        collect_demos(env_id("panda", 2, "AgentPointer"), 2, seed=0), path, key=env_id("panda", 2, "AgentPointer")
    )
    return path


def _rewrite(src: Path, dst: Path, change) -> Path:
    with zipfile.ZipFile(src) as archive:
        members = {info.filename: archive.read(info) for info in archive.infolist()}
    members = change(members)
    with zipfile.ZipFile(dst, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return dst


def _npy(array: np.ndarray) -> bytes:
    import io

    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()


def _meta(value) -> bytes:
    return _npy(np.frombuffer(json.dumps(value).encode(), dtype=np.uint8))


@pytest.mark.parametrize(
    "case, message",
    [
        ("flipped byte", "not a readable SeqReach demo file"),
        ("meta is a list", "meta must be a JSON object"),
        ("meta without env_id", "no env_id"),
        ("short info column", "info column 'agent_pointer' must be"),
        ("huge declared shape", "declares shape"),
        ("nan action", "NaN or inf"),
        ("missing group", "meta says 2 trajectories"),
    ],
)
def test_malformed_demo_files_raise_demo_format_error(demo_file, tmp_path, case, message):
    bad = tmp_path / "bad.npz"
    if case == "flipped byte":
        data = bytearray(demo_file.read_bytes())
        with zipfile.ZipFile(demo_file) as archive:
            info = archive.getinfo("0/acts.npy")
        data[info.header_offset + 30 + len(info.filename) + 20] ^= 0xFF
        bad.write_bytes(bytes(data))
    else:

        def change(m):
            if case == "meta is a list":
                m["meta.npy"] = _meta([1, 2])
            elif case == "meta without env_id":
                m["meta.npy"] = _meta({"format": 1, "n_trajectories": 2})
            elif case == "short info column":
                m["0/info/agent_pointer.npy"] = _npy(np.zeros(3, dtype=np.int64))
            elif case == "huge declared shape":
                header = _npy(np.zeros((10, 17), np.float32))
                m["0/acts.npy"] = header.replace(b"(10, 17)", b"(100000000, 17)")
            elif case == "nan action":
                acts = np.load(__import__("io").BytesIO(m["1/acts.npy"]))
                acts[3, 2] = np.nan
                m["1/acts.npy"] = _npy(acts)
            elif case == "missing group":
                m = {k: v for k, v in m.items() if not k.startswith("1/")}
            return m

        _rewrite(demo_file, bad, change)
    start = time.perf_counter()
    with pytest.raises(DemoFormatError, match=message) as info:
        load_demos(bad)
    assert str(bad) in str(info.value) and time.perf_counter() - start < 5


def test_nan_demos_given_in_memory_are_refused_before_training():
    from seqreach_gym.errors import DemoMismatchError

    demos = collect_demos(env_id("panda", 1, "NoHint"), 1, seed=0)
    demos[0].acts[2, 0] = np.nan
    with pytest.raises(DemoMismatchError, match="NaN"):
        train_bc(env_id("panda", 1, "NoHint"), demos, seed=0, config=AgentConfig(n_epochs=1, min_gradient_steps=0))


# 8. Checkpoints: crafted headers and flipped tensor bits are CheckpointErrors, checked before building.
@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ckpt")
    name = env_id("panda", 1, "NoHint")
    demos = collect_demos(name, 2, seed=0)
    save(
        train_bc(name, demos, seed=0, config=AgentConfig(n_epochs=1, min_gradient_steps=0)), folder / "flat.safetensors"
    )
    save(train_recurrent_bc(name, demos, hidden_size=8, epochs=1, seed=0), folder / "gru.safetensors")
    return folder


def _edit(src: Path, dst: Path, change_meta=None, change_tensors=None) -> Path:
    from safetensors import safe_open

    with safe_open(str(src), framework="pt") as f:
        meta = json.loads(f.metadata()["seqreach"])
    tensors = load_file(str(src))
    meta = change_meta(meta) if change_meta else meta
    tensors = change_tensors(tensors) if change_tensors else tensors
    save_file(tensors, str(dst), metadata={"seqreach": json.dumps(meta)})
    return dst


@pytest.mark.parametrize(
    "source, change, message",
    [
        ("flat", lambda m: [m], "must be a JSON object"),
        ("flat", lambda m: {k: v for k, v in m.items() if k != "env_id"}, "no env_id"),
        ("flat", lambda m: {**m, "env_id": "SeqReach-panda-K1-v0"}, "bare task"),
        ("flat", lambda m: {**m, "env_id": "SeqReach-panda-K1-Bogus-v0"}, "known wrappers"),
        ("flat", lambda m: {k: v for k, v in m.items() if k != "config"}, "config must be a JSON object"),
        ("flat", lambda m: {**m, "config": "big"}, "config must be a JSON object"),
        ("flat", lambda m: {**m, "config": {**m["config"], "encoder_dim": 10**9}}, "layer sizes must be ints"),
        ("flat", lambda m: {**m, "config": {**m["config"], "encoder_dim": 300}}, "do not fit"),
        ("flat", lambda m: {**m, "kind": "skill"}, "cannot act in view"),
        ("gru", lambda m: {**m, "hidden_size": -1}, "hidden_size must be an int"),
        ("gru", lambda m: {**m, "hidden_size": 9}, "do not fit"),
        ("gru", lambda m: {**m, "cell": "rnn"}, "known cells"),
    ],
)
def test_crafted_checkpoint_headers_are_refused(checkpoints, tmp_path, source, change, message):
    bad = _edit(checkpoints / f"{source}.safetensors", tmp_path / "bad.safetensors", change_meta=change)
    start = time.perf_counter()
    with pytest.raises(CheckpointError, match=message):
        load(bad)
    assert time.perf_counter() - start < 10


def test_flipped_tensor_bits_fail_the_checksum(checkpoints, tmp_path):
    def flip(tensors):
        weight = tensors["action_net.weight"].clone()
        weight.view(th.int32)[0, 0] ^= 1
        return {**tensors, "action_net.weight": weight}

    bad = _edit(checkpoints / "flat.safetensors", tmp_path / "flipped.safetensors", change_tensors=flip)
    with pytest.raises(CheckpointError, match="checksum"):
        load(bad)
    load(checkpoints / "flat.safetensors")  # the original still loads


# 9. Env arguments and the episode lifecycle.
@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"success_threshold": float("nan")}, "success_threshold must be a finite number > 0"),
        ({"max_joint_delta": -1}, "max_joint_delta must be a finite number > 0"),
        ({"control_dt": 0}, "control_dt must be a finite number > 0"),
        ({"reset_noise_scale": float("inf")}, "reset_noise_scale"),
        ({"min_separation": -0.1}, "min_separation"),
    ],
)
def test_bad_env_arguments_are_refused(kwargs, message):
    with pytest.raises(InvalidArgumentError, match=message):
        SeqReachEnv("panda", 1, **kwargs)


def test_depth_is_bounded_and_options_must_be_a_dict():
    with pytest.raises(InvalidDepthError, match="<= 64"):
        SeqReachEnv("panda", 10**6)
    with pytest.raises(InvalidDepthError):
        SeqReachEnv("panda", 10**12)
    env = SeqReachEnv("panda", 1)
    with pytest.raises(InvalidArgumentError, match="options must be a dict"):
        env.reset(seed=0, options=[1])


def test_stepping_before_reset_or_past_the_end_raises():
    env = gym.make(env_id("panda", 1))
    with pytest.raises(ResetNeededError, match="before the first reset"):
        env.unwrapped.step(np.zeros(7, np.float32))
    from policies import DLSExpert

    obs, _ = env.reset(seed=0)
    expert = DLSExpert(env)
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(expert.predict(obs)[0])
    assert terminated and info["is_success"]
    with pytest.raises(ResetNeededError, match="after the episode ended"):
        env.unwrapped.step(np.zeros(7, np.float32))
    env.reset(seed=1)
    env.step(np.zeros(7, np.float32))  # a reset starts a new episode


# 10. Model loading names the arm and where it looked.
@pytest.fixture
def panda_copy(tmp_path, monkeypatch):
    from seqreach_gym import models

    root = tmp_path / "menagerie"
    shutil.copytree(SHARED / "franka_emika_panda", root / "franka_emika_panda")
    monkeypatch.setenv("MENAGERIE_ROOT", str(root))
    models.load_arm_model.cache_clear()
    yield root / "franka_emika_panda"
    models.load_arm_model.cache_clear()


def test_a_missing_mesh_names_the_arm_and_menagerie_root(panda_copy):
    from seqreach_gym import models

    (panda_copy / "assets" / "link1.obj").unlink()
    with pytest.raises(ModelNotFoundError, match=r"arm 'panda'.*MENAGERIE_ROOT=.*link1.obj"):
        models.load_arm_model("panda")


def test_a_renamed_joint_names_the_arm_and_the_joint(panda_copy):
    from seqreach_gym import models

    xml = panda_copy / "panda_nohand.xml"
    xml.write_text(xml.read_text().replace('"joint3"', '"elbow"'))
    with pytest.raises(ModelCompileError, match=r"arm 'panda'.*no joint 'joint3'"):
        models.load_arm_model("panda")


# 11. A rendered env copies and pickles.
def test_rendered_env_deepcopies_and_pickles_without_noise(capfd):
    env = SeqReachEnv("panda", 2, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    for clone in (copy.deepcopy(env), pickle.loads(pickle.dumps(env))):
        np.testing.assert_array_equal(clone.data.qpos, env.data.qpos)
        np.testing.assert_array_equal(clone.render(), frame)
        clone.close()
    env.close()
    assert "Traceback" not in capfd.readouterr().err


# 12. evaluate() checks fit before building envs, and caps the side-by-side batch.
def test_evaluate_checks_the_agent_before_building_envs(monkeypatch):
    name = env_id("panda", 1, "NoHint")
    agent = train_bc(name, collect_demos(name, 2, seed=0), seed=0, config=AgentConfig(n_epochs=1, min_gradient_steps=0))
    built = []
    real_take = evaluation_module.ENV_POOL.take_batch
    monkeypatch.setattr(
        evaluation_module.ENV_POOL, "take_batch", lambda key, kwargs, n: built.append(key) or real_take(key, kwargs, n)
    )
    with pytest.raises(AgentEnvMismatchError):
        evaluate(agent, env_id("panda", 2, "NoHint"), n_episodes=500, seed=0)
    assert built == []


def test_an_expert_instance_is_refused_by_evaluate_with_the_way_that_works():
    import gymnasium as gym

    from policies.expert import DLSExpert

    bound = DLSExpert(gym.make(env_id("panda", 1)))
    with pytest.raises(AgentEnvMismatchError, match=r"pass the class, evaluate\(DLSExpert, key"):
        evaluate(bound, env_id("panda", 1), n_episodes=2, seed=0)
    assert evaluate(DLSExpert, env_id("panda", 1), n_episodes=2, seed=0).success_rate == 1.0


def test_evaluate_runs_large_counts_in_capped_batches_with_the_same_seeds(monkeypatch):
    name = env_id("kinova_gen3", 1, "Hint")
    agent = train_bc(name, collect_demos(name, 3, seed=0), seed=0, config=AgentConfig(n_epochs=2, min_gradient_steps=0))
    whole = evaluate(agent, name, n_episodes=10, seed=50)
    monkeypatch.setattr(evaluation_module, "MAX_SIDE_BY_SIDE", 3)
    taken = []
    real_take = evaluation_module.ENV_POOL.take_batch
    monkeypatch.setattr(
        evaluation_module.ENV_POOL, "take_batch", lambda key, kwargs, n: taken.append(n) or real_take(key, kwargs, n)
    )
    batched = evaluate(agent, name, n_episodes=10, seed=50)
    assert taken == [3, 3, 3, 1]
    np.testing.assert_array_equal(whole.lengths, batched.lengths)
    np.testing.assert_array_equal(whole.success, batched.success)


# Headless rendering (issue 18): a clear error, and the env checker passes.
def test_human_render_without_a_display_fails_politely_and_check_env_passes():
    code = (
        "import gymnasium as gym\n"
        "from gymnasium.utils.env_checker import check_env\n"
        "from seqreach_gym.errors import RenderUnavailableError\n"
        "try:\n"
        "    gym.make('SeqReach-panda-K1-v0', render_mode='human')\n"
        "except RenderUnavailableError as e:\n"
        "    assert 'rgb_array' in str(e)\n"
        "else:\n"
        "    raise SystemExit('no error')\n"
        "env = gym.make('SeqReach-panda-K1-v0')\n"
        "assert env.metadata['render_modes'] == ['rgb_array']\n"
        "check_env(env.unwrapped)\n"
        "print('ok')\n"
    )
    environ = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environ, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip().endswith("ok")


# ---------------------------------------------------------------- round two: D1..D27 of the second red-team pass


def _bounded(code: str, *, memory_gb: float = 2.0, timeout: float = 60) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter whose address space and wall time are capped (a regression cannot hang
    or OOM)."""
    limit = int(memory_gb * 2**30)
    preamble = f"import resource; resource.setrlimit(resource.RLIMIT_AS, ({limit}, {limit}))\n"
    return subprocess.run(
        [sys.executable, "-c", preamble + code],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
        env={**os.environ, "SEQREACH_PROGRESS": "0"},
    )


@pytest.mark.parametrize("loader", ["policies.demos:load_demos", "policies.checkpoints:load"])
@pytest.mark.parametrize("special", ["/dev/zero", "fifo"])
def test_d1_d14_loaders_refuse_what_is_not_a_regular_file_at_once(tmp_path, loader, special):
    path = special
    if special == "fifo":
        path = str(tmp_path / "fifo")
        os.mkfifo(path)
    module, name = loader.split(":")
    code = (
        f"from {module} import {name}\nfrom seqreach_gym.errors import SeqReachError\n"
        f"try:\n    {name}({path!r})\nexcept SeqReachError as exc:\n    print(type(exc).__name__, exc)\n"
    )
    result = _bounded(code, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "not a regular file" in result.stdout and ("a device" in result.stdout or "a FIFO" in result.stdout), (
        result.stdout
    )


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"trunk_sizes": ()}, "trunk_sizes must hold at least one layer"),
        ({"trunk_sizes": (8,) * 17}, "18 layers together; at most 16"),
        ({"encoder_dim": 9000}, r"encoder_dim must be an int in 1..8192, got 9000"),
        ({"batch_size": 0}, "batch_size must be an int >= 1, got 0"),
        ({"batch_size": -1}, "batch_size must be an int >= 1, got -1"),
        ({"n_epochs": -5}, "n_epochs must be an int >= 0, got -5"),
        ({"learning_rate": float("nan")}, "learning_rate must be a finite number > 0"),
    ],
)
def test_d8_d9_agent_config_refuses_what_training_or_load_cannot_use(kwargs, message):
    with pytest.raises(InvalidArgumentError, match=message):
        AgentConfig(**kwargs)


@pytest.mark.parametrize(
    "env_id, depth",
    [
        ("SeqReach-panda-v0", 0),
        ("SeqReach-panda-v0", False),
        ("SeqReach-panda-NoHint-v0", 0),
        ("SeqReach-panda-K3-NoHint-v0", 0),
    ],
)
def test_d10_a_depth_of_zero_or_false_is_an_error_naming_it(env_id, depth):
    with pytest.raises(InvalidDepthError, match=f"got {depth!r}"):
        gym.make(env_id, depth=depth)


class _OneAction:
    """A policy that answers a batch with a single unbatched action."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(7, dtype=np.float32), None


def test_d24_an_unbatched_action_is_taken_for_one_episode_and_explained_for_more():
    assert evaluate(_OneAction(), "SeqReach-panda-K1-NoHint-v0", seed=0, n_episodes=1).n_episodes == 1
    with pytest.raises(
        InvalidActionError, match=r"predict got a batch of 2 observations and must return 2 actions of shape \(7,\)"
    ):
        evaluate(_OneAction(), "SeqReach-panda-K1-NoHint-v0", seed=0, n_episodes=2)


@pytest.mark.parametrize(
    "call, message",
    [
        (
            lambda: evaluate(object(), "SeqReach-panda-K1-NoHint-v0", seed=0, n_episodes=1),
            "agent must answer SB3's predict",
        ),
        (lambda: evaluate(None, "SeqReach-panda-K1-NoHint-v0", seed=0, n_episodes=1), "got NoneType"),
        (
            lambda: evaluate(_OneAction(), "SeqReach-panda-K1-NoHint-v0", seed=None, n_episodes=1),
            "seed must be an int >= 0, got None",
        ),
        (
            lambda: evaluate(_OneAction(), "SeqReach-panda-K1-NoHint-v0", seed="0", n_episodes=1),
            "seed must be an int >= 0, got '0'",
        ),
        (lambda: train_bc("SeqReach-panda-K1-NoHint-v0", [], seed=None), "seed must be an int >= 0, got None"),
        (
            lambda: train_bc("SeqReach-panda-K1-NoHint-v0", [], seed=0, config={}),
            "config must be a policies.AgentConfig",
        ),
        (lambda: train_bc("SeqReach-panda-K1-NoHint-v0", None, seed=0), "demos must be a list of imitation Trajectory"),
        (
            lambda: train_recurrent_bc("SeqReach-panda-K1-NoHint-v0", [], seed=None),
            "seed must be an int >= 0, got None",
        ),
        (
            lambda: transfer(None, "SeqReach-panda-K1-NoHint-v0", [], seed=0),
            "transfer needs a BCAgent or DeliberativeAgent",
        ),
        (lambda: collect_demos("SeqReach-panda-K1-NoHint-v0", 1, seed=None), "seed must be an int >= 0, got None"),
    ],
    ids=[
        "evaluate-object",
        "evaluate-None",
        "evaluate-seed-None",
        "evaluate-seed-str",
        "train_bc-seed",
        "train_bc-config",
        "train_bc-demos",
        "recurrent-seed",
        "transfer-None",
        "collect-seed",
    ],
)
def test_d17_d25_bad_arguments_are_typed_errors_naming_them(call, message):
    with pytest.raises(InvalidArgumentError, match=message):
        call()


def test_d19_a_cut_model_file_is_a_compile_error_not_a_missing_one(panda_copy):
    from seqreach_gym import models

    xml = panda_copy / "panda_nohand.xml"
    xml.write_bytes(xml.read_bytes()[:700])
    with pytest.raises(ModelCompileError, match=r"panda_nohand.xml is there but does not parse"):
        models.load_arm_model("panda")


@pytest.mark.parametrize(
    "env_id, kwargs, error, message",
    [
        ("SeqReach-panda-K2-AgentPointer-v0", {"plan_depth": "2"}, "PlanMismatchError", "plan_depth must be an int"),
        (
            "SeqReach-panda-K2-Token-v0",
            {"magnitude_edges": "abc"},
            "CodebookError",
            "magnitude_edges must be two increasing",
        ),
    ],
)
def test_d18_view_arguments_of_the_wrong_type_name_themselves(env_id, kwargs, error, message):
    from seqreach_gym import errors

    with pytest.raises(getattr(errors, error), match=message):
        gym.make(env_id, **kwargs)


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


def test_d21_a_worker_stopped_early_in_its_start_still_dies_with_the_main_process(tmp_path):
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
        time.sleep(1.5)  # still importing torch and the runner: the old initializer set PDEATHSIG only after that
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


def test_d11_a_closed_rendered_env_frees_its_viewer_without_a_garbage_collection():
    import gc
    import weakref

    env = gym.make("SeqReach-panda-K1-v0", render_mode="rgb_array")
    env.reset(seed=0)
    assert env.render().shape[-1] == 3
    viewer = weakref.ref(env.unwrapped._renderer._get_viewer("rgb_array"))
    gc.disable()
    try:
        env.close()
        del env
        assert viewer() is None, "the viewer is kept alive by a reference cycle"
    finally:
        gc.enable()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"max_joint_delta": 1e6}, r"max_joint_delta must be a finite number > 0 and <= 0.5"),
        ({"control_dt": 200}, r"control_dt must be a finite number > 0 and <= 1.0"),
        ({"control_dt": 1e-9}, r"control_dt must be at least the model's physics timestep \(0.002 s"),
    ],
)
def test_d15_control_parameters_are_bounded(kwargs, message):
    with pytest.raises(InvalidArgumentError, match=message):
        gym.make("SeqReach-panda-K1-v0", **kwargs)


@pytest.mark.parametrize(
    "change",
    [
        lambda m: {**m, "env_id": m["env_id"].replace("panda", "kinova_gen3")},
        lambda m: {**m, "config": {**m["config"], "activation": "tanh"}},
    ],
    ids=["env_id", "activation"],
)
def test_d16_an_edited_header_fails_the_checksum(checkpoints, tmp_path, change):
    bad = _edit(checkpoints / "flat.safetensors", tmp_path / "bad.safetensors", change_meta=change)
    with pytest.raises(CheckpointError, match="do not match their checksum"):
        load(bad)


def test_d16_a_version_1_checkpoint_with_its_tensor_checksum_still_loads(checkpoints, tmp_path):
    from policies.checkpoints import tensor_digest

    old = _edit(
        checkpoints / "flat.safetensors",
        tmp_path / "v1.safetensors",
        change_meta=lambda m: {
            **m,
            "version": 1,
            "sha256": tensor_digest(load_file(str(checkpoints / "flat.safetensors"))),
        },
    )
    assert load(old).key == load(checkpoints / "flat.safetensors").key


@pytest.mark.parametrize("where", ["low byte", "last byte", "cut short"])
def test_d7_a_damaged_resume_point_is_discarded_and_the_training_starts_again(tmp_path, capfd, where):
    from policies.resume import ResumePoint

    module = th.nn.Linear(3, 2)
    optimizer = th.optim.Adam(module.parameters())
    point = ResumePoint(tmp_path / "point.pt", {"trainer": "test"}, every_s=0)
    point.save(4, module, optimizer, th.Generator().get_state())
    assert point.restore(th.nn.Linear(3, 2), th.optim.Adam(th.nn.Linear(3, 2).parameters()))[0] == 4
    data = bytearray((tmp_path / "point.pt").read_bytes())
    if where == "cut short":
        data = data[: len(data) // 2]
    else:
        i = len(data) // 2 if where == "low byte" else len(data) - 1
        data[i] ^= 0x01
    (tmp_path / "point.pt").write_bytes(bytes(data))
    assert point.restore(th.nn.Linear(3, 2), th.optim.Adam(th.nn.Linear(3, 2).parameters())) is None
    assert "fails its checksum" in capfd.readouterr().err


def _cells_of(out: Path) -> dict[str, float]:
    return {p.name: json.loads(p.read_text())["success"] for p in sorted((out / "cells").glob("*.json"))}


@pytest.mark.slow
def test_d5_demos_of_another_arm_under_a_tasks_cache_name_are_set_aside_and_rebuilt(small_run, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(small_run, out)
    (out / "summary.json").unlink()
    before = _cells_of(out)
    panda = out / "cache" / "demos" / "near_home" / "SeqReach-panda-K1-v0-n2-s0.npz"
    kinova = "SeqReach-kinova_gen3-K1-v0"
    save_demos(collect_demos(kinova, 2, seed=0), panda, key=kinova)
    for done in (
        *(out / "cells").glob("*K1*.json"),
        *(out / "cache" / "models").rglob("*K1*"),
    ):  # so demos are read again
        done.unlink()
    result = _run(out, *SMALL, "--workers", "1")
    assert result.returncode == 0, result.stderr[-2000:]
    assert f"holds demonstrations of {kinova}, not of SeqReach-panda-K1-v0" in result.stderr
    assert _cells_of(out) == before  # rebuilt from panda's own stream


@pytest.mark.slow
def test_d6_a_model_of_another_view_under_a_models_cache_name_is_set_aside_and_rebuilt(small_run, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(small_run, out)
    (out / "summary.json").unlink()
    before = _cells_of(out)
    models = out / "cache" / "models"
    nohint = next(models.rglob("bc-near_home-NoHint-panda-K1-*.safetensors"))  # under the math path's folder
    pointer = next(models.rglob("bc-near_home-AgentPointer-panda-K1-*.safetensors"))
    shutil.copy(nohint, pointer)
    for cell in (out / "cells").glob("*deliberative*K1*.json"):
        cell.unlink()
    result = _run(out, *SMALL, "--workers", "1")
    assert result.returncode == 0, result.stderr[-2000:]
    assert "holds an agent for SeqReach-panda-K1-NoHint-v0, not for SeqReach-panda-K1-AgentPointer-v0" in result.stderr
    assert _cells_of(out) == before


def test_d3_bad_records_of_an_only_summary_are_named_and_the_summary_kept(small_run, tmp_path):
    out = tmp_path / "only-summary"
    out.mkdir()
    summary = json.loads((small_run / "summary.json").read_text())
    for record, value in zip(summary["cells"][:3], (float("nan"), "0.5", 1.5), strict=True):
        record["success"] = value
    original = json.dumps(summary)
    (out / "summary.json").write_text(original)
    result = _run(out, *SMALL, "--report-only")
    assert result.returncode == 0, result.stderr[-2000:]
    assert "3 of its records are not finished cells" in result.stderr
    assert all(r["key"] in result.stderr for r in summary["cells"][:3])
    kept = list((out / "corrupt").glob("summary.json.*"))
    assert len(kept) == 1 and kept[0].read_text() == original


def test_d3_an_unreadable_summary_is_kept_before_the_report_rewrites_it(small_run, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(small_run, out)
    (out / "summary.json").write_text('{"cells": [ truncated')
    result = _run(out, *SMALL, "--report-only")
    assert result.returncode == 0 and "it is unreadable" in result.stderr
    assert [p.read_text() for p in (out / "corrupt").glob("summary.json.*")] == ['{"cells": [ truncated']


@pytest.mark.slow
def test_d4_cells_whose_report_fields_are_malformed_are_set_aside_and_recomputed(small_run, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(small_run, out)
    (out / "summary.json").unlink()
    before = _cells_of(out)
    with_train = [p for p in sorted((out / "cells").glob("*.json")) if "train" in json.loads(p.read_text())]
    bad = {
        with_train[0]: ("episodes", {}),
        with_train[1]: ("train", "x"),
        with_train[2]: ("episodes", {"lengths": [1], "subgoals_reached": "a"}),
    }
    for cell, (field, value) in bad.items():
        cell.write_text(json.dumps({**json.loads(cell.read_text()), field: value}))
    result = _run(out, *SMALL, "--workers", "1")
    assert result.returncode == 0, result.stderr[-2000:]
    assert all(str(cell) in result.stderr for cell in bad) and result.stderr.count("moved to") >= 3
    assert _cells_of(out) == before


def test_d2_an_unreachable_ray_address_is_one_line_within_seconds(tmp_path):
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


@pytest.mark.parametrize("gl, expected", [(None, "(480, 480, 3)"), ("glfw", "RenderUnavailableError")])
def test_d26_headless_rendering_defaults_to_egl_or_says_what_to_set(gl, expected):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    if gl:
        env["MUJOCO_GL"] = gl
    code = (
        "import gymnasium as gym\nfrom seqreach_gym.errors import RenderUnavailableError\n"
        "env = gym.make('SeqReach-panda-K1-v0', render_mode='rgb_array'); env.reset(seed=0)\n"
        "try:\n    print(env.render().shape)\nexcept RenderUnavailableError as exc:\n    "
        "print('RenderUnavailableError', exc)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120, cwd=ROOT
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert expected in result.stdout, result.stdout
    if gl:
        assert "set MUJOCO_GL=egl" in result.stdout
