"""What a run has cost and what is left, from its cells' own CPU figures (``run.py --cost``).

A finished cell records the CPU seconds its worker spent on it (``cpu_seconds``;
records written before that field existed have only their wall ``seconds``,
counted and flagged). A cell not yet run is estimated from its class, the
finished cells of the same experiment, agent, depth and budget (their median,
across arms and seeds); a cell whose twin is finished or also in the run costs
nothing (the runner reuses the twin's record). A class with no finished cell is
not guessed: its cells are counted as unmeasured.
"""

from __future__ import annotations

import statistics
from collections import defaultdict

from benchmarks.cells import Cell
from benchmarks.experiments import twin_of
from benchmarks.results import plural

_FIELDS = ("cells", "done", "spent", "wall_only", "left", "estimate", "stood_in", "unmeasured")


def _class(cell: Cell) -> tuple:
    return cell.experiment, cell.agent, cell.depth, cell.budget


def spent_seconds(record: dict) -> float:
    """The CPU seconds a finished cell's worker spent (its wall seconds for records older than that field)."""
    return record.get("cpu_seconds", record.get("seconds", 0.0))


def cost_rows(cells: list[Cell], records: dict[str, dict], stand_ins: dict[str, dict] | None = None) -> dict[str, dict]:
    """Per experiment (in run order): cells, done, CPU seconds spent, of them wall-only, left, estimated
    CPU seconds left, of them estimated from a stand-in, and cells left with no measured class.

    ``stand_ins`` maps a cell's key to the finished record of the cell that stands in for it where its own class
    has no finished cell (a trained plugin's cell: the paper agent's cell it mirrors, trained on the same demos
    under the same budget).
    """
    stand_ins = stand_ins or {}
    keys = {c.key for c in cells}
    samples = defaultdict(list)
    for cell in cells:
        record = records.get(cell.key)
        if record is not None and "twin" not in record and "seconds" in record:
            samples[_class(cell)].append(record.get("cpu_seconds", record["seconds"]))
    rows: dict[str, dict] = {}
    for cell in cells:
        row = rows.setdefault(cell.experiment, dict.fromkeys(_FIELDS, 0))
        row["cells"] += 1
        record = records.get(cell.key)
        if record is not None:
            row["done"] += 1
            row["spent"] += spent_seconds(record)
            row["wall_only"] += "cpu_seconds" not in record
            continue
        row["left"] += 1
        twin = twin_of(cell)
        if twin is not None and (twin.key in keys or twin.key in records):
            continue  # the twin's record will be reused
        if samples[_class(cell)]:
            row["estimate"] += statistics.median(samples[_class(cell)])
        elif (stand_in := stand_ins.get(cell.key)) is not None and "seconds" in stand_in:
            row["estimate"] += spent_seconds(stand_in)
            row["stood_in"] += 1
        else:
            row["unmeasured"] += 1
    return rows


def cpu_share(records: dict[str, dict]) -> float | None:
    """The median over finished cells of the CPU their worker got per second of wall time (None: no cell has both).

    A cell's share falls below 1 for waits on shared artifacts, other work on
    the machine or a paused run; the median is what a typical cell got, not
    the mean of a history that may include runs side by side.
    """
    shares = [
        r["cpu_seconds"] / r["seconds"]
        for r in records.values()
        if "cpu_seconds" in r and r.get("seconds", 0) > 0 and "twin" not in r
    ]
    return statistics.median(shares) if shares else None


def cost_table(
    cells: list[Cell], records: dict[str, dict], workers: int | None = None, stand_ins: dict[str, dict] | None = None
) -> str:
    """The per-experiment cost table in Markdown, with a total row (and, given ``workers``, the wall time left);
    ``stand_ins`` as in :func:`cost_rows`."""
    rows = cost_rows(cells, records, stand_ins)
    total = {k: sum(r[k] for r in rows.values()) for k in _FIELDS}
    lines = [
        "| experiment | cells done | CPU-h spent | cells left | CPU-h left (estimated) | left, no finished "
        "cell of their class |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in [*rows.items(), ("**total**", total)]:
        spent = f"{r['spent'] / 3600:.2f}" + (
            f" ({plural(r['wall_only'], 'cell')}: wall time)" if r["wall_only"] else ""
        )
        left = f"{r['estimate'] / 3600:.2f}" + (f" + {r['unmeasured']} not estimated" if r["unmeasured"] else "")
        lines.append(f"| {name} | {r['done']} / {r['cells']} | {spent} | {r['left']} | {left} | {r['unmeasured']} |")
    lines += [
        "",
        "Spent: each finished cell's worker CPU seconds (wall seconds for records older than that field). "
        "Left: the median of finished cells of the same experiment, agent, depth and budget; twins of finished "
        "or scheduled cells cost nothing; cells of a class with no finished cell are not estimated.",
    ]
    if total["stood_in"]:
        lines += [
            "",
            f"{plural(total['stood_in'], 'cell')} of a plugin {'is' if total['stood_in'] == 1 else 'are'} estimated "
            "from the paper agent's cell each mirrors (the same demos and budget): a plugin that trains longer, "
            "or shorter, costs accordingly more or less.",
        ]
    if total["unmeasured"]:
        lines += [
            "",
            f"{plural(total['unmeasured'], 'cell')} left {'has' if total['unmeasured'] == 1 else 'have'} no "
            "estimate: no cell of their class has finished, so the CPU-h left above leaves them out. Run one "
            "cell of a class (one arm, seed and depth) and ask again.",
        ]
    share = cpu_share(records) or cpu_share(stand_ins or {})
    if workers and share and total["estimate"]:
        hours = total["estimate"] / 3600 / (workers * share)
        lines += [
            "",
            f"Wall time left at {workers} workers: {'at least' if total['unmeasured'] else 'about'} {hours:.1f} h, "
            f"at the {share:.2f} CPU per wall second a worker got in a typical finished cell (the median; a machine "
            "shared with other work gives less).",
        ]
    return "\n".join(lines)


def floor_table(rows: dict[str, dict], floors: dict[str, float], peak: float) -> str:
    """The CPU the finished cells spent against their compute floor (:mod:`benchmarks.floor`), per experiment."""
    lines = ["| experiment | CPU-h spent | floor CPU-h | spent / floor |", "|---|---|---|---|"]
    spent_total = floor_total = 0.0
    for name, row in rows.items():
        floor = floors.get(name, 0.0)
        if not row["done"]:
            continue
        spent_total, floor_total = spent_total + row["spent"], floor_total + floor
        ratio = f"{row['spent'] / floor:.1f}" if floor > 0 else "–"
        lines.append(f"| {name} | {row['spent'] / 3600:.2f} | {floor / 3600:.3f} | {ratio} |")
    ratio = f"{spent_total / floor_total:.1f}" if floor_total > 0 else "–"
    lines.append(f"| **total** | {spent_total / 3600:.2f} | {floor_total / 3600:.3f} | {ratio} |")
    lines += [
        "",
        f"Floor: each finished cell's training products (BC, transfer and GRU FLOPs from its recorded steps and "
        f"samples) at this machine's measured matmul peak, {peak / 1e9:.1f} GFLOP/s on one thread, plus its env steps "
        "(RL and evaluation) at raw `mj_step`'s rate for its arm. Elementwise work, demonstrations, plugins' own "
        "training and the humanoid's walk are not in it, so it is a lower bound; a machine busy with other work "
        "measures a lower peak.",
    ]
    return "\n".join(lines)
