"""Test set-up: the offline Menagerie copy beside the checkout, headless rendering."""

import os
from pathlib import Path

import pytest

_SHARED_MENAGERIE = Path(__file__).resolve().parents[1].parent / "shared" / "menagerie"
if "MENAGERIE_ROOT" not in os.environ and _SHARED_MENAGERIE.is_dir():
    os.environ["MENAGERIE_ROOT"] = str(_SHARED_MENAGERIE)
os.environ.setdefault("MUJOCO_GL", "egl")

# pytest-xdist runs one worker per core (-n auto), and torch's default of one thread per core in each of them
# oversubscribes the cores: their OpenMP threads spin against each other (the README's PPO line took 22 s instead of
# 3.5 s on a busy 2-core machine). Each worker gets its share of the cores, and the subprocesses the tests start
# inherit it. Only a worker sets it: the controller loads this file first, and its environment is the workers' (had
# it set the variable, the workers would take its whole-machine value for a user's). A user's own setting wins.
if "PYTEST_XDIST_WORKER_COUNT" in os.environ:
    _CORES = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    os.environ.setdefault("OMP_NUM_THREADS", str(max(1, _CORES // int(os.environ["PYTEST_XDIST_WORKER_COUNT"]))))


@pytest.fixture(autouse=True, scope="session")
def _torch_threads_per_worker():
    """OMP_NUM_THREADS only reaches a torch imported after it was set; set the share on this process's torch too."""
    if "OMP_NUM_THREADS" in os.environ:
        import torch

        torch.set_num_threads(int(os.environ["OMP_NUM_THREADS"]))
    yield


@pytest.fixture(autouse=True, scope="session")
def _sb3_logs_in_the_session_tmp(tmp_path_factory):
    """SB3's learn() without a logger makes an SB3-<time> folder in /tmp; keep the tests' inside pytest's tmp."""
    if "SB3_LOGDIR" not in os.environ:
        os.environ["SB3_LOGDIR"] = str(tmp_path_factory.mktemp("sb3-logs"))
    yield
