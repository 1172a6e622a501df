"""Depth past four: the within experiment at K = 6 and 8 (beyond the paper).

The paper claims the deliberative advantage compounds with depth; these cells
test it. They are within-morphology cells (``experiment == "within"``) at the
deeper depths, so Table 1 and Figure 1a extend to them: the deliberative agent
on each depth's own demonstrations and the one depth-4 skill, the oracle-flat
and reactive agents on depth-K demonstrations, and the expert. ``--depths``
values above four replace the default deep depths (``--depths 1,2,3,4,6,8,10``);
a cell both experiments name runs once.
"""

from __future__ import annotations

import dataclasses

from benchmarks.experiments.base import Experiment, agent_sweep
from benchmarks.experiments.table1 import AGENTS, EXTRA_ROWS

DEEP_DEPTHS = (6, 8)
BUILDERS = {**AGENTS, "deliberative_k4": EXTRA_ROWS["deliberative_k4"][1], "expert": EXTRA_ROWS["expert"][1]}


def cells(profile):
    deep = dataclasses.replace(profile, depths=tuple(k for k in profile.depths if k > 4) or DEEP_DEPTHS)
    return agent_sweep(deep, "within", tuple(BUILDERS), transfer=False)


DEPTH = Experiment(
    name="depth",
    title="Depth past four (K = 6, 8): rows of Table 1",
    builders=BUILDERS,
    cells=cells,
    table=lambda results: ("", {}),
    run_order=11,
)
