"""A process that dies with its parent, however the parent ends: the one thing a spawned worker does first.

Only the standard library is imported here: ``benchmarks/__init__`` calls :func:`die_with_parent` in a spawned
worker before anything else of the suite loads (gymnasium, MuJoCo and torch take seconds on a loaded host, and a
worker stopped in that time would otherwise outlive a killed run).
"""

from __future__ import annotations

import ctypes
import os
import signal
import threading
import time

_PR_SET_PDEATHSIG = 1
_TIED_TO: set[int] = set()  # the parents this process already dies with (one watchdog each)


def die_with_parent(parent: int) -> None:
    """End this worker when ``parent`` ends, however it ends (SIGKILL included).

    Linux: the kernel sends SIGKILL when the parent goes (``PR_SET_PDEATHSIG``);
    anywhere: a watchdog thread exits once the parent pid changes. A second call
    for the same parent does nothing.
    """
    if parent in _TIED_TO:
        return
    _TIED_TO.add(parent)
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()
