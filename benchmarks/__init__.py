"""The benchmark and its tools (``run.py`` and the scripts beside it).

gymnasium-robotics 1.2.x prints a notice about its Adroit envs, which SeqReach never
uses, each time it is imported: in every process, workers included. Importing this
package drops it, so the benchmark's commands print only their own output; the
library (``seqreach_gym``, ``wrappers``, ``policies``) leaves it alone.
"""

try:
    import farama_notifications

    farama_notifications.notifications.pop("gymnasium_robotics", None)
except ImportError:  # pragma: no cover - gymnasium always brings it
    pass
