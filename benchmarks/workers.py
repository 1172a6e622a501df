"""Worker processes that never outlive the process that started them, and the claim-then-compute step they run."""

from __future__ import annotations

import os
import signal
import threading
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

from benchmarks.experiments.base import TrainingGroup
from benchmarks.lifeline import die_with_parent
from policies.io import write_json_atomic


def init_worker(parent: int) -> None:
    """A pool initializer: Ctrl-C is the main process's to handle; die with it.

    tqdm's bars lock a ``multiprocessing.RLock`` of their own, made in this worker, so it guards nothing beyond it.
    A worker stopped mid-cell never unregisters it, and the resource tracker then warns of "leaked semaphore
    objects" when the run stops; a thread lock serves the worker's bars as well and leaves nothing behind.
    """
    from tqdm import tqdm  # lazy: loads tqdm

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent)
    tqdm.set_lock(threading.RLock())


def run_claimed(runner, cell, block: bool) -> str:
    """Compute ``cell`` with ``runner`` unless it is done; ``"busy"`` if another run holds it and ``block`` is False.

    The one claim-then-compute step of every executor (the local pool's workers and Ray's tasks). A
    :class:`~benchmarks.experiments.base.TrainingGroup` in place of a cell is trained (``"trained"``): its models'
    own locks keep two workers from training one twice.
    """
    if isinstance(cell, TrainingGroup):
        return runner.train_group(cell)
    store = runner.store
    with store.claim(cell, block) as mine:
        if not mine:
            return "busy"
        if store.is_done(cell):  # another run finished it meanwhile
            return "skipped"
        runner.run(cell)
    return "done"


def schedule(cells, submit, wait_any, advance) -> None:
    """The one scheduler loop of every executor (the serial loop, the local pool and Ray).

    Each cell is submitted without blocking on its claim (``submit(cell, False)`` returns
    a hashable handle); ``wait_any(handles)`` returns ``(handle, outcome)`` pairs of some
    that ended, and ``advance(outcome)`` is called as each ends. A cell another run holds
    comes back ``"busy"`` and is put off; once nothing else is pending, the put-off cells
    are submitted again, now waiting for their claims (``submit(cell, True)``), so
    concurrent runs on one folder share the work.
    """
    pending = {submit(cell, False): cell for cell in cells}
    busy = []
    while pending:
        for handle, outcome in wait_any(list(pending)):
            cell = pending.pop(handle)
            if advance(outcome) == "busy":
                busy.append(cell)
        if not pending and busy:
            pending, busy = {submit(cell, True): cell for cell in busy}, []


def run_saved(jobs: dict, compute, runs_dir, workers: int, announce=None) -> None:
    """``compute(*args)`` for each ``name: args`` of ``jobs`` whose ``<runs_dir>/<name>.json`` is missing, in spawned
    workers that die with this process; each result is saved as it ends (a killed study loses no finished run),
    then ``announce(result)`` is called. The study scripts' (convergence, RL search) one resumable loop."""

    runs_dir = Path(runs_dir)
    runs_dir.mkdir(parents=True, exist_ok=True)
    todo = {name: args for name, args in jobs.items() if not (runs_dir / f"{name}.json").is_file()}
    with ProcessPoolExecutor(
        workers, mp_context=get_context("spawn"), initializer=init_worker, initargs=(os.getpid(),)
    ) as pool:
        futures = {pool.submit(compute, *args): name for name, args in todo.items()}
        for future in as_completed(futures):
            result = future.result()
            write_json_atomic(runs_dir / f"{futures[future]}.json", result)
            if announce is not None:
                announce(result)
