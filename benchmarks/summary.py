"""A run's ``summary.json``: what it keeps of each cell's record, and reading it back checked.

The report, the leaderboard, the README's headline table and the math-noise analysis all read summaries through
:func:`read_summary`, so a truncated or hand-edited file is one typed :class:`SummaryError` wherever it is read.
"""

from __future__ import annotations

import json
from pathlib import Path

from benchmarks.cells import record_problem
from policies.io import regular_file_problem
from seqreach_gym.errors import SeqReachError

SUMMARY_DROPS = ("episodes",)  # per-episode arrays stay in the cell files, but for what tables read


def summary_record(record: dict) -> dict:
    """A cell's record as summary.json keeps it: everything the tables read (so they rebuild from it)."""
    out = {k: v for k, v in record.items() if k not in SUMMARY_DROPS}
    episodes = record.get("episodes")
    if episodes is not None:
        out["episodes"] = {k: episodes[k] for k in ("lengths", "subgoals_reached")}
    return out


class SummaryError(SeqReachError, ValueError):
    """A ``summary.json`` that cannot be read as a run's summary; the message names the file and the problem."""


def read_summary(path: Path) -> dict:
    """A run's ``summary.json`` as a dict whose ``cells`` are finished cells' records (the same check a cell file
    gets); :class:`SummaryError` names what is wrong (missing, a folder, not JSON, a record that is no cell)."""
    path = Path(path)
    if (problem := regular_file_problem(path)) is not None:
        raise SummaryError(f"{path} {problem}")
    try:
        summary = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise SummaryError(f"{path} is not readable JSON ({type(exc).__name__}: {exc}); truncated?") from None
    if not isinstance(summary, dict) or not isinstance(summary.get("cells"), list):
        got = (
            f"a JSON {type(summary).__name__}" if not isinstance(summary, dict) else "an object without a 'cells' list"
        )
        raise SummaryError(f"{path} holds {got}; a summary is an object with a 'cells' list of cell records")
    for i, record in enumerate(summary["cells"]):
        if (problem := record_problem(record, None)) is not None:
            raise SummaryError(f"{path}: record {i} is not a finished cell: {problem}")
    return summary


def records_from_summary(path: Path) -> list[dict]:
    """The cell records a ``summary.json`` holds, to rebuild its tables without the cell cache (checked as
    :func:`read_summary` checks them)."""
    return read_summary(path)["cells"]
