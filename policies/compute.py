"""How torch computes in this suite's processes: one pinned math path, one thread for env-bound RL.

**The math path.** A trained agent's score is chaotic in the last bits of the
arithmetic: the same cell scores 0.717, 0.733 or 0.333 under MKL's default,
``COMPATIBLE`` and ``AVX2`` code paths, and MKL's default picks its kernels by
CPU, so two hosts train two different agents from the same demos and seed.
:func:`pin_math` fixes the path: MKL's conditional numerical reproducibility
branch ``AVX2`` (``MKL_CBWR``), ATen's kernels at ``avx2``
(``ATEN_CPU_CAPABILITY``), oneDNN capped at AVX2 (``ONEDNN_MAX_CPU_ISA``) and one
thread (``OMP_NUM_THREADS``, ``MKL_NUM_THREADS``, ``torch.set_num_threads``), so
any x86-64 host with AVX2 computes the same bits (checked against a second host:
``tests/test_math_pin.py``). MKL and ATen read these variables when they first
compute, not when torch is imported, so the pin holds if it is set before the
process's first torch computation; :func:`pin_math` then runs a small canary
(matrix products whose bits differ between MKL's paths) and compares it with the
pinned reference (:data:`PINNED_CANARY`), so a pin set too late is an error, not
a silent difference. Benchmark processes (``run.py``, its workers, Ray tasks, the
tests) pin it; a user's script does with ``policies.pin_math()`` first thing, or
``SEQREACH_MATH=avx2`` in the environment, which :func:`policies.train_bc` and
:func:`policies.evaluate` honour. ``SEQREACH_MATH=native`` leaves the libraries'
own choice (and any ``MKL_CBWR`` of yours), recorded as such.

On a machine of few cores, torch's default of one thread per core makes RL on
these envs several times slower (each update is small, so the threads mostly wait
on each other and on the env steps, which run on the same cores), and changes the
policy it learns (reductions in another order). :func:`policies.zoo.make_learner`,
:func:`policies.recurrent_ppo`, :func:`policies.to_ppo` and :func:`policies.to_recurrent_ppo`
therefore set torch to :data:`RL_TORCH_THREADS` threads for the process (their
``torch_threads`` argument; None leaves it as it is), and a
:class:`~policies.vec_env.SeqReachVecEnv` that an SB3 learner resets at more threads
warns once. ``docs/performance.md`` has the measured ratio.
"""

from __future__ import annotations

import hashlib
import os
import sys
import warnings

from seqreach_gym.errors import InvalidArgumentError, SeqReachError

RL_TORCH_THREADS = 1  # what the RL constructors set; None in their torch_threads keeps the process's setting
_warned = False

MATH_ENV = "SEQREACH_MATH"  # "avx2" (the pin) or "native" (the libraries' own choice)
DEFAULT_MATH = "avx2"  # what benchmark processes use when MATH_ENV is unset
MATH_PINS: dict[str, dict[str, str]] = {
    "avx2": {
        "MKL_CBWR": "AVX2",
        "ATEN_CPU_CAPABILITY": "avx2",
        "ONEDNN_MAX_CPU_ISA": "AVX2",
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
    },
    "native": {},
}
MATH_VARIABLES = ("MKL_CBWR", "ATEN_CPU_CAPABILITY", "ONEDNN_MAX_CPU_ISA", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
# The canary's SHA-256 under the "avx2" pin, torch 2.13.0+cpu (MKL 2024.2), measured on an AMD EPYC host (family 25
# model 1, Zen 3), where the pinned training of ../shared/reference/fingerprint.py gives the reference host's weights
# bit for bit. That host gives c3fa4b61... under MKL's default path and 1a02f8e3... under MKL_CBWR=COMPATIBLE: the
# canary tells the paths apart.
PINNED_CANARY = "fd9645ef1d0f0ff67f5da341e591245b16fb7cbb76c71e2b34eb860d76489507"
_pinned: str | None = None


class MathPinError(SeqReachError, RuntimeError):
    """The math pin cannot hold in this process (torch computed before it was set, or a CPU without AVX2)."""


def math_path(path: str | None = None) -> str:
    """The math path asked for: ``path``, else ``$SEQREACH_MATH``, else :data:`DEFAULT_MATH`; checked."""
    path = path if path is not None else os.environ.get("SEQREACH_MATH") or DEFAULT_MATH  # MATH_ENV
    if path not in MATH_PINS:
        raise InvalidArgumentError(f"{MATH_ENV} / math path must be one of {', '.join(MATH_PINS)}, got {path!r}")
    return path


def canary() -> str:
    """SHA-256 of a few small float32 matrix products whose last bits differ between MKL's code paths."""
    import torch  # lazy: loads torch

    generator = torch.Generator().manual_seed(0)
    digest = hashlib.sha256()
    for m, k, n in ((5, 23, 7), (32, 23, 7), (1, 64, 64), (64, 87, 256)):
        a = torch.randn(m, k, generator=generator)
        b = torch.randn(k, n, generator=generator)
        for product in (a @ b, a @ b.T.contiguous().T, torch.nn.functional.linear(a, b.T.contiguous())):
            digest.update(product.numpy().tobytes())
    return digest.hexdigest()


def cpu_fields() -> dict[str, str]:
    """The first processor's fields in Linux's /proc/cpuinfo (``flags``, ``model name``, ...); empty where it cannot be
    read."""
    fields: dict[str, str] = {}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if not line.strip():
                    break  # the first processor's block is enough
                name, _, value = line.partition(":")
                fields[name.strip()] = value.strip()
    except OSError:
        return {}
    return fields


def cpu_has_avx2() -> bool | None:
    """Whether the CPU reports AVX2 and FMA (None where /proc/cpuinfo cannot be read)."""
    flags = cpu_fields().get("flags")
    return None if flags is None else {"avx2", "fma"} <= set(flags.split())


def export_math(path: str | None = None) -> dict[str, str]:
    """Put the math path's variables (and ``$SEQREACH_MATH``) in this process's environment, without importing torch:
    what a process does first, so that its own torch and every worker it starts compute on that path. Returns them."""
    path = math_path(path)
    variables = {**MATH_PINS[path], MATH_ENV: path}
    os.environ.update(variables)
    return variables


def pin_math(path: str | None = None) -> dict:
    """Set this process's math path (:func:`math_path`) before torch first computes, and check that it holds.

    ``"avx2"`` sets :data:`MATH_PINS`' variables and one torch thread, then compares :func:`canary` with
    :data:`PINNED_CANARY`. A mismatch where the variables were already set when the process started (a benchmark
    worker, a shell that exported them), or where torch was not yet imported, means this host's libraries compute
    other bits: a warning, and the state records it. One where torch was imported before the variables were set may
    be torch having computed first: a :class:`MathPinError` that says how to tell the two apart. ``"native"`` sets
    one torch thread only. Returns :func:`math_state`. Calling it again with the same path is cheap; another path in
    a process already pinned is an error.
    """
    global _pinned
    path = math_path(path)
    if _pinned is not None:
        if _pinned != path:
            raise MathPinError(f"this process computes on the {_pinned!r} math path; it cannot switch to {path!r}")
        return math_state()
    if path == "avx2" and cpu_has_avx2() is False:
        raise MathPinError(
            "the avx2 math pin needs a CPU with AVX2 and FMA, and this one lacks them; run with "
            f"{MATH_ENV}=native (its numbers will not match the committed ones bit for bit)"
        )
    # Set before this call (inherited from run.py, or the user's shell): then MKL and ATen started on the pin, and a
    # canary that differs means this host's libraries compute other bits, not that the pin came too late.
    preset = all(os.environ.get(name) == value for name, value in MATH_PINS[path].items())
    torch_was_loaded = "torch" in sys.modules
    export_math(path)
    import torch  # lazy: loads torch

    torch.set_num_threads(1)
    _pinned = path
    state = math_state()
    if path == "avx2" and state["cpu_capability"] != "AVX2":
        _pinned = None
        raise MathPinError(
            f"the avx2 math pin does not hold: ATen already dispatches at {state['cpu_capability']} (torch computed "
            "before the pin was set); call policies.pin_math() before anything else, or start the process with "
            f"{MATH_ENV}=avx2"
        )
    if path == "avx2" and not state["canary_matches"]:
        if torch_was_loaded and not preset:
            _pinned = None
            raise MathPinError(
                "the avx2 math pin does not hold: either torch computed before the pin was set, so MKL kept its "
                "own path (call policies.pin_math() before anything else), or this host's libraries compute other "
                f"bits under the pin. Start the process with the variables set ({MATH_PINS['avx2']}): if the pin "
                "still differs then, it is the host, and the run goes on with a warning"
            )
        warnings.warn(
            "the avx2 math pin is set, but this host's libraries compute other bits than the reference host's "
            f"(canary {state['canary'][:12]}, expected {PINNED_CANARY[:12]}; torch {torch.__version__}): its trained "
            "agents will not match the committed ones bit for bit",
            stacklevel=2,
        )
    return state


def ensure_math() -> None:
    """Pin the math path where the user asked for it (``$SEQREACH_MATH`` set) and it is not yet pinned."""
    if _pinned is None and os.environ.get("SEQREACH_MATH"):  # MATH_ENV
        pin_math()


def math_state() -> dict:
    """What this process's torch computes on: the path, the variables as set, threads, capability and canary."""
    import torch  # lazy: loads torch

    digest = canary()
    return {
        "path": _pinned or "unpinned",
        "variables": {name: os.environ.get(name) for name in MATH_VARIABLES},
        "torch_threads": torch.get_num_threads(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "canary": digest,
        "canary_matches": digest == PINNED_CANARY,
    }


def set_rl_threads(threads: int | None = RL_TORCH_THREADS) -> None:
    """``torch.set_num_threads(threads)`` for the process (None: leave it), checked as an int >= 1."""
    if threads is None:
        return
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise InvalidArgumentError(f"torch_threads must be an int >= 1 or None (leave torch as it is), got {threads!r}")
    import torch  # lazy: loads torch

    torch.set_num_threads(threads)


def warn_if_threaded(where: str) -> None:
    """Warn once a process when torch runs more than one thread where env-bound RL starts (``where``)."""
    global _warned

    if _warned or "torch" not in sys.modules:
        return
    import torch  # lazy: loads torch

    if torch.get_num_threads() > 1:
        _warned = True
        warnings.warn(
            f"{where}: torch runs {torch.get_num_threads()} threads; RL on these envs is env-bound, and on few cores "
            "that makes it several times slower and changes the policy it learns. torch.set_num_threads(1) first "
            "(policies.zoo.make_learner and policies.recurrent_ppo do it for you).",
            stacklevel=3,
        )
