"""Saving and loading agents without pickle: safetensors weights, JSON metadata, atomic writes.

One ``.safetensors`` file per agent: the state dict as tensors and, in the
file's metadata header, what the agent is (kind, view it acts in, shape) and a
SHA-256 of the tensor data. The kind picks the class from :data:`AGENT_KINDS`
(a registry of ``module:Class`` entry points, as Gymnasium registers envs, so this
module imports no agent class and every agent module may import it), which
rebuilds the agent from that metadata
(:meth:`~policies.agents.Agent.from_checkpoint`); loading never executes code
from the file, and spaces are rebuilt from the task key.

Loading checks, in order and before allocating any weights: the header is
ours and well formed; the agent the header describes, built on torch's
``meta`` device (no memory), has exactly the stored tensor names and shapes;
the tensor data matches its checksum. Any failure is a :class:`CheckpointError`
naming the file and the problem.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
from pathlib import Path

import torch as th
from safetensors import SafetensorError, safe_open
from safetensors.torch import load_file, save_file

from policies.config import MAX_LAYERS, MAX_WIDTH, RECURRENT_CELL_NAMES
from policies.io import atomic_path, regular_file_problem
from seqreach_gym.arms import ARMS
from seqreach_gym.errors import CheckpointError, InvalidTypeError, SeqReachError
from seqreach_gym.keys import TaskKey
from seqreach_gym.registration import make
from wrappers.table import get_wrapper_spec

FORMAT = "seqreach-agent"
FORMAT_VERSION = 2  # 2: the checksum covers the header as well as the tensors (1: the tensors alone, still read)
READ_VERSIONS = (1, 2)
AGENT_KINDS: dict[str, str] = {
    "flat": "policies.agents:BCAgent",
    "skill": "policies.agents:BCAgent",
    "deliberative": "policies.agents:DeliberativeAgent",
    "recurrent": "policies.recurrent:RecurrentAgent",
    "graph_skill": "policies.bodygeneral:GraphReachSkill",
}


def agent_class(kind: str) -> type:
    """The class :data:`AGENT_KINDS` registers for ``kind``, imported on first use."""
    module, _, name = AGENT_KINDS[kind].partition(":")
    return getattr(importlib.import_module(module), name)


def tensor_digest(tensors: dict[str, th.Tensor]) -> str:
    """SHA-256 over the tensors' names, dtypes, shapes and bytes, in name order."""
    digest = hashlib.sha256()
    for name in sorted(tensors):
        t = tensors[name].detach().contiguous().cpu()
        digest.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        digest.update(t.reshape(-1).view(th.uint8).numpy().tobytes())
    return digest.hexdigest()


def checkpoint_digest(meta: dict, tensors: dict[str, th.Tensor]) -> str:
    """SHA-256 over the header (every field but ``sha256``, as canonical JSON) and :func:`tensor_digest`, so
    neither can be edited without the other: a header retargeted to another arm fails it."""
    header = json.dumps({k: v for k, v in meta.items() if k != "sha256"}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(header.encode() + b"|" + tensor_digest(tensors).encode()).hexdigest()


def save(agent, path: str | os.PathLike) -> Path:
    """Write ``agent`` to ``path`` atomically (temp file in the same folder, then rename)."""
    if getattr(agent, "kind", None) not in AGENT_KINDS or not hasattr(agent, "to_checkpoint"):
        raise InvalidTypeError(f"cannot save a {type(agent).__name__}; savable kinds: {', '.join(AGENT_KINDS)}")
    path = Path(path)
    meta, module = agent.to_checkpoint()
    tensors = {k: v.detach().contiguous().clone() for k, v in module.state_dict().items()}
    meta = {"format": FORMAT, "version": FORMAT_VERSION, **meta}
    meta["sha256"] = checkpoint_digest(meta, tensors)
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata={"seqreach": json.dumps(meta)})
    return path


def _int_in(value: object, low: int, high: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and low <= value <= high


def check_header(meta: object) -> TaskKey:
    """The key of a well-formed checkpoint header; a ValueError says what is wrong with it."""
    if not isinstance(meta, dict):
        raise CheckpointError(f"the header must be a JSON object, got {type(meta).__name__}")
    if meta.get("format") != FORMAT or meta.get("version") not in READ_VERSIONS:
        raise CheckpointError(f"unknown checkpoint format {meta.get('format')!r} v{meta.get('version')!r}")
    kind = meta.get("kind")
    if kind not in AGENT_KINDS:
        raise CheckpointError(f"unknown agent kind {kind!r}; known kinds: {', '.join(AGENT_KINDS)}")
    if not isinstance(meta.get("env_id"), str):
        raise CheckpointError("the header has no env_id string")
    key = TaskKey.parse(meta["env_id"])
    if key.view is None:
        raise CheckpointError(f"env_id {key} is the bare task; an agent acts in an agent view")
    if not isinstance(meta.get("sha256"), str):
        raise CheckpointError("the header has no sha256 of the tensor data")
    if kind == "graph_skill":
        arms = meta.get("source_arms")
        if not isinstance(arms, list) or not arms or any(a not in ARMS for a in arms):
            raise CheckpointError(f"source_arms must be a non-empty list of known arms, got {arms!r}")
        if not _int_in(meta.get("hidden"), 1, MAX_WIDTH) or not _int_in(meta.get("rounds"), 1, MAX_LAYERS):
            raise CheckpointError(f"hidden must be an int in 1..{MAX_WIDTH} and rounds in 1..{MAX_LAYERS}")
        return key
    if kind == "recurrent":
        if meta.get("cell") not in RECURRENT_CELL_NAMES:
            raise CheckpointError(
                f"recurrent cell {meta.get('cell')!r}; known cells: {', '.join(RECURRENT_CELL_NAMES)}"
            )
        if not _int_in(meta.get("hidden_size"), 1, MAX_WIDTH):
            raise CheckpointError(f"hidden_size must be an int in 1..{MAX_WIDTH}, got {meta.get('hidden_size')!r}")
        return key
    config = meta.get("config")
    if not isinstance(config, dict):
        raise CheckpointError(f"config must be a JSON object, got {type(config).__name__}")
    trunk, critic = config.get("trunk_sizes"), config.get("critic_sizes")
    if (
        not isinstance(trunk, list)
        or not isinstance(critic, list)
        or not trunk
        or len(trunk) + len(critic) > MAX_LAYERS
    ):
        raise CheckpointError(
            f"trunk_sizes and critic_sizes must be lists (a non-empty trunk, at most {MAX_LAYERS} layers)"
        )
    widths = [config.get("encoder_dim"), *trunk, *critic]
    if not all(_int_in(w, 1, MAX_WIDTH) for w in widths):
        raise CheckpointError(f"layer sizes must be ints in 1..{MAX_WIDTH}, got {widths}")
    if (kind in ("skill", "deliberative")) != get_wrapper_spec(key.view).plan_driven:
        raise CheckpointError(f"a {kind!r} agent cannot act in view {key.view!r}")
    return key


def _read_header(path: Path) -> tuple[dict, TaskKey, dict[str, tuple[int, ...]]]:
    if (problem := regular_file_problem(path)) is not None:
        raise CheckpointError(f"{path}: {problem}")
    try:
        with safe_open(str(path), framework="pt") as f:
            header = f.metadata() or {}
            shapes = {name: tuple(f.get_slice(name).get_shape()) for name in f.keys()}
        meta = json.loads(header["seqreach"])
    except (SafetensorError, OSError, KeyError, ValueError, RuntimeError) as exc:
        raise CheckpointError(
            f"{path}: not a readable SeqReach agent checkpoint ({type(exc).__name__}: {exc})"
        ) from exc
    try:
        key = check_header(meta)
    except (ValueError, TypeError, SeqReachError) as exc:
        raise CheckpointError(f"{path}: {exc}") from None
    return meta, key, shapes


def _build(meta: dict, env, device: str):
    """The agent the header describes, untrained, on ``device``; torch's global RNG is left as it was."""
    try:
        with th.random.fork_rng(devices=[]), th.device(device):
            agent = agent_class(meta["kind"]).from_checkpoint(meta, env)
    except (TypeError, ValueError, KeyError) as exc:
        raise CheckpointError(f"the header's {meta['kind']} agent cannot be built: {exc}") from exc
    return agent, agent.to_checkpoint()[1]


def load(path: str | os.PathLike, *, kind: str | None = None, arm: str | None = None):
    """The agent saved at ``path``; ``kind``/``arm``, if given, must match what it holds."""
    path = Path(path)
    meta, key, shapes = _read_header(path)
    if kind is not None and meta["kind"] != kind:
        raise CheckpointError(f"{path} holds a {meta['kind']!r} agent, not {kind!r}")
    if arm is not None and key.arm != arm:
        raise CheckpointError(f"{path} holds an agent for arm {key.arm!r}, not {arm!r}")
    env = make(key)
    try:
        _, skeleton = _build(meta, env, "meta")  # shapes only: no memory for what the header declares
        expected = {name: tuple(t.shape) for name, t in skeleton.state_dict().items()}
        if expected != shapes:
            wrong = sorted(set(expected) ^ set(shapes)) or sorted(n for n in expected if expected[n] != shapes[n])
            raise CheckpointError(
                f"{path}: the stored tensors do not fit the {meta['kind']} agent its header describes for {key} "
                f"(first mismatches: {', '.join(wrong[:4])})"
            )
        try:
            tensors = load_file(str(path))
        except (SafetensorError, OSError, RuntimeError) as exc:
            raise CheckpointError(f"{path}: tensor data unreadable ({type(exc).__name__}: {exc})") from exc
        expected = tensor_digest(tensors) if meta["version"] == 1 else checkpoint_digest(meta, tensors)
        if expected != meta["sha256"]:
            raise CheckpointError(
                f"{path}: the header and tensor data do not match their checksum (a corrupt or edited file)"
            )
        agent, module = _build(meta, env, "cpu")
        module.load_state_dict(tensors, strict=True)
    finally:
        env.close()
    module.eval()
    return agent
