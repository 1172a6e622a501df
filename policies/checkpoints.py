"""Saving and loading agents without pickle: safetensors weights, JSON metadata, atomic writes.

One ``.safetensors`` file per agent: the state dict as tensors and, in the
file's metadata header, what the agent is (kind, view it acts in, config).
Loading never executes code from the file; spaces are rebuilt from the
registered env id.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import gymnasium as gym
import torch as th
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from policies.agents import BCAgent, DeliberativeAgent
from policies.config import AgentConfig
from policies.network import build_policy
from policies.recurrent import RecurrentAgent, build_recurrent_module
from seqreach_gym.errors import CheckpointError
from seqreach_gym.registration import parse_env_id

FORMAT = "seqreach-agent"
FORMAT_VERSION = 1
KINDS = ("flat", "skill", "deliberative", "recurrent")


def _describe(agent) -> dict:
    if isinstance(agent, DeliberativeAgent):
        return {**_describe(agent.skill), "kind": "deliberative"}
    if isinstance(agent, BCAgent):
        return {"kind": agent.kind, "env_id": agent.env_id, "config": agent.config.to_dict()}
    if isinstance(agent, RecurrentAgent):
        return {"kind": "recurrent", "env_id": agent.env_id, "cell": agent.cell, "hidden_size": agent.hidden_size}
    raise TypeError(f"cannot save a {type(agent).__name__}; expected BCAgent, DeliberativeAgent or RecurrentAgent")


def _module(agent) -> th.nn.Module:
    if isinstance(agent, DeliberativeAgent):
        return agent.skill.policy
    return agent.policy if isinstance(agent, BCAgent) else agent.module


def save(agent, path: str | os.PathLike) -> Path:
    """Write ``agent`` to ``path`` atomically (temp file in the same folder, then rename)."""
    path = Path(path)
    meta = {"format": FORMAT, "version": FORMAT_VERSION, **_describe(agent)}
    tensors = {k: v.detach().contiguous().clone() for k, v in _module(agent).state_dict().items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        save_file(tensors, tmp, metadata={"seqreach": json.dumps(meta)})
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
    return path


def _read(path: Path) -> tuple[dict, dict[str, th.Tensor]]:
    from safetensors import safe_open

    try:
        with safe_open(str(path), framework="pt") as f:
            header = f.metadata() or {}
        tensors = load_file(str(path))
        meta = json.loads(header["seqreach"])
    except (SafetensorError, OSError, KeyError, ValueError, RuntimeError) as exc:
        raise CheckpointError(f"{path}: not a readable SeqReach agent checkpoint ({type(exc).__name__}: {exc})") from exc
    if meta.get("format") != FORMAT or meta.get("version") != FORMAT_VERSION or meta.get("kind") not in KINDS:
        raise CheckpointError(f"{path}: unknown checkpoint format {meta.get('format')!r} v{meta.get('version')!r}")
    return meta, tensors


def load(path: str | os.PathLike, *, kind: str | None = None, arm: str | None = None):
    """The agent saved at ``path``; ``kind``/``arm``, if given, must match what it holds."""
    path = Path(path)
    meta, tensors = _read(path)
    saved_arm, depth, wrapper = parse_env_id(meta["env_id"])
    if kind is not None and meta["kind"] != kind:
        raise CheckpointError(f"{path} holds a {meta['kind']!r} agent, not {kind!r}")
    if arm is not None and saved_arm != arm:
        raise CheckpointError(f"{path} holds an agent for arm {saved_arm!r}, not {arm!r}")
    env = gym.make(meta["env_id"])
    try:
        if meta["kind"] == "recurrent":
            module = build_recurrent_module(env.observation_space, env.action_space, meta["cell"], meta["hidden_size"], 1e-3)
            agent = RecurrentAgent(module, saved_arm, depth, meta["cell"], meta["hidden_size"])
        else:
            config = AgentConfig.from_dict(meta["config"])
            module = build_policy(env.observation_space, env.action_space, config, seed=0)
            agent = BCAgent(module, saved_arm, depth, wrapper, config)
            if meta["kind"] == "deliberative":
                agent = DeliberativeAgent(agent)
        module.load_state_dict(tensors, strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f"{path}: weights do not fit a {meta['kind']} agent for {meta['env_id']}: {exc}") from exc
    finally:
        env.close()
    module.eval()
    return agent
