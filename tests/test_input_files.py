"""Files we read (demos, checkpoints, resume points, robot models): each malformed one is a typed error naming it.

Each test keeps the number of the defect it pins in its docstring (round one: 1-12, round two: D1-D27)."""

import json
import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch as th
from runs import ROOT, SHARED
from safetensors.torch import load_file, save_file

from policies import AgentConfig, collect_demos, load, save, save_demos, train_bc, train_recurrent_bc
from policies.demos import load_demos
from seqreach_gym import env_id
from seqreach_gym.errors import (
    CheckpointError,
    DemoFormatError,
    ModelCompileError,
    ModelNotFoundError,
)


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
    """Round one, 7: demo files: every malformed file is a DemoFormatError naming the path and the problem."""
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
    """Round one, 7: demo files: every malformed file is a DemoFormatError naming the path and the problem."""
    from seqreach_gym.errors import DemoMismatchError

    demos = collect_demos(env_id("panda", 1, "NoHint"), 1, seed=0)
    demos[0].acts[2, 0] = np.nan
    with pytest.raises(DemoMismatchError, match="NaN"):
        train_bc(env_id("panda", 1, "NoHint"), demos, seed=0, config=AgentConfig(n_epochs=1, min_gradient_steps=0))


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
    """Round one, 8: checkpoints: crafted headers and flipped tensor bits are CheckpointErrors, checked before
    building."""
    bad = _edit(checkpoints / f"{source}.safetensors", tmp_path / "bad.safetensors", change_meta=change)
    start = time.perf_counter()
    with pytest.raises(CheckpointError, match=message):
        load(bad)
    assert time.perf_counter() - start < 10


def test_flipped_tensor_bits_fail_the_checksum(checkpoints, tmp_path):
    """Round one, 8: checkpoints: crafted headers and flipped tensor bits are CheckpointErrors, checked before
    building."""

    def flip(tensors):
        weight = tensors["action_net.weight"].clone()
        weight.view(th.int32)[0, 0] ^= 1
        return {**tensors, "action_net.weight": weight}

    bad = _edit(checkpoints / "flat.safetensors", tmp_path / "flipped.safetensors", change_tensors=flip)
    with pytest.raises(CheckpointError, match="checksum"):
        load(bad)
    load(checkpoints / "flat.safetensors")  # the original still loads


@pytest.mark.parametrize(
    "change",
    [
        lambda m: {**m, "env_id": m["env_id"].replace("panda", "kinova_gen3")},
        lambda m: {**m, "config": {**m["config"], "activation": "tanh"}},
    ],
    ids=["env_id", "activation"],
)
def test_d16_an_edited_header_fails_the_checksum(checkpoints, tmp_path, change):
    """Round two, D16."""
    bad = _edit(checkpoints / "flat.safetensors", tmp_path / "bad.safetensors", change_meta=change)
    with pytest.raises(CheckpointError, match="do not match their checksum"):
        load(bad)


def test_d16_a_version_1_checkpoint_with_its_tensor_checksum_still_loads(checkpoints, tmp_path):
    """Round two, D16."""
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
    """Round two, D7."""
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
    """Round two, D1, D14."""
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
    """Round one, 10: model loading names the arm and where it looked."""
    from seqreach_gym import models

    (panda_copy / "assets" / "link1.obj").unlink()
    with pytest.raises(ModelNotFoundError, match=r"arm 'panda'.*MENAGERIE_ROOT=.*link1.obj"):
        models.load_arm_model("panda")


def test_a_renamed_joint_names_the_arm_and_the_joint(panda_copy):
    """Round one, 10: model loading names the arm and where it looked."""
    from seqreach_gym import models

    xml = panda_copy / "panda_nohand.xml"
    xml.write_text(xml.read_text().replace('"joint3"', '"elbow"'))
    with pytest.raises(ModelCompileError, match=r"arm 'panda'.*no joint 'joint3'"):
        models.load_arm_model("panda")


def test_d19_a_cut_model_file_is_a_compile_error_not_a_missing_one(panda_copy):
    """Round two, D19."""
    from seqreach_gym import models

    xml = panda_copy / "panda_nohand.xml"
    xml.write_bytes(xml.read_bytes()[:700])
    with pytest.raises(ModelCompileError, match=r"panda_nohand.xml is there but does not parse"):
        models.load_arm_model("panda")
