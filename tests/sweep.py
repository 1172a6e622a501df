"""Which registered ids a checker sweep runs by default, and which only in the slow run.

A sweep over every id (hundreds of ``gym.make`` envs through both env checkers) is most of the default run's time
and finds little the next id would not: ids share their code by arm, depth, view and task family. The default run
keeps a covering sample, the first id (in registration order) that brings an arm, depth, view, task family or
(view, depth) pair not seen yet; every other id runs in the slow run, which CI runs too.
"""

import pytest

from seqreach_gym import TaskKey


def _features(name: str) -> set:
    key = TaskKey.parse(name)
    return {("arm", key.arm), ("depth", key.depth), ("view", key.view), ("task", key.task), (key.view, key.depth)}


def covering(ids) -> list[str]:
    """The covering sample of ``ids``, in their order."""
    seen, chosen = set(), []
    for name in ids:
        new = _features(name) - seen
        if new:
            chosen.append(name)
            seen |= new
    return chosen


def sweep(ids) -> list:
    """``ids`` as pytest params: the :func:`covering` sample as they are, the rest marked ``slow``."""
    ids = list(ids)
    sample = set(covering(ids))
    return [pytest.param(name, id=name, marks=() if name in sample else pytest.mark.slow) for name in ids]
