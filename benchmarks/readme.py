"""The README's one results table, generated from the committed paper summary.

``python -m benchmarks.readme`` rewrites the table between the README's
``<!-- headline:start -->`` and ``<!-- headline:end -->`` markers; a test
checks that the two agree, so the README never holds a number typed by hand.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from benchmarks.experiments.cross import PAPER as CROSS_PAPER
from benchmarks.experiments.table1 import AGENTS, PAPER_DEPTHS
from benchmarks.experiments.within import PAPER as WITHIN_PAPER
from benchmarks.summary import SummaryError, read_summary
from policies.io import write_text_atomic

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
SUMMARY = ROOT / "results" / "paper" / "summary.json"
START, END = "<!-- headline:start -->", "<!-- headline:end -->"


def headline_table(aggregates: dict) -> str:
    """Table 1's two blocks at K = 1..4, ours (mean [95% CI over arms]) beside the paper's."""
    header = "| K | " + " | ".join(
        f"{block}: {agent}" for block in ("within", "cross") for agent in ("deliberative", "oracle", "reactive")
    )
    lines = [
        header + " | paper within (D / O / R) | paper cross (D / O / R) |",
        "|---" * 9 + "|",
    ]
    for k in PAPER_DEPTHS:
        cells = []
        for block in ("within", "cross"):
            row = aggregates.get(block, {}).get(f"K{k}", {})
            for agent in AGENTS:
                e = row.get(agent)
                cells.append("–" if e is None else f"{e['mean']:.3f} [{e['low']:.2f}, {e['high']:.2f}]")
        papers = [" / ".join(f"{p[a][k - 1]:.3f}" for a in AGENTS) for p in (WITHIN_PAPER, CROSS_PAPER)]
        lines.append(f"| {k} | " + " | ".join(cells + papers) + " |")
    return "\n".join(lines)


def rendered(readme: str, aggregates: dict) -> str:
    """``readme`` with its headline block replaced by the table built from ``aggregates``."""
    try:
        head, rest = readme.split(START, 1)
        _, tail = rest.split(END, 1)
    except ValueError:
        raise SystemExit(f"{README.name} lacks the {START} ... {END} markers") from None
    return f"{head}{START}\n{headline_table(aggregates)}\n{END}{tail}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the README's table is out of date")
    parser.add_argument("--summary", type=Path, default=SUMMARY, help="the summary to read (default: %(default)s)")
    args = parser.parse_args(argv)

    try:
        aggregates = read_summary(args.summary).get("aggregates")
    except SummaryError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not isinstance(aggregates, dict):
        print(
            f"error: {args.summary} holds no 'aggregates' object (the tables' figures); rebuild it with run.py",
            file=sys.stderr,
        )
        return 2
    text = README.read_text()
    new = rendered(text, aggregates)
    if args.check:
        if new != text:
            print(f"{README} is out of date: run python -m benchmarks.readme", file=sys.stderr)
            return 1
        return 0
    if new != text:
        write_text_atomic(README, new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
