"""The benchmark and its tools (``run.py`` and the scripts beside it).

gymnasium-robotics 1.2.x prints a notice about its Adroit envs, which SeqReach never
uses, each time it is imported: in every process, workers included. Importing this
package drops it, so the benchmark's commands print only their own output; the
library (``seqreach_gym``, ``wrappers``, ``policies``) leaves it alone.

A worker that one of the benchmark's process pools spawns re-imports its script, and so
this package, seconds before the pool's initializer runs (torch, MuJoCo). From here on
it dies with the process that spawned it, so a worker stopped during those imports
does not outlive a killed run (the initializer ties it again, which changes nothing).
"""

import multiprocessing
import os

if multiprocessing.current_process().name != "MainProcess":  # a spawned child, still preparing
    from benchmarks.lifeline import die_with_parent  # the standard library only: it ties the worker at once

    die_with_parent(os.getppid())

try:
    import farama_notifications

    farama_notifications.notifications.pop("gymnasium_robotics", None)
except ImportError:  # pragma: no cover - gymnasium always brings it
    pass
