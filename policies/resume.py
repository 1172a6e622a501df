"""Resume points: a training that is killed picks up after its last whole epoch, with the same result.

A :class:`ResumePoint` holds, in one file, what a training loop needs to go on
exactly as if it had never stopped: the module's and the optimizer's state,
the minibatch RNG's state and the next epoch. The loops save one at an epoch
boundary at most every ``every_s`` seconds, and delete it when they finish.
When to save changes nothing the loop computes, so a resumed training gives
bit-identical weights to one that ran through (tested).

The file records what training it belongs to (``fingerprint``); a file of
another training (other data, config or seed) is never resumed, only replaced.
It is framed with a SHA-256 of its body (a damaged point is discarded, and that training starts
again) and read with ``torch.load(weights_only=True)``: no pickled code runs.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import pickle
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from torch import nn

from policies.checkpoints import tensor_digest
from policies.config import DEFAULT_EVERY_S, resume_interval
from policies.io import atomic_path

_carried = 0.0  # CPU seconds that killed trainings had spent before the points this process resumed


def carry_cpu(seconds: float) -> None:
    """Count ``seconds`` that a killed process spent on work this one goes on with (:func:`take_carried_cpu`)."""
    global _carried
    _carried += seconds


def take_carried_cpu() -> float:
    """The CPU seconds recorded in the resume points this process restored since the last call (what the killed
    trainings had spent), so that a resumed cell counts its whole training: read once, then reset to 0."""
    global _carried
    seconds, _carried = _carried, 0.0
    return seconds


MAGIC = b"seqreach-resume-1\n"  # a resume file: this, the SHA-256 of the rest (64 hex digits), then torch's save


def load_point(path: str | Path) -> dict | None:
    """The contents of the resume file at ``path``, or None when it fails its checksum (OSError if unreadable)."""
    framed = Path(path).read_bytes()
    body = framed[len(MAGIC) + 64 :]
    if (
        not framed.startswith(MAGIC)
        or framed[len(MAGIC) : len(MAGIC) + 64] != hashlib.sha256(body).hexdigest().encode()
    ):
        return None
    return th.load(io.BytesIO(body), weights_only=True)


class ResumePoint:
    """One training's resume file.

    Args:
        path: Where the file lives (its folder is created on the first save).
        fingerprint: What identifies the training (JSON-like: str, int, float, bool,
            lists and dicts of them); a file whose fingerprint differs is ignored.
        every_s: Wall seconds between saves (0: after every epoch; None: ``SEQREACH_RESUME_EVERY_S``
            from the environment, else :data:`DEFAULT_EVERY_S`).
    """

    def __init__(self, path: str | Path, fingerprint: dict, *, every_s: float | None = None):
        self.path, self.fingerprint = Path(path), dict(fingerprint)
        self.every_s = resume_interval(every_s, default=DEFAULT_EVERY_S)
        self._last_save = time.monotonic()
        self._cpu_start, self._cpu_before = time.process_time(), 0.0  # this process's start, and earlier runs' CPU

    def restore(self, module: nn.Module, optimizer: th.optim.Optimizer) -> tuple[int, Any] | None:
        """Load a saved point into ``module`` and ``optimizer``: ``(next_epoch, rng_state)``, or None to
        start afresh."""
        if not self.path.is_file():
            return None
        try:
            saved = load_point(self.path)
            if saved is None:
                print(
                    f"warning: {self.path} fails its checksum (corrupt, cut short or of an older format); "
                    "that training starts again from its first epoch",
                    file=sys.stderr,
                )
                return None
            if saved.get("fingerprint") != self.fingerprint:
                return None
            module.load_state_dict(saved["module"])
            optimizer.load_state_dict(saved["optimizer"])
            self._restored_cpu(float(saved.get("cpu_seconds", 0.0)))
            return int(saved["next_epoch"]), saved["rng"]
        except (OSError, RuntimeError, KeyError, ValueError, AttributeError, EOFError, pickle.UnpicklingError):
            return None  # unreadable or from another build of the module: train from the start

    def _restored_cpu(self, seconds: float) -> None:
        self._cpu_before = seconds
        self._cpu_start = time.process_time()
        carry_cpu(seconds)

    def due(self) -> bool:
        """Whether ``every_s`` has passed since the last save."""
        return time.monotonic() - self._last_save >= self.every_s

    def restore_state(self) -> dict | None:
        """The state a :meth:`save_state` saved for this fingerprint (None: none, another training's, or
        unreadable); its CPU seconds count as carried over (:func:`take_carried_cpu`)."""
        if not self.path.is_file():
            return None
        try:
            saved = load_point(self.path)
        except (OSError, RuntimeError, KeyError, ValueError, AttributeError, EOFError, pickle.UnpicklingError):
            return None
        if saved is None or saved.get("fingerprint") != self.fingerprint or "state" not in saved:
            return None
        self._restored_cpu(float(saved.get("cpu_seconds", 0.0)))
        return {**saved["state"], "cpu_seconds": self._cpu_before}

    def save_state(self, state: dict, cpu_seconds: float | None = None) -> None:
        """Save ``state`` (tensors, numbers, lists and dicts of them), with the fingerprint and the CPU so far
        (``cpu_seconds``: this training's share where a process trains several at once; None: the process's CPU
        since this point was made, plus what a restored one had spent)."""
        self._write({"fingerprint": self.fingerprint, "state": state}, cpu_seconds)

    def save_if_due(self, next_epoch: int, module: nn.Module, optimizer: th.optim.Optimizer, rng_state: Any) -> bool:
        """Save after a whole epoch if ``every_s`` has passed since the last save; True if it saved."""
        if not self.due():
            return False
        self.save(next_epoch, module, optimizer, rng_state)
        return True

    def save(self, next_epoch: int, module: nn.Module, optimizer: th.optim.Optimizer, rng_state: Any) -> None:
        payload = {
            "fingerprint": self.fingerprint,
            "next_epoch": int(next_epoch),
            "module": module.state_dict(),
            "optimizer": optimizer.state_dict(),
            "rng": rng_state,
        }
        self._write(payload)

    def _write(self, payload: dict, cpu_seconds: float | None = None) -> None:
        if cpu_seconds is None:  # the CPU seconds this training has cost so far, over every process that ran it
            cpu_seconds = self._cpu_before + time.process_time() - self._cpu_start
        payload = {**payload, "cpu_seconds": float(cpu_seconds)}
        buffer = io.BytesIO()
        th.save(payload, buffer)
        body = buffer.getvalue()
        with atomic_path(self.path) as tmp:  # the magic, the body's SHA-256 (hex), the body
            tmp.write_bytes(MAGIC + hashlib.sha256(body).hexdigest().encode() + body)
        self._last_save = time.monotonic()

    def clear(self) -> None:
        """Delete the file (the training finished)."""
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()


def data_digest(*arrays: np.ndarray) -> str:
    """A short hash of arrays' shapes, dtypes and bytes (a resume fingerprint's data part)."""
    digest = hashlib.sha256()
    for array in arrays:
        array = np.ascontiguousarray(array)
        digest.update(f"{array.shape}{array.dtype}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()[:16]


def module_digest(module: nn.Module) -> str:
    """A module's state as checkpoints hash it (a resume fingerprint's starting point: a transfer's trunk, say)."""
    return tensor_digest(module.state_dict())
