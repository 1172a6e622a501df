"""SeqReach's main job: the paper's experiments as resumable cells, certified statistics, tables and figures.

    python benchmarks/run.py                       # quick: within, 3 agents, 3 arms, K=1..4, 1 seed
    python benchmarks/run.py --profile paper       # every experiment at the paper's scale
    python benchmarks/run.py --experiments within,cross --arms panda,ur10e --seeds 0,1
    python benchmarks/run.py --report-only --out results/paper

Each cell is computed once and saved under <out>/cells/; rerunning skips the
finished ones, so a killed run resumes where it stopped. Outputs in <out>/:
summary.json, tables.md, gate.md and each experiment's figures.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context
from pathlib import Path

# Run as a script, this folder would come first on sys.path and its modules could shadow the
# standard library; the project root takes its place.
sys.path[0] = str(Path(__file__).resolve().parents[1])

from benchmarks.cells import Cell, CellStore  # noqa: E402
from benchmarks.experiments import EXPERIMENTS, make_cells  # noqa: E402
from benchmarks.profiles import PROFILES, ProfileError, add_profile_flags, profile_from_args  # noqa: E402
from benchmarks.report import build_report  # noqa: E402
from benchmarks.runner import CellRunner  # noqa: E402

_RUNNER: CellRunner | None = None


def _init_worker(root: str) -> None:
    global _RUNNER
    import torch

    torch.set_num_threads(1)
    _RUNNER = CellRunner(CellStore(Path(root)))


def _run_in_worker(cell: Cell) -> str:
    _RUNNER.run(cell)
    return cell.key


def run_cells(cells: list[Cell], store: CellStore, workers: int) -> None:
    """Compute every unfinished cell, in a local process pool when ``workers > 1``."""
    from tqdm import tqdm

    todo = [c for c in cells if not store.is_done(c)]
    bar = tqdm(total=len(cells), initial=len(cells) - len(todo), desc="cells", unit="cell", dynamic_ncols=True)
    if workers <= 1:
        _init_worker(str(store.root))
        for cell in todo:
            bar.set_postfix_str(cell.key[:40])
            _run_in_worker(cell)
            bar.update()
    else:
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn"), initializer=_init_worker, initargs=(str(store.root),)) as pool:
            pending = {pool.submit(_run_in_worker, c) for c in todo}
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    future.result()  # re-raise a worker's error here
                    bar.update()
    bar.close()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--profile", choices=sorted(PROFILES), default="quick")
    add_profile_flags(parser)
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument("--out", type=Path, help="output folder (default: results/<profile>)")
    parser.add_argument("--report-only", action="store_true", help="rebuild tables and figures from saved cells")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        profile = profile_from_args(PROFILES[args.profile], args, tuple(EXPERIMENTS))
    except ProfileError as exc:
        for line in exc.problems:
            print(f"error: {line}", file=sys.stderr)
        return 2
    out = args.out or Path("results") / args.profile
    store = CellStore(out)
    start = time.perf_counter()
    if not args.report_only:
        cells = make_cells(profile)
        print(f"{len(cells)} cells ({', '.join(profile.experiments)}; arms {', '.join(profile.arms)}; "
              f"K {profile.depths}; seeds {profile.seeds}; {profile.n_demos} demos; {profile.n_episodes} episodes) -> {out}")
        run_cells(cells, store, args.workers)
    summary = build_report(store.read_all(), out)
    print((out / "tables.md").read_text())
    print((out / "gate.md").read_text())
    print(f"wrote {out}/summary.json, tables.md, gate.md, {', '.join(summary['figures'])} ({time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
