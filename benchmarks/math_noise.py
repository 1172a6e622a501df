"""How far a trained cell moves with the math path alone (issue 48, item 4): the tolerance of an unpinned host.

The same slice of the paper profile (within, K = 1..4, six arms, seed 0, the
three paper agents) is run once per math path into ``results/math-paths/<path>``
(``SEQREACH_MATH=avx2``, ``native``, ``native`` with ``MKL_CBWR=COMPATIBLE``; a
path may cover only some depths); the committed ``results/paper`` cells
(computed before provenance, on other hosts) are a further column. This reads
their summaries and writes ``results/math-paths/noise.md`` and ``noise.json``:
per-cell spread, how far Table 1's means and gaps move, how many seeds a gap
needs for the math noise alone to fit the gate's ±0.05, and the depth-1 control
over the pinned K = 1 cells of more seeds (``results/math-paths/avx2-k1-seeds``).

    python -m benchmarks.math_noise
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import statistics
from pathlib import Path

from benchmarks.stats import CONTROL_MARGIN, bootstrap_mean_ci, paired_difference
from benchmarks.summary import records_from_summary
from policies.io import write_json_atomic, write_text_atomic
from seqreach_gym.errors import InvalidArgumentError

ROOT = Path(__file__).resolve().parents[1]
FOLDER = ROOT / "results" / "math-paths"
PATHS = {  # column -> folder holding its summary.json
    "avx2 (pin)": FOLDER / "avx2",
    "native": FOLDER / "native",
    "COMPATIBLE": FOLDER / "compatible",
}
COMMITTED = ("committed", ROOT / "results" / "paper")
SEEDS_FOLDER = FOLDER / "avx2-k1-seeds"  # the pinned within K = 1 cells over more seeds
AGENTS = ("deliberative", "oracle", "reactive")
Z95 = 1.959963984540054


def _records(folder: Path) -> dict[str, dict]:
    return {r["key"]: r for r in records_from_summary(folder / "summary.json")}


def _depth_of(record: dict) -> int:
    return record["cell"]["depth"]


def noise(columns: dict[str, dict[str, dict]]) -> dict:
    """The spread across ``columns`` (name -> records by key; the first is the reference slice, complete).

    A column may hold only some depths of the reference's slice (a math path run on K = 1 alone, say): each pair is
    compared over the cells both hold, each table entry is a column's mean where it holds every arm of that agent
    and depth (else None), and a cell's SD is over the columns that hold it.
    """
    names = list(columns)
    reference = columns[names[0]]
    keys = sorted(reference)
    if not keys or not any(set(keys) & set(c) for c in list(columns.values())[1:]):
        raise InvalidArgumentError("the math paths' summaries share no cell")
    depths = sorted({_depth_of(reference[k]) for k in keys})
    arms = sorted({reference[k]["cell"]["arm"] for k in keys})
    pairs = {}
    for a, b in itertools.combinations(names, 2):
        common = [k for k in keys if k in columns[a] and k in columns[b]]
        if not common:
            continue
        deltas = [abs(columns[a][k]["success"] - columns[b][k]["success"]) for k in common]
        same = sum(columns[a][k]["episodes"] == columns[b][k]["episodes"] for k in common)
        pairs[f"{a} / {b}"] = {
            "cells": len(common),
            "identical_cells": same,
            "median_abs_delta": statistics.median(deltas),
            "max_abs_delta": max(deltas),
        }

    def mean(records: dict[str, dict], agent: str, depth: int) -> float | None:
        wanted = [k for k in keys if _is(reference[k], agent, depth)]
        if not all(k in records for k in wanted):
            return None
        return statistics.fmean(records[k]["success"] for k in wanted)

    means = {n: {agent: {d: mean(columns[n], agent, d) for d in depths} for agent in AGENTS} for n in names}

    def gap(m: dict, rival: str, d: int) -> float | None:
        if m["deliberative"][d] is None or m[rival][d] is None:
            return None
        return m["deliberative"][d] - m[rival][d]

    gaps = {
        n: {f"deliberative - {rival}": {d: gap(m, rival, d) for d in depths} for rival in ("reactive", "oracle")}
        for n, m in means.items()
    }
    # Per cell at each depth: the SD of its success over the columns that hold it (the math-path noise of one cell)
    cell_sd, n_columns = {}, {}
    for d in depths:
        spreads = []
        for k in (k for k in keys if _depth_of(reference[k]) == d):
            values = [columns[n][k]["success"] for n in names if k in columns[n]]
            if len(values) > 1:
                spreads.append(statistics.variance(values))
        cell_sd[d] = math.sqrt(statistics.fmean(spreads)) if spreads else None
        n_columns[d] = sum(all(k in columns[n] for k in keys if _depth_of(reference[k]) == d) for n in names)
    # A gap (deliberative - reactive) averaged over arms and S seeds has SD sqrt(2) sd / sqrt(arms x S) from the math
    # path alone: its 95% half-width is within CONTROL_MARGIN once S >= (Z95 sqrt(2) sd / CONTROL_MARGIN)^2 / arms.
    seeds = {
        d: None if sd is None else max(1, math.ceil((Z95 * math.sqrt(2) * sd / CONTROL_MARGIN) ** 2 / len(arms)))
        for d, sd in cell_sd.items()
    }
    return {
        "columns": names,
        "cells": len(keys),
        "arms": len(arms),
        "pairs": pairs,
        "means": means,
        "gaps": gaps,
        "cell_sd": cell_sd,
        "columns_at_depth": n_columns,
        "seeds_for_margin": seeds,
        "margin": CONTROL_MARGIN,
    }


def _move(by_column: dict[str, dict], depth) -> float:
    values = [v[depth] for v in by_column.values() if v[depth] is not None]
    return max(values) - min(values)


def _is(record: dict, agent: str, depth: int) -> bool:
    return record["cell"]["agent"] == agent and record["cell"]["depth"] == depth


def _fmt(value: float | None, spec: str) -> str:
    return "—" if value is None else f"{value:{spec}}"


def noise_markdown(result: dict) -> str:
    names, depths = result["columns"], sorted(result["cell_sd"])
    lines = [
        "# How far a trained cell moves with the math path alone",
        "",
        "Written by `python -m benchmarks.math_noise` from the `summary.json` of each folder beside this file (and the "
        "committed `results/paper`): the paper profile's within slice at seed 0, "
        f"{result['cells']} cells over {result['arms']} arms, recomputed once per math path on one host (each folder's "
        "`REPORT.md` names it); `committed` is the paper profile's own cells, computed before provenance on other "
        "hosts. Only the arithmetic differs between the columns: the demos, seeds and held-out episodes are the same.",
        "",
        "## Per cell",
        "",
        "| columns | identical cells | median abs. change | max abs. change |",
        "|---|---|---|---|",
    ]
    for pair, p in result["pairs"].items():
        lines.append(
            f"| {pair} | {p['identical_cells']} / {p['cells']} | {p['median_abs_delta']:.3f} | "
            f"{p['max_abs_delta']:.3f} |"
        )
    lines += ["", "## Table 1 (within, seed 0): means over arms", ""]
    lines += ["| agent | K | " + " | ".join(names) + " | moves by |", "|---|---|" + "---|" * (len(names) + 1)]
    for agent in AGENTS:
        for d in depths:
            row = [_fmt(result["means"][n][agent][d], ".3f") for n in names]
            moved = _move({n: result["means"][n][agent] for n in names}, d)
            lines.append(f"| {agent} | {d} | " + " | ".join(row) + f" | {moved:.3f} |")
    lines += ["", "## The gaps", ""]
    lines += ["| gap | K | " + " | ".join(names) + " | moves by |", "|---|---|" + "---|" * (len(names) + 1)]
    for gap in next(iter(result["gaps"].values())):
        for d in depths:
            row = [_fmt(result["gaps"][n][gap][d], "+.3f") for n in names]
            moved = _move({n: result["gaps"][n][gap] for n in names}, d)
            lines.append(f"| {gap} | {d} | " + " | ".join(row) + f" | {moved:.3f} |")
    lines += [
        "",
        "## What it means for a reading",
        "",
        "| K | columns | a cell's SD across them | seeds for a gap's 95% half-width of the math noise alone within "
        f"±{result['margin']:.2f} |",
        "|---|---|---|---|",
    ]
    for d in depths:
        lines.append(
            f"| {d} | {result['columns_at_depth'][d]} | {_fmt(result['cell_sd'][d], '.3f')} | "
            f"{_fmt(result['seeds_for_margin'][d], 'd')} |"
        )
    lines += [
        "",
        f"A gap averaged over {result['arms']} arms and S seeds carries √2·SD/√({result['arms']}·S) of math-path noise "
        "alone (training seeds add their own spread on top); the last column is the S at which 1.96 times that is "
        f"within ±{result['margin']:.2f}. The paper profile has 3 seeds.",
        "",
    ]
    return "\n".join(lines)


def depth1_over_seeds(records: dict[str, dict], committed: dict[str, dict] | None = None) -> dict | None:
    """The within K = 1 cells of ``records`` over every seed they hold (the pinned run's extra seeds): each agent's
    mean over arms (each arm: mean over seeds) and the deliberative - reactive gap paired over arms, with bootstrap
    95% CIs; beside them the same over ``committed``'s seeds. None if ``records`` hold three seeds or fewer."""

    def table(source: dict[str, dict]) -> dict:
        at = [r for r in source.values() if r["cell"]["experiment"] == "within" and r["cell"]["depth"] == 1]
        at = [r for r in at if r["cell"]["agent"] in AGENTS and not r["cell"]["tuning"]]
        seeds = sorted({r["cell"]["seed"] for r in at})
        arms = sorted({r["cell"]["arm"] for r in at})
        per_arm = {
            agent: [
                statistics.fmean(r["success"] for r in at if r["cell"]["agent"] == agent and r["cell"]["arm"] == arm)
                for arm in arms
            ]
            for agent in AGENTS
        }
        out = {"seeds": seeds, "arms": arms}
        out.update({agent: bootstrap_mean_ci(v).to_dict() for agent, v in per_arm.items()})
        out["gap"] = paired_difference(per_arm["deliberative"], per_arm["reactive"]).to_dict()
        return out

    ours = table(records)
    if len(ours["seeds"]) <= 3:
        return None
    return {"pinned": ours, **({"committed": table(committed)} if committed else {})}


def _depth1_markdown(result: dict) -> list[str]:
    def ci(e: dict, signed: bool = False) -> str:
        sign = "+" if signed else ""
        return f"{e['mean']:{sign}.3f} [{e['low']:{sign}.2f}, {e['high']:{sign}.2f}]"

    lines = [
        "## The depth-1 control over more seeds",
        "",
        "| cells | seeds | deliberative | oracle | reactive | deliberative − reactive (paired over arms) |",
        "|---|---|---|---|---|---|",
    ]
    for name, t in result.items():
        label = "pinned (avx2), this host" if name == "pinned" else "committed paper profile"
        lines.append(
            f"| {label} | {len(t['seeds'])} | {ci(t['deliberative'])} | {ci(t['oracle'])} | {ci(t['reactive'])} | "
            f"{ci(t['gap'], True)} |"
        )
    lines += [
        "",
        f"The gate's depth-1 control holds when |deliberative − reactive| ≤ {CONTROL_MARGIN:.2f}; "
        "CIs are bootstrap 95% over the arms, each arm a mean over its seeds.",
        "",
    ]
    return lines


def _at_seed0(records: dict[str, dict]) -> dict[str, dict]:
    """The slice every column computes: the paper agents' within cells at seed 0."""
    return {
        k: r
        for k, r in records.items()
        if r["cell"]["experiment"] == "within"
        and r["cell"]["seed"] == 0
        and r["cell"]["agent"] in AGENTS
        and not r["cell"]["tuning"]
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-committed", action="store_true", help="leave the committed results/paper out")
    args = parser.parse_args(argv)

    columns = {name: _records(folder) for name, folder in PATHS.items() if (folder / "summary.json").is_file()}
    if not args.no_committed:
        columns[COMMITTED[0]] = _records(COMMITTED[1])
    if len(columns) < 2:
        print("error: fewer than two math paths have a summary.json under results/math-paths", flush=True)
        return 2
    result = noise({name: _at_seed0(records) for name, records in columns.items()})
    text = noise_markdown(result)
    seeds = SEEDS_FOLDER / "summary.json"
    if seeds.is_file() and (deep := depth1_over_seeds(_records(SEEDS_FOLDER), columns.get(COMMITTED[0]))):
        result["depth1_over_seeds"] = deep
        text += "\n" + "\n".join(_depth1_markdown(deep))
    write_json_atomic(FOLDER / "noise.json", result)
    write_text_atomic(FOLDER / "noise.md", text)
    print(f"wrote {FOLDER / 'noise.md'} and noise.json ({result['cells']} cells, {len(columns)} columns)")
    return 0


def noise_line(path: Path = FOLDER / "noise.json") -> str | None:
    """The report's shared-section sentence on math-path noise, from the committed ``noise.json`` (None: absent)."""
    if not path.is_file():
        return None
    result = json.loads(path.read_text())
    columns, pairs = result["columns"], result["pairs"]
    host = {name: p for name, p in pairs.items() if COMMITTED[0] not in name.split(" / ")}
    first = min(result["cell_sd"], key=int)
    moved = max(
        _move({n: result["means"][n][agent] for n in columns}, d) for agent in AGENTS for d in result["cell_sd"]
    )
    parts = []
    if (against := pairs.get(f"{columns[0]} / {COMMITTED[0]}")) is not None:
        parts.append(
            f"recomputed on {columns[0]}, the within slice at seed 0 matches {against['identical_cells']} of the "
            f"{against['cells']} committed cells (median |Δ| {against['median_abs_delta']:.3f}, at most "
            f"{against['max_abs_delta']:.3f})"
        )
    if host:
        medians = [p["median_abs_delta"] for p in host.values()]
        low, high = f"{min(medians):.3f}", f"{max(medians):.3f}"
        median = low if low == high else f"{low} to {high}"
        parts.append(
            f"between {plural_paths(len(host))} of one host a cell moves by a median {median} "
            f"(at most {max(p['max_abs_delta'] for p in host.values()):.3f})"
        )
    return (
        "- Math-path noise (`results/math-paths/noise.md`): "
        + "; ".join(parts)
        + f"; Table 1's means move by up to {moved:.3f}, and from that noise alone a K = {first} gap needs "
        f"{result['seeds_for_margin'][first]} seeds to be read at ±{result['margin']:.2f}, against the profile's 3."
    )


def plural_paths(n_pairs: int) -> str:
    return "the two math paths" if n_pairs == 1 else f"{n_pairs} pairs of math paths"


if __name__ == "__main__":
    raise SystemExit(main())
