"""Cells as Ray tasks (``--executor ray``): the same cells, keys, atomic results and resume as the local pool.

Each task computes one cell against the shared output folder, claiming it with
the same lock as the local pool, so concurrent runs and both executors share
the work, and shared artifacts (demos, source agents, skills, tunings) are
built once under their locks. Results are identical to the local pool's: a
cell depends only on its own key. A task whose worker dies is retried by Ray;
finished cells are already on disk.

Without ``--ray-address`` a local Ray instance starts with one CPU per worker;
with one, the cluster's nodes must see the output folder (a shared
filesystem) and have the project installed. Ray is optional:
``pip install -e ".[ray]"``.
"""

from __future__ import annotations

import os
import socket
import sys
from pathlib import Path

from benchmarks.cells import CellStore
from benchmarks.experiments import grouped_work
from benchmarks.provenance import COMMIT_ENV
from benchmarks.workers import run_claimed, schedule
from policies.config import GROUP_SIZE, group_min

ROOT = Path(__file__).resolve().parents[1]
_RUNNER = None


def _run_cell(root: str, cell, block: bool) -> str:
    """A Ray task: compute ``cell`` unless it is done or (``block`` False) another run holds it."""
    global _RUNNER
    if _RUNNER is None or str(_RUNNER.store.root) != root:
        from benchmarks.runner import CellRunner  # lazy: loads torch
        from policies.compute import pin_math  # lazy: loads gymnasium-robotics

        pin_math()  # the driver's math path, passed in $SEQREACH_MATH and its variables; checked
        _RUNNER = CellRunner(CellStore(Path(root)))

    return run_claimed(_RUNNER, cell, block)


CONNECT_TIMEOUT_S = 5.0


def address_problem(address: str, timeout: float = CONNECT_TIMEOUT_S) -> str | None:
    """Why nothing answers at a ``--ray-address`` of the form ``[ray://]host:port``, or None (Ray's own names, such as
    ``auto``, are left to Ray). Ray itself retries an unreachable address for minutes; this asks once, briefly."""

    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    if not sep or not port.isdigit():
        return None
    try:
        with socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout):
            return None
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        return f"--ray-address: no Ray cluster answers at {address} ({why} within {timeout:g} s)"


def ray_options(workers: int, address: str | None) -> dict:
    """``ray.init`` keywords for a run: its tasks get the run's environment (the checkout on their path, the
    models, headless rendering, the math path's variables and the commit), a local cluster ``workers`` CPUs."""
    from policies.compute import MATH_ENV, MATH_VARIABLES  # lazy: loads gymnasium-robotics

    env_vars = {"PYTHONPATH": os.pathsep.join([str(ROOT), *sys.path[1:]]), "SEQREACH_PROGRESS": "0"}
    for name in ("MENAGERIE_ROOT", "MUJOCO_GL", *MATH_VARIABLES, MATH_ENV, COMMIT_ENV):
        if os.environ.get(name):
            env_vars[name] = os.environ[name]
    options = {
        "runtime_env": {"env_vars": env_vars},
        "include_dashboard": False,
        "log_to_driver": False,
        "ignore_reinit_error": True,
    }
    return {"address": address, **options} if address else {"num_cpus": workers, **options}


def run_cells_ray(cells: list, store, workers: int, address: str | None, advance) -> None:
    """Compute every unfinished cell as a Ray task; ``advance(outcome)`` is called as each ends."""
    try:
        import ray  # lazy: loads Ray (an extra)
    except ImportError:
        raise SystemExit('error: --executor ray needs Ray: pip install -e ".[ray]"') from None
    ray.init(**ray_options(workers, address))
    task = ray.remote(num_cpus=1, max_retries=3, retry_exceptions=False)(_run_cell)
    try:

        def finished(refs):
            done, _ = ray.wait(refs, num_returns=1)
            return [(ref, ray.get(ref)) for ref in done]

        todo = [c for c in cells if not store.is_done(c)]
        work = grouped_work(todo, GROUP_SIZE, group_min())  # as the local pool runs them
        schedule(work, lambda cell, block: task.remote(str(store.root), cell, block), finished, advance)
    finally:
        ray.shutdown()
