"""SeqReach's main job: the paper's experiments as resumable cells, certified statistics, tables and figures.

    python benchmarks/run.py                       # quick: within, cross and a budget sweep; 3 agents, 3 arms, 1 seed
    python benchmarks/run.py --profile paper       # every experiment at the paper's scale
    python benchmarks/run.py --experiments within,cross --arms panda,ur10e --seeds 0,1
    python benchmarks/run.py --report-only --profile paper

Each cell is computed once and saved under <out>/cells/; rerunning skips the
finished ones, so a killed run resumes where it stopped (Ctrl-C stops it
cleanly; workers never outlive the main process). Two runs on one folder share
its cells. The report uses exactly the cells of the profile and flags given,
whatever else the folder holds; the summary's other records stay in the folder's
cell cache, and the full flags write them back. A plugin run (--agent-plugin)
adds its rows to everything the folder's summary holds, and reports all of it.
Outputs in <out>/: REPORT.md (the findings), tables.md, gate.md, leaderboard.md,
summary.json and each experiment's figures. The quick default takes about two
to four minutes on two cores; --cost estimates any other run first.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import os
import signal
import sys
import tempfile
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context
from pathlib import Path

import benchmarks  # noqa: F401 (importing the package drops gymnasium-robotics' notice)

# isort: split

# Only what parsing the command line needs is imported here, so --help answers at once;
# the experiments (torch, SB3, MuJoCo) load after the arguments are read.
import json
import shutil

from benchmarks.cells import Cell, CellStore, record_problem
from benchmarks.experiments import EXPERIMENTS, grouped_work, make_cells
from benchmarks.plugins import LAYOUT, is_plugin_cell, load_plugin, plugin_cells
from benchmarks.profiles import PROFILES, ProfileError, add_profile_flags, profile_from_args
from benchmarks.provenance import export_commit, provenance_spans, spans_sentence
from benchmarks.ray_executor import address_problem, run_cells_ray
from benchmarks.results import plural
from benchmarks.verify import verify, verify_problems
from benchmarks.workers import init_worker, run_claimed, schedule
from policies.compute import export_math, math_path, pin_math
from policies.config import GROUP_SIZE, group_min, resume_interval
from policies.io import regular_file_problem, sweep_stale_temporaries
from seqreach_gym.errors import PluginError, SeqReachError

_RUNNER = None


def _init_worker(root: str, parent: int | None = None) -> None:
    global _RUNNER
    if parent is not None:  # importing benchmarks already tied it to the run; this adds Ctrl-C
        init_worker(parent)  # ignored here: the main process handles it and stops the workers
    from benchmarks.runner import CellRunner  # lazy: loads torch

    os.environ["SEQREACH_PROGRESS"] = "0"  # one bar, the main process's, over cells
    pin_math()  # the run's math path (inherited in $SEQREACH_MATH), checked; one torch thread
    _RUNNER = CellRunner(CellStore(Path(root)))


def _run_in_worker(cell: Cell, block: bool) -> str:
    """Compute ``cell`` unless it is done; ``"busy"`` if another run holds it and ``block`` is False."""
    return run_claimed(_RUNNER, cell, block)


class Interrupted(BaseException):
    """SIGTERM, as KeyboardInterrupt is SIGINT: a BaseException, so no ``except Exception`` (a plugin's) takes it."""


def _raise_interrupted(signum, frame) -> None:
    raise Interrupted(signal.Signals(signum).name)


def run_cells(
    cells: list[Cell], store: CellStore, workers: int, executor: str = "local", ray_address: str | None = None
) -> dict[str, int]:
    """Compute every unfinished cell, in a local process pool when ``workers > 1``.

    Cells another run is computing are put off to the end and then waited for,
    so concurrent runs on one folder share the work. The BC trainings the cells rest on go first, in groups of one
    shape trained as one stack (:func:`benchmarks.experiments.training_groups`; each model is what training it
    alone gives, so the grouping changes no result). Returns how many cells this run computed (``done``) and found
    finished by another (``skipped``).
    """
    from tqdm import tqdm  # lazy: loads tqdm

    todo = [c for c in cells if not store.is_done(c)]
    work = grouped_work(todo, GROUP_SIZE, group_min())
    bar = tqdm(total=len(cells), initial=len(cells) - len(todo), desc="cells", unit="cell", dynamic_ncols=True)
    counts = {"done": 0, "skipped": 0}

    def advance(outcome: str) -> str:
        if outcome not in ("busy", "trained"):
            counts[outcome] += 1
            bar.update()
        return outcome

    try:
        if executor == "ray":
            run_cells_ray(cells, store, workers, ray_address, advance)
            return counts
        if workers <= 1:
            _init_worker(str(store.root))
            # A handle is the deferred call itself; waiting runs the first pending one, so cells run in order.
            schedule(
                work,
                lambda c, block: functools.partial(_run_in_worker, c, block),
                lambda handles: [(handles[0], handles[0]())],
                advance,
            )
            return counts
        context = get_context("spawn")
        pool = ProcessPoolExecutor(
            workers, mp_context=context, initializer=_init_worker, initargs=(str(store.root), os.getpid())
        )

        def finished(futures):
            done, _ = wait(futures, return_when=FIRST_COMPLETED)
            return [(future, future.result()) for future in done]  # result() re-raises a worker's error here

        try:
            schedule(work, lambda c, block: pool.submit(_run_in_worker, c, block), finished, advance)
        except BaseException:
            for process in list(getattr(pool, "_processes", {}).values()):  # no public terminate before 3.14
                process.terminate()
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
        return counts
    finally:
        bar.close()


def summary_records(out: Path, keep_copy: bool = True) -> dict[str, dict]:
    """The records ``<out>/summary.json`` holds, by cell key (none if it is absent or unreadable).

    An unreadable summary is copied to ``<out>/corrupt/`` first (``keep_copy``; a command that writes nothing,
    such as ``--cost``, only says so): the report rewrites the file, and it may be the only copy of its records.
    """

    path = out / "summary.json"
    if not os.path.lexists(path):
        return {}
    if (problem := regular_file_problem(path)) is not None:
        print(f"warning: {path} is not read: it {problem}", file=sys.stderr)
        return {}
    try:
        cells = json.loads(path.read_text()).get("cells", [])
        return {r["key"]: r for r in cells if isinstance(r, dict) and "key" in r}
    except (OSError, ValueError, AttributeError, TypeError) as exc:
        why = f"it is unreadable ({type(exc).__name__})"
        if keep_copy:
            _preserve_summary(out, why)
        else:
            print(f"warning: {path} is not read: {why}", file=sys.stderr)
        return {}


_PRESERVED: dict[tuple, Path] = {}  # (summary path, mtime, size) -> its copy: one copy of one version per run


def _preserve_summary(out: Path, why: str) -> Path:
    """Copy ``<out>/summary.json`` into ``<out>/corrupt/`` (the report will rewrite it) and say so; a version this
    process already kept is not copied twice."""

    stat = (out / "summary.json").stat()
    version = (str((out / "summary.json").resolve()), stat.st_mtime_ns, stat.st_size)
    if (kept := _PRESERVED.get(version)) is not None and kept.is_file():
        print(f"warning: {out / 'summary.json'} is kept as {kept} already: {why}", file=sys.stderr)
        return kept
    folder = out / "corrupt"
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / f"summary.json.{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"
    shutil.copy2(out / "summary.json", target)
    _PRESERVED[version] = target
    print(f"warning: {out / 'summary.json'} kept as {target}: {why}", file=sys.stderr)
    return target


def restore_from_summary(store: CellStore, records: dict[str, dict]) -> int:
    """Write back every finished cell of the summary's ``records`` whose file is missing; returns how many.

    A published run commits its summary (every cell's record) but not its cell
    cache, so a fresh checkout resumes from it instead of recomputing. Every
    record is restored, not only the cells of this run's flags: the report
    rewrites the summary with this run's cells alone, and the cache is then
    where the others live on (a report-only run with the full flags writes
    them back). Records that are not finished cells are named, and the
    summary is kept in ``corrupt/`` before anything rewrites it.
    """

    restored, bad = 0, []
    for key, record in records.items():
        try:
            cell = Cell.from_dict(record["cell"])
        except (KeyError, TypeError, ValueError, AttributeError):
            bad.append(f"{key}: no cell description that makes a cell")
            continue
        path = store.path(cell)
        if os.path.lexists(path):  # a file of its own (a bad one is set aside when read)
            continue
        if (problem := record_problem(record, path)) is not None:
            bad.append(f"{key}: {problem}")
            continue
        store.write(cell, {k: v for k, v in record.items() if k not in ("cell", "key")})
        restored += 1
    if bad:
        _preserve_summary(
            store.root,
            f"{len(bad)} of its records are not finished cells and are not restored: "
            + "; ".join(bad[:5])
            + (f"; and {len(bad) - 5} more" if len(bad) > 5 else ""),
        )
    return restored


COMMITTED = Path(__file__).resolve().parents[1] / "results"  # the published profiles' summaries, in a checkout


def _committed_baseline(profile: str, out: Path, store: CellStore, baseline: list[Cell]) -> int:
    """Restore the paper agents' cells a plugin's rows are compared with from the committed
    ``results/<profile>/summary.json`` when ``out`` is another folder; returns how many."""
    committed = COMMITTED / profile
    if not (committed / "summary.json").is_file() or committed.resolve() == out.resolve():
        return 0
    records = summary_records(committed, keep_copy=False)
    wanted = {c.key for c in baseline if not store.is_done(c)}
    return restore_from_summary(store, {k: r for k, r in records.items() if k in wanted})


def _stand_ins(plugin, baseline: list[Cell], store: CellStore, published: dict[str, dict], profile: str) -> dict:
    """For ``--cost`` of a trained plugin: each of its cells' key -> the finished record of the paper agent's cell it
    mirrors (the cache, the folder's summary, else the committed one), which trained on the same demos and budget."""

    if not plugin.trained:
        return {}
    committed = COMMITTED / profile
    records = summary_records(committed, keep_copy=False) if (committed / "summary.json").is_file() else {}
    found = {}
    for cell in baseline:
        if LAYOUT.get(cell.experiment) == cell.agent:
            record = store.read(cell) or published.get(cell.key) or records.get(cell.key)
            if record is not None:
                found[plugin.cell_for(cell).key] = record
    return found


def _name_holder(plugin, store: CellStore, published: dict[str, dict]) -> str | None:
    """The source of another plugin whose rows already hold ``plugin``'s name in the folder, or None (a new version
    of the same plugin replaces its rows)."""

    for record in [*published.values(), *store.read_all()]:
        cell = record.get("cell")
        if isinstance(cell, dict) and cell.get("agent") == plugin.name and is_plugin_cell(cell):
            spec = cell["tuning"].get("plugin")
            if spec != plugin.spec:
                return spec
    return None


def _cached(store: CellStore, record: dict) -> bool:
    """Whether the cell of a summary's ``record`` is a finished cell file in ``store``."""
    try:
        return store.read(Cell.from_dict(record["cell"])) is not None
    except (KeyError, TypeError, ValueError, AttributeError):
        return False


def _kept_plugin_records(published: dict[str, dict], have: set[str]) -> list[dict]:
    """The summary's plugin rows: a run of the paper's agents keeps them (they are rows of the same protocol)."""

    return [
        r
        for key, r in published.items()
        if key not in have and isinstance(r.get("cell"), dict) and is_plugin_cell(r["cell"])
    ]


def _merged(published: dict[str, dict], *groups: list[dict]) -> list[dict]:
    """One record per cell key, later groups winning; a plugin's rows of an older version of its source give way to
    the newest group's version of that plugin."""

    def version(record: dict) -> tuple[str, str] | None:
        cell = record["cell"]
        return (cell["agent"], cell["tuning"]["digest"]) if is_plugin_cell(cell) else None

    merged = dict(published)
    for group in groups:
        current = {v for r in group if (v := version(r)) is not None}
        names = {name for name, _ in current}
        stale = {k for k, r in merged.items() if (v := version(r)) is not None and v[0] in names and v not in current}
        merged = {k: r for k, r in merged.items() if k not in stale}
        merged.update({r["key"]: r for r in group})
    return list(merged.values())


STORE_FOLDERS = ("cells", "cache", "locks", "corrupt")  # what a CellStore writes under --out
REPORT_FILES = ("summary.json", "tables.md", "gate.md", "REPORT.md", "leaderboard.md")  # and each figure


def _check_out(out: Path) -> str | None:
    """Why results cannot be written to ``out`` (or to the store's folders in it), or None."""
    if out.exists() and not out.is_dir():
        return f"--out: {out} is a file, not a folder"
    for folder in (out, *(out / name for name in STORE_FOLDERS)):
        if folder.exists() and not folder.is_dir():
            return f"--out: cannot write to {out} ({folder} is a file, not a folder)"
        if folder != out and not folder.exists():
            continue
        probe = folder
        while not probe.exists() and probe.parent != probe:  # a folder to be made: its nearest existing parent
            probe = probe.parent
        try:  # nothing is made here: a run refused for another flag leaves no empty folder behind
            if not probe.is_dir():
                return f"--out: cannot make {folder} ({probe} is a file, not a folder)"
            with tempfile.NamedTemporaryFile(dir=probe, prefix=".write-check-"):
                pass
        except OSError as exc:
            return f"--out: cannot write to {folder} ({exc.strerror or exc})"

    outputs = [*REPORT_FILES, *(name for e in EXPERIMENTS.values() for name in e.figures)]
    for name in outputs:  # the report replaces each of these files; it cannot replace a folder or a FIFO
        path = out / name
        if os.path.lexists(path) and (problem := regular_file_problem(path)) is not None:
            return f"--out: cannot write the report's {name}: {path} {problem}"
    return None


def _out_folder(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("give a folder; an empty --out would write into the current directory")
    return Path(text)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--profile", choices=sorted(PROFILES), default="quick")
    add_profile_flags(parser)
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help="worker processes (>= 1)")
    parser.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help="local: a process pool; ray: cells as Ray tasks (pip install -e '.[ray]')",
    )
    parser.add_argument(
        "--ray-address", help="an existing Ray cluster (default: start a local instance with --workers CPUs)"
    )
    parser.add_argument(
        "--agent-plugin",
        metavar="SPEC",
        help="score your own agent: MODULE:FUNC, a factory build(key, demos, seed, config) trained under the "
        "protocol; or a ready agent (MODULE:OBJ, a .safetensors checkpoint, ALGO:PATH.zip); see benchmarks/plugins.py",
    )
    parser.add_argument("--agent-name", metavar="NAME", help="the plugin's row name (with --agent-plugin)")
    parser.add_argument(
        "--agent-env-id",
        metavar="ENV_ID",
        help="the task an SB3 model (ALGO:PATH.zip) was trained on, where its file and folder are not named after it",
    )
    parser.add_argument(
        "--agent-vecnormalize",
        metavar="PATH",
        help="an SB3 model's VecNormalize statistics (a pickle: trusted files only), where they are not the RL Zoo's "
        "<folder>/<env_id>/vecnormalize.pkl",
    )
    parser.add_argument("--out", type=_out_folder, help="output folder (default: results/<profile>)")
    parser.add_argument("--report-only", action="store_true", help="rebuild tables and figures from saved cells")
    parser.add_argument(
        "--cost",
        action="store_true",
        help="print the CPU time the profile's finished cells took and an estimate of what is left; runs nothing",
    )
    parser.add_argument(
        "--verify",
        nargs="+",
        metavar="KEY",
        help="recompute these cells of <out>/summary.json from nothing in a scratch folder and say, per cell, whether "
        "it comes out identical (and which episodes differ); writes nothing in <out>; exit status 1 if any differs",
    )
    return parser


def _verify(keys: list[str], out: Path, args: argparse.Namespace) -> int:
    """``--verify``: recompute ``keys`` of ``<out>/summary.json`` in a scratch folder and compare them."""
    records = summary_records(out, keep_copy=False)
    if problems := verify_problems(keys, records, out / "summary.json"):
        return _fail(problems)
    print(
        f"verifying {plural(len(keys), 'cell')} of {out / 'summary.json'}: each recomputed from nothing in a scratch "
        f"folder on math path {math_path()}; {out} is not written"
    )
    previous = signal.signal(signal.SIGTERM, _raise_interrupted)
    try:
        different = verify(keys, records, lambda cells, store: run_cells(cells, store, args.workers, args.executor))
    except (KeyboardInterrupt, Interrupted):
        print("\ninterrupted: nothing was written; the scratch folder is removed", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(f"{len(keys) - different} of {len(keys)} identical")
    return 1 if different else 0


def _fail(lines: list[str]) -> int:
    for line in lines:
        print(f"error: {line}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    try:  # first: this process's torch, its workers and Ray tasks compute on the run's math path
        export_math()
    except SeqReachError as exc:
        return _fail([str(exc)])

    export_commit()  # each cell records the commit the run started at

    problems = []
    try:
        profile = profile_from_args(
            PROFILES[args.profile], args, {name: tuple(e.agents) for name, e in EXPERIMENTS.items()}
        )
    except ProfileError as exc:
        problems += exc.problems
    if args.workers < 1:
        problems.append(f"--workers: must be >= 1, got {args.workers}")
    if args.ray_address and args.executor != "ray":
        problems.append(f"--ray-address: only read with --executor ray (this run uses --executor {args.executor})")
    elif args.ray_address and not (args.report_only or args.cost):
        if (problem := address_problem(args.ray_address)) is not None:
            problems.append(problem)

    try:  # read by every training's resume points, so a bad value fails here rather than in a worker
        resume_interval()
    except SeqReachError as exc:
        problems.append(str(exc))
    plugin = None
    if (args.agent_plugin is None) != (args.agent_name is None):
        problems.append("--agent-plugin and --agent-name go together: the plugin and its row's name")
    elif args.agent_plugin is not None and not problems:
        if not set(profile.experiments) & set(LAYOUT):
            problems.append(f"--agent-plugin: a plugin's row joins {', '.join(LAYOUT)}; choose one with --experiments")
        else:
            taken = tuple(sorted({a for e in EXPERIMENTS.values() for a in e.agents}))
            try:
                plugin = load_plugin(
                    args.agent_plugin,
                    args.agent_name,
                    taken,
                    env_id=args.agent_env_id,
                    vecnormalize=args.agent_vecnormalize,
                    unpickle=not args.cost,  # --cost runs nothing, and an SB3 model is a pickle
                )
            except SeqReachError as exc:
                problems.append(str(exc))
    elif args.agent_env_id is not None or args.agent_vecnormalize is not None:
        problems.append("--agent-env-id and --agent-vecnormalize go with --agent-plugin ALGO:PATH.zip")
    out = args.out or Path("results") / args.profile
    if args.verify is not None:
        if args.report_only or args.cost or plugin is not None:
            problems.append("--verify recomputes committed cells alone: not with --report-only, --cost or a plugin")
        if problems:
            return _fail(problems)
        return _verify(args.verify, out, args)
    if args.report_only or (args.cost and plugin is None):  # a plugin's cost reads the committed paper cells
        if not (out / "cells").is_dir() and not (out / "summary.json").is_file():
            flag = "--cost" if args.cost else "--report-only"
            problems.append(f"{flag}: {out} holds no cells and no summary.json; run without {flag} first")
        elif args.report_only and (problem := _check_out(out)) is not None:  # the report is written there
            problems.append(problem)
    elif (problem := _check_out(out)) is not None:
        problems.append(problem)
    if problems:
        return _fail(problems)

    if not args.cost:  # what a killed run or report was writing (a figure, a cell, a cached model)
        for stale in sweep_stale_temporaries(out):
            print(f"removed {stale}, left by a writer that was killed", file=sys.stderr)
    store = CellStore(out)
    start = time.perf_counter()
    cells = make_cells(profile)
    published = summary_records(out, keep_copy=not args.cost)  # read once: the report below rewrites it
    baseline: list[Cell] = []
    if plugin is not None:
        # The paper agents' cells are read (the cache, else the committed summary), never computed: only the
        # plugin's cells run, each mirroring a paper agent's cell of the same arms, seeds and episodes.

        baseline = cells
        cells = plugin_cells(plugin, make_cells(dataclasses.replace(profile, agents=())))
        if not cells:
            return _fail(
                [
                    f"--agent-plugin {args.agent_plugin} serves none of this run's tasks (its view: {plugin.view}"
                    + (f"; trained on {plugin.task}" if plugin.task is not None else "")
                    + "); give the arms and depths it acts in"
                ]
            )
        if (holder := _name_holder(plugin, store, published)) is not None:
            return _fail(
                [
                    f"--agent-name {plugin.name!r} is held in {out} by another plugin ({holder}), not {plugin.spec}; "
                    "choose another name, or another --out"
                ]
            )
    if args.cost:
        from benchmarks.cost import cost_table  # lazy: loads the experiment records

        records = {c.key: r for c in cells if (r := store.read(c) or published.get(c.key)) is not None}
        print(f"{len(cells)} cells of the {args.profile} profile as flagged, in {out}:")
        stand_ins = _stand_ins(plugin, baseline, store, published, args.profile) if plugin is not None else None
        print(cost_table(cells, records, workers=args.workers, stand_ins=stand_ins))
        if records:
            from benchmarks.cost import cost_rows, floor_table  # lazy: loads the experiment records
            from benchmarks.floor import floor_by_experiment  # lazy: loads torch

            pin_math()  # the peak is measured on the run's math path
            floors, peak = floor_by_experiment(cells, records)
            print("\nAgainst the compute floor:\n" + floor_table(cost_rows(cells, records, stand_ins), floors, peak))
        if records:
            print(
                f"\nProvenance of the {plural(len(records), 'finished cell')}: "
                + spans_sentence(provenance_spans(records.values()))
            )
        return 0
    restored = restore_from_summary(store, published)
    if restored:
        print(f"restored {plural(restored, 'finished cell')} from {out / 'summary.json'} (their files were not here)")
    if plugin is not None and (committed := _committed_baseline(args.profile, out, store, baseline)):
        print(
            f"restored {plural(committed, 'paper agent cell')} from the committed results/{args.profile}/summary.json"
        )
    from benchmarks.experiments.recurrent import restore_tunings  # lazy: loads the experiment records
    from benchmarks.runner import CellRunner  # lazy: loads torch

    if tunings := restore_tunings(CellRunner(store), cells, published):
        arms = f"{tunings} arm{'s' * (tunings != 1)}"
        print(f"restored the GRU tunings of {arms} from what their finished tuned cells record")
    if not args.report_only:
        print(
            f"{len(cells)} cells ({', '.join(profile.experiments)}; arms {', '.join(profile.arms)}; "
            f"K {profile.depths}; seeds {profile.seeds}; {profile.n_demos} demos; {profile.n_episodes} "
            f"episodes) -> {out}"
        )
        previous = {s: signal.signal(s, _raise_interrupted) for s in (signal.SIGTERM,)}
        try:
            counts = run_cells(cells, store, args.workers, args.executor, args.ray_address)
            print(
                f"computed {plural(counts['done'], 'cell')} here; {counts['skipped']} "
                f"{'was' if counts['skipped'] == 1 else 'were'} finished by another run meanwhile"
            )
        except PluginError as exc:  # an outside agent failed in a cell: say which, keep every finished cell
            done = sum(store.is_done(c) for c in cells)
            return _fail([str(exc), f"{done} of {len(cells)} cells are saved in {out / 'cells'} and kept"])
        except (KeyboardInterrupt, Interrupted):
            done = sum(store.is_done(c) for c in cells)
            print(
                f"\ninterrupted: {done} of {len(cells)} cells are saved in {out / 'cells'}; "
                "run the same command again to resume",
                file=sys.stderr,
            )
            return 130
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
    records = [r for r in (store.read(c) for c in cells) if r is not None]
    own = len(records)  # this run's own cells; the plugin rows and baseline merged in below are not among them
    if plugin is not None:
        missing = sum(store.read(c) is None for c in baseline)
        if missing:
            print(
                f"note: {missing} of the paper agents' {len(baseline)} cells are neither cached nor in the summary; "
                "the plugin's rows are compared where both exist"
            )
        # Everything the summary held stays in it: the plugin's cells join the published ones.
        records = _merged(published, [r for r in (store.read(c) for c in baseline) if r is not None], records)
    else:
        records = _merged({}, records, _kept_plugin_records(published, {r["key"] for r in records}))
    if not records:
        return _fail(
            [
                f"--report-only: none of this profile's {len(cells)} cells is in {out}; "
                "give the flags of the run to report (e.g. --profile paper)"
            ]
        )
    from benchmarks.report import build_report  # lazy: loads the experiment records

    others = len(store.read_all()) - len(records)
    dropped = set(published) - {r["key"] for r in records}
    uncached = [k for k in sorted(dropped) if not _cached(store, published[k])]
    if uncached:  # the summary is their only copy: keep it before the report rewrites it
        _preserve_summary(out, f"{len(uncached)} of the records this report leaves out are in no cell file")
    summary = build_report(records, out)
    for row in summary["gate"]:  # the verdicts; the findings and tables are in the files
        print(f"gate: {row['claim']}: {row['verdict']}")
    if own < len(cells):
        print(f"note: {own} of this run's {len(cells)} cells are done; the tables cover those")
    if others:
        print(
            f"note: {others} other cells in {out / 'cells'} belong to other configurations and are not in this report"
        )
    if dropped:
        print(
            f"note: {out / 'summary.json'} held {len(dropped)} records this run's flags do not cover, and now "
            f"holds only this report's; {len(dropped) - len(uncached)} of them are cells in {out / 'cells'}"
            + (f" ({len(uncached)} more only in the copy kept in {out / 'corrupt'})" if uncached else "")
            + ", and a report-only run with the full run's flags (e.g. --profile paper --report-only) writes them "
            "all back"
        )
    print(f"wrote {out}/: {', '.join([*REPORT_FILES, *summary['figures']])} ({time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
