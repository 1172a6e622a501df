"""Where a cell was computed: the CPU, the library versions, the math path and the commit (issue 48).

A trained agent's score depends on the last bits of the arithmetic (see
:mod:`policies.compute`), so a record is only checkable with what computed it.
Each finished cell records :func:`provenance` under ``"provenance"``;
:func:`provenance_spans` counts what a set of records spans, which the summary,
``REPORT.md`` and ``--cost`` state. A record written before this field has none,
and is counted as "unrecorded".
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import os
import platform
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMIT_ENV = "SEQREACH_COMMIT"  # the run's commit, set by run.py for its workers and Ray tasks
# The CPU flags that change which kernels MKL, ATen and oneDNN may pick
MATH_FLAGS = ("avx", "avx2", "fma", "f16c", "avx512f", "avx512_vnni", "avx512_bf16", "amx_tile", "amx_bf16")


def cpu() -> dict:
    """The CPU as Linux reports it: model name, vendor, family and model, and :data:`MATH_FLAGS` it has."""
    from policies.compute import cpu_fields  # lazy: loads gymnasium-robotics

    fields = cpu_fields()
    if not fields:
        return {"model": platform.processor() or platform.machine(), "flags": None}
    flags = set(fields.get("flags", "").split())
    return {
        "model": fields.get("model name", platform.machine()),
        "vendor": fields.get("vendor_id"),
        "family": fields.get("cpu family"),
        "model_number": fields.get("model"),
        "flags": [flag for flag in MATH_FLAGS if flag in flags],
    }


def versions() -> dict:
    """The versions of what computes a cell: Python, torch (and its MKL), numpy, mujoco, gymnasium, SB3, imitation
    (None where it is not installed: it is an extra)."""
    import mujoco  # lazy: loads MuJoCo
    import numpy  # lazy: loads NumPy
    import stable_baselines3  # lazy: loads torch
    import torch  # lazy: loads torch

    mkl = None
    for line in torch.__config__.show().splitlines():
        if "Math Kernel Library Version" in line:
            mkl = line.split("Version", 1)[1].split("for")[0].strip()
    return {
        "python": platform.python_version(),
        "torch": torch.__version__,
        "mkl": mkl,
        "numpy": numpy.__version__,
        "mujoco": mujoco.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "gymnasium": importlib.metadata.version("gymnasium"),
        "imitation": _installed_version("imitation"),
    }


def _installed_version(package: str) -> str | None:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return None


def commit() -> str | None:
    """The run's commit: ``$SEQREACH_COMMIT`` (set by the run for its workers), else this checkout's HEAD, with
    ``+dirty`` where tracked files differ from it; None outside a git checkout."""
    if given := os.environ.get("SEQREACH_COMMIT"):  # COMMIT_ENV
        return given
    try:
        head = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=30,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "")


def export_commit() -> str | None:
    """Put the run's :func:`commit` in ``$SEQREACH_COMMIT`` for the processes it starts; returns it."""
    value = commit()
    if value is not None:
        os.environ[COMMIT_ENV] = value
    return value


def host() -> str:
    """This machine, as a short opaque id: SHA-256 of its ``/etc/machine-id`` (else its host name), 12 hex digits;
    it counts the hosts a set of cells came from without naming them."""
    try:
        identity = Path("/etc/machine-id").read_text().strip()
    except OSError:
        identity = ""
    return hashlib.sha256((identity or platform.node()).encode()).hexdigest()[:12]


@functools.lru_cache(maxsize=1)
def provenance() -> dict:
    """This process's provenance (computed once): ``cpu``, ``host`` (:func:`host`), ``versions``, ``math`` (the math
    path, its variables and canary: :func:`policies.compute.math_state`) and ``commit``."""
    from policies.compute import math_state  # lazy: loads gymnasium-robotics

    math = math_state()
    return {
        "cpu": cpu(),
        "host": host(),
        "versions": versions(),
        "math": {k: math[k] for k in ("path", "variables", "torch_threads", "cpu_capability", "canary")},
        "commit": commit(),
    }


def math_tag() -> str:
    """A folder name for what this process's math computes (path and canary), so cached models trained on one
    math path are never reused on another."""
    math = provenance()["math"]
    return f"{math['path']}-{math['canary'][:12]}"


def _cpu_name(cpu_: dict) -> str:
    flags = cpu_.get("flags")
    return f"{cpu_.get('model')} [{' '.join(flags) if flags is not None else 'flags unknown'}]"


def _math_name(math: dict) -> str:
    return f"{math.get('path')} (canary {str(math.get('canary'))[:12]})"


UNKNOWN_HOST = "unknown"  # records from before provenance named the host


def provenance_spans(records) -> dict:
    """What ``records`` (cell records) span: for each of ``cpus``, ``hosts``, ``commits``, ``math`` and ``versions``,
    the distinct values with their cell counts (largest first), and ``unrecorded``, the records without provenance
    (twins count as their source's). ``mixed`` is True when any but ``hosts`` has more than one value, or some records
    are unrecorded beside recorded ones."""
    counts: dict[str, dict[str, int]] = {"cpus": {}, "hosts": {}, "commits": {}, "math": {}, "versions": {}}
    unrecorded = 0
    for record in records:
        given = record.get("provenance")
        if not isinstance(given, dict):
            unrecorded += 1
            continue
        names = {
            "cpus": _cpu_name(given.get("cpu") or {}),
            "hosts": str(given.get("host") or UNKNOWN_HOST),
            "commits": str(given.get("commit")),
            "math": _math_name(given.get("math") or {}),
            "versions": ", ".join(f"{k} {v}" for k, v in sorted((given.get("versions") or {}).items())),
        }
        for field, name in names.items():
            counts[field][name] = counts[field].get(name, 0) + 1
    spans = {field: dict(sorted(c.items(), key=lambda kv: (-kv[1], kv[0]))) for field, c in counts.items()}
    recorded = any(counts["cpus"].values())
    mixed = any(len(c) > 1 for f, c in spans.items() if f != "hosts") or (unrecorded > 0 and recorded)
    return {**spans, "unrecorded": unrecorded, "mixed": mixed}


def pin_problems(spans: dict) -> list[str]:
    """Why the cells of ``spans`` (:func:`provenance_spans`) are not "one commit, one pin"; none where they are:
    every cell records its provenance, at one commit with nothing uncommitted, on one pinned math path with one
    canary, under one set of library versions. Hosts and CPUs may be many: that is what the pin is for."""
    from benchmarks.results import plural  # lazy: loads gymnasium-robotics
    from policies.compute import MATH_PINS  # lazy: loads gymnasium-robotics

    problems = []
    if spans["unrecorded"]:
        problems.append(f"{plural(spans['unrecorded'], 'cell')} without provenance")
    commits, maths = list(spans["commits"]), list(spans["math"])
    if len(commits) > 1:
        problems.append(f"they span {len(commits)} commits")
    elif commits and commits[0] in ("None", ""):
        problems.append("no commit is recorded")
    elif commits and commits[0].endswith("+dirty"):
        problems.append(f"commit {commits[0][:12]} was computed with uncommitted changes (+dirty)")
    if len(maths) > 1:
        problems.append(f"they span {len(maths)} math paths")
    elif maths and not MATH_PINS.get(maths[0].split(" ")[0]):  # a path that sets no variable ("native") pins nothing
        problems.append(f"the math path {maths[0]} is not a pin")
    if len(spans["versions"]) > 1:
        problems.append(f"they span {len(spans['versions'])} sets of library versions")
    if not commits and not spans["unrecorded"]:
        problems.append("there are no cells")
    return problems


def spans_sentence(spans: dict) -> str:
    """One sentence on what a set of cells spans, for the report's first lines and ``--cost``: "**one commit, one
    pin**" only where :func:`pin_problems` finds none."""
    from benchmarks.results import plural  # lazy: loads gymnasium-robotics

    recorded = sum(spans["cpus"].values())
    total = spans["unrecorded"] + recorded
    if recorded and not pin_problems(spans):
        known = sum(host != UNKNOWN_HOST for host in spans["hosts"])
        unnamed = spans["hosts"].get(UNKNOWN_HOST, 0)
        host_count = " and ".join(
            ([plural(known, "host")] if known else [])
            + ([f"{plural(unnamed, 'cell')} whose host is not recorded"] if unnamed else [])
        )
        cpus = "; ".join(f"{name}: {n}" for name, n in spans["cpus"].items())
        return (
            f"**one commit, one pin**: all {plural(total, 'cell')} were computed at commit "
            f"{next(iter(spans['commits']))[:12]} on the {next(iter(spans['math']))} math pin, with one set of "
            f"library versions ({next(iter(spans['versions']))}), on {host_count} ({cpus})."
        )
    if not recorded:
        return (
            f"none of the {plural(total, 'cell')} records where it was computed (they predate provenance): their "
            "CPUs, commits and math paths are unknown, and a trained cell need not reproduce on another host."
        )

    def named(field: str, noun: str) -> str:
        values = spans[field]
        if len(values) == 1:
            return f"one {noun} ({next(iter(values))})"
        shown = "; ".join(f"{name}: {n}" for name, n in list(values.items())[:3])
        return f"{plural(len(values), noun)} ({shown}{'; ...' if len(values) > 3 else ''})"

    parts = f"{named('cpus', 'CPU')}, {named('commits', 'commit')} and {named('math', 'math path')}"
    not_pinned = f' Not "one commit, one pin": {"; ".join(pin_problems(spans))}.'
    if not spans["mixed"]:
        return f"every cell was computed on {parts}.{not_pinned}"
    sentence = f"**mixed**: the {plural(recorded, 'recorded cell')} span {parts}"
    if len(spans["versions"]) > 1:
        sentence += f", with {plural(len(spans['versions']), 'set')} of library versions"
    if spans["unrecorded"]:
        sentence += f"; {spans['unrecorded']} of the {total} cells record no provenance"
    return sentence + (
        ". Trained cells computed apart need not agree bit for bit; docs/protocol.md gives the spread to expect."
        + not_pinned
    )
