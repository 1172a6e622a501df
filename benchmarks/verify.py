"""Check committed cells by recomputing them: ``python benchmarks/run.py --verify KEY [KEY ...]``.

Each named cell is recomputed from its own description (the record's ``cell``)
in a scratch folder, from nothing (demos, trainings and tunings included), on
the run's math path, and compared with its record field by field as
``summary.json`` keeps it: success, every episode's outcome (length and subgoals
reached), and every other result the record holds. What only says how long
it took, where it ran or which twin it copied (:data:`UNCOMPARED`) is left
out. Nothing in the results folder is written; the scratch folder is removed
afterwards.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from benchmarks.cells import Cell, CellStore
from benchmarks.plugins import is_plugin_cell
from benchmarks.results import plural
from benchmarks.summary import summary_record

UNCOMPARED = frozenset({"seconds", "cpu_seconds", "learn_s", "provenance", "twin"})
"""Record fields that say how long a cell took, where, and whether it copied a twin's result (a cell recomputed alone
has no twin to copy), not what it computed."""

_SHOWN = 5  # differing episodes (and fields) named per cell


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b if isinstance(a, (bool, int, float)) else a == b


def _field_differences(stored: object, fresh: object, path: str) -> list[str]:
    if isinstance(stored, dict) and isinstance(fresh, dict):
        found = []
        for name in sorted(set(stored) | set(fresh)):
            where = f"{path}.{name}" if path else name
            if name not in fresh:
                found.append(f"{where}: not recomputed")
            elif name not in stored:
                found.append(f"{where}: new ({fresh[name]!r})")
            else:
                found += _field_differences(stored[name], fresh[name], where)
        return found
    if isinstance(stored, list) and isinstance(fresh, list) and len(stored) == len(fresh):
        return [
            d
            for i, (a, b) in enumerate(zip(stored, fresh, strict=True))
            for d in _field_differences(a, b, f"{path}[{i}]")
        ]
    return [] if _same(stored, fresh) else [f"{path}: {stored!r} -> {fresh!r}"]


def episode_differences(stored: dict, fresh: dict) -> list[int]:
    """The indices of the episodes whose recorded outcome (every per-episode list) differs."""
    names = sorted(set(stored) | set(fresh))
    lengths = {len(v) for d in (stored, fresh) for v in d.values() if isinstance(v, list)}
    n = max(lengths, default=0)
    return [
        i
        for i in range(n)
        if any(
            not isinstance(stored.get(k), list)
            or not isinstance(fresh.get(k), list)
            or i >= len(stored[k])
            or i >= len(fresh[k])
            or not _same(stored[k][i], fresh[k][i])
            for k in names
        )
    ]


def compare_records(stored: dict, fresh: dict) -> list[str]:
    """What differs between a cell's ``stored`` record and its ``fresh`` recomputation, one line a difference (none:
    identical). Episodes are named by index with each per-episode value, old -> new."""
    lines = []
    kept = {k: v for k, v in stored.items() if k not in UNCOMPARED | {"episodes", "cell", "key"}}
    made = {k: v for k, v in fresh.items() if k not in UNCOMPARED | {"episodes", "cell", "key"}}
    lines += _field_differences(kept, made, "")
    old, new = stored.get("episodes") or {}, fresh.get("episodes") or {}
    differing = episode_differences(old, new)
    if differing:
        n = max((len(v) for v in old.values() if isinstance(v, list)), default=0)
        shown = []
        for i in differing[:_SHOWN]:
            values = ", ".join(f"{k} {_at(old, k, i)} -> {_at(new, k, i)}" for k in sorted(set(old) | set(new)))
            shown.append(f"#{i} ({values})")
        more = f"; and {len(differing) - _SHOWN} more" if len(differing) > _SHOWN else ""
        lines.append(f"{len(differing)} of {n} episodes differ: " + "; ".join(shown) + more)
    return lines


def _at(episodes: dict, name: str, i: int) -> object:
    values = episodes.get(name)
    return values[i] if isinstance(values, list) and i < len(values) else "-"


def verify_problems(keys: Iterable[str], records: dict[str, dict], source: Path) -> list[str]:
    """Why any of ``keys`` cannot be verified from ``records`` (read from ``source``)."""
    problems = []
    for key in keys:
        record = records.get(key)
        if record is None:
            problems.append(f"--verify: {key!r} is not a cell of {source}")
        elif is_plugin_cell(record.get("cell", {})):
            problems.append(f"--verify: {key} is an outside agent's cell; rerun its plugin (--agent-plugin) instead")
        else:
            try:
                Cell.from_dict(record["cell"])
            except (KeyError, TypeError, ValueError, AttributeError):
                problems.append(f"--verify: {key}'s record in {source} has no cell description that makes a cell")
    return problems


def verify(
    keys: list[str],
    records: dict[str, dict],
    compute: Callable[[list[Cell], CellStore], object],
    echo: Callable[[str], object] = print,
) -> int:
    """Recompute the cells ``keys`` of ``records`` with ``compute(cells, store)`` in a scratch store, and say per cell
    whether it is identical; returns how many differ."""
    cells = [Cell.from_dict(records[key]["cell"]) for key in keys]
    with tempfile.TemporaryDirectory(prefix="seqreach-verify-") as scratch:
        store = CellStore(Path(scratch))
        compute(cells, store)
        different = 0
        for key, cell in zip(keys, cells, strict=True):
            fresh = store.read(cell)  # the cell file: compared as the summary keeps it
            if fresh is None:
                echo(f"{key}: NOT RECOMPUTED")
                different += 1
                continue
            lines = compare_records(records[key], summary_record(fresh))
            n = records[key].get("n_episodes")
            if not lines:
                echo(f"{key}: identical" + (f" ({plural(n, 'episode')})" if isinstance(n, int) else ""))
                continue
            different += 1
            echo(f"{key}: DIFFERENT")
            for line in lines:
                echo(f"  {line}")
    return different


__all__ = ["UNCOMPARED", "compare_records", "episode_differences", "verify", "verify_problems"]
