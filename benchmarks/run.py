"""SeqReach's main job: the paper's Tables 1-4 and Figures 1-2, with certified statistics.

    python benchmarks/run.py                       # quick: within, 3 agents, 3 arms, K=1..4, 1 seed
    python benchmarks/run.py --profile paper       # all five experiments at the paper's scale
    python benchmarks/run.py --experiments within,cross --arms panda,ur10e --seeds 0,1
    python benchmarks/run.py --report-only --out results/paper

Each cell is computed once and saved under <out>/cells/; rerunning skips the
finished ones, so a killed run resumes where it stopped. Outputs in <out>/:
summary.json, tables.md, gate.md, fig1a.png, fig1b.png, fig2.png.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.cells import Cell, CellStore  # noqa: E402
from benchmarks.experiments import EXPERIMENTS, PROFILES, CellRunner, Profile, make_cells  # noqa: E402
from benchmarks.report import build_report  # noqa: E402
from policies import AgentConfig  # noqa: E402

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


def profile_from_args(args: argparse.Namespace) -> Profile:
    profile = PROFILES[args.profile]
    changes = {}
    if args.experiments:
        unknown = set(args.experiments.split(",")) - set(EXPERIMENTS)
        if unknown:
            raise SystemExit(f"unknown experiments {sorted(unknown)}; choose from {', '.join(EXPERIMENTS)}")
        changes["experiments"] = tuple(args.experiments.split(","))
    if args.arms:
        changes["arms"] = tuple(args.arms.split(","))
    if args.depths:
        changes["depths"] = tuple(int(k) for k in args.depths.split(","))
    if args.seeds:
        changes["seeds"] = tuple(int(s) for s in args.seeds.split(","))
    if args.episodes:
        changes["n_episodes"] = args.episodes
    if args.demos:
        changes["n_demos"] = args.demos
    if args.budgets:
        changes["budgets"] = tuple(int(b) for b in args.budgets.split(","))
    if args.epochs:
        changes["config"] = dataclasses.replace(AgentConfig(), n_epochs=args.epochs)
    if args.tuned_seeds:
        changes["tuned_seeds"] = tuple(int(s) for s in args.tuned_seeds.split(","))
    if args.tune_grid:
        hidden, lrs, epochs = args.tune_grid.split(":")
        changes["tuned_grid"] = tuple(sorted({
            "hidden_sizes": tuple(int(h) for h in hidden.split(",")),
            "lrs": tuple(float(x) for x in lrs.split(",")),
            "epochs": int(epochs),
        }.items()))
    return dataclasses.replace(profile, **changes)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--profile", choices=sorted(PROFILES), default="quick")
    parser.add_argument("--experiments", help=f"comma-separated subset of {','.join(EXPERIMENTS)}")
    parser.add_argument("--arms", help="comma-separated arms (default: the profile's)")
    parser.add_argument("--depths", help="comma-separated depths K")
    parser.add_argument("--seeds", help="comma-separated training seeds")
    parser.add_argument("--episodes", type=int, help="evaluation episodes per cell")
    parser.add_argument("--demos", type=int, help="expert rollouts per agent (budget experiment varies it)")
    parser.add_argument("--budgets", help="comma-separated rollout budgets of the budget experiment")
    parser.add_argument("--epochs", type=int, help="BC epoch budget (shared by every agent)")
    parser.add_argument("--tune-grid", help="tuned-GRU grid as HIDDEN,..:LR,..:EPOCHS (default 128,256,512:0.001,0.0003:200)")
    parser.add_argument("--tuned-seeds", help="which of --seeds the tuned GRU trains on (default 0: the paper trains its chosen config once per depth)")
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument("--out", type=Path, help="output folder (default: results/<profile>)")
    parser.add_argument("--report-only", action="store_true", help="rebuild tables and figures from saved cells")
    args = parser.parse_args(argv)
    out = args.out or Path("results") / args.profile
    store = CellStore(out)
    start = time.perf_counter()
    if not args.report_only:
        profile = profile_from_args(args)
        cells = make_cells(profile)
        print(f"{len(cells)} cells ({', '.join(profile.experiments)}; arms {', '.join(profile.arms)}; "
              f"K {profile.depths}; seeds {profile.seeds}; {profile.n_demos} demos; {profile.n_episodes} episodes) -> {out}")
        run_cells(cells, store, args.workers)
    records = store.read_all()
    build_report(records, out)
    print((out / "tables.md").read_text())
    print((out / "gate.md").read_text())
    print(f"wrote {out}/summary.json, tables.md, gate.md, fig1a.png, fig1b.png, fig2.png ({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
