"""Saving and loading agents without pickle: safetensors weights, JSON metadata, atomic writes.

One ``.safetensors`` file per agent: the state dict as tensors and, in the
file's metadata header, what the agent is (kind, view it acts in, shape). The
kind picks the class from :data:`AGENT_KINDS`, which rebuilds the agent from
that metadata (:meth:`~policies.agents.Agent.from_checkpoint`); loading never
executes code from the file, and spaces are rebuilt from the task key.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import torch as th
from safetensors import SafetensorError, safe_open
from safetensors.torch import load_file, save_file

from policies.agents import BCAgent, DeliberativeAgent
from policies.io import atomic_path
from policies.recurrent import RecurrentAgent
from seqreach_gym.errors import CheckpointError
from seqreach_gym.keys import TaskKey
from seqreach_gym.registration import make

FORMAT = "seqreach-agent"
FORMAT_VERSION = 1
AGENT_KINDS: dict[str, type] = {
    "flat": BCAgent,
    "skill": BCAgent,
    "deliberative": DeliberativeAgent,
    "recurrent": RecurrentAgent,
}


def save(agent, path: str | os.PathLike) -> Path:
    """Write ``agent`` to ``path`` atomically (temp file in the same folder, then rename)."""
    if getattr(agent, "kind", None) not in AGENT_KINDS or not hasattr(agent, "to_checkpoint"):
        raise TypeError(f"cannot save a {type(agent).__name__}; savable kinds: {', '.join(AGENT_KINDS)}")
    path = Path(path)
    meta, module = agent.to_checkpoint()
    meta = {"format": FORMAT, "version": FORMAT_VERSION, **meta}
    tensors = {k: v.detach().contiguous().clone() for k, v in module.state_dict().items()}
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata={"seqreach": json.dumps(meta)})
    return path


def _read(path: Path) -> tuple[dict, dict[str, th.Tensor]]:
    try:
        with safe_open(str(path), framework="pt") as f:
            header = f.metadata() or {}
        tensors = load_file(str(path))
        meta = json.loads(header["seqreach"])
    except (SafetensorError, OSError, KeyError, ValueError, RuntimeError) as exc:
        raise CheckpointError(f"{path}: not a readable SeqReach agent checkpoint ({type(exc).__name__}: {exc})") from exc
    if meta.get("format") != FORMAT or meta.get("version") != FORMAT_VERSION or meta.get("kind") not in AGENT_KINDS:
        raise CheckpointError(f"{path}: unknown checkpoint format {meta.get('format')!r} v{meta.get('version')!r}")
    return meta, tensors


def load(path: str | os.PathLike, *, kind: str | None = None, arm: str | None = None):
    """The agent saved at ``path``; ``kind``/``arm``, if given, must match what it holds."""
    path = Path(path)
    meta, tensors = _read(path)
    key = TaskKey.parse(meta["env_id"])
    if kind is not None and meta["kind"] != kind:
        raise CheckpointError(f"{path} holds a {meta['kind']!r} agent, not {kind!r}")
    if arm is not None and key.arm != arm:
        raise CheckpointError(f"{path} holds an agent for arm {key.arm!r}, not {arm!r}")
    env = make(key)
    try:
        agent = AGENT_KINDS[meta["kind"]].from_checkpoint(meta, env)
        _, module = agent.to_checkpoint()
        module.load_state_dict(tensors, strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f"{path}: weights do not fit a {meta['kind']} agent for {key}: {exc}") from exc
    finally:
        env.close()
    module.eval()
    return agent
