"""Cross-morphology transfer (paper §4.2): Table 1 lower block, Figure 1b and the headline gate row.

Every agent is trained on a source arm and transferred to the held-out target
arm (frozen trunk, new encoder and head trained on target demos).
"""

from __future__ import annotations

import numpy as np

from benchmarks.experiments.base import Experiment, agent_sweep
from benchmarks.experiments.table1 import AGENTS, EXTRA_ROWS, block_table, findings, offsets_readings, rliable_figure
from benchmarks.results import Results, depth_figure, diff
from benchmarks.stats import CONTROL_MARGIN, acceptance_gate

BUILDERS = {**AGENTS, **{name: EXTRA_ROWS[name][1] for name in ("deliberative_k4", "nohint_offsets")}}

PAPER = {
    "deliberative": (0.617, 0.583, 0.583, 0.564),
    "oracle": (0.619, 0.594, 0.575, 0.558),
    "reactive": (0.619, 0.056, 0.003, 0.000),
    "delib-reactive": (
        "-0.003 [-0.03, +0.03]",
        "+0.528 [+0.33, +0.70]",
        "+0.581 [+0.32, +0.83]",
        "+0.564 [+0.28, +0.83]",
    ),
    "delib-oracle": (
        "-0.003 [-0.03, +0.02]",
        "-0.011 [-0.03, +0.00]",
        "+0.008 [-0.01, +0.02]",
        "+0.006 [-0.01, +0.02]",
    ),
    "gate": "deliberative 0.590 vs reactive 0.018, gap +0.571 [+0.337, +0.807]; depth-1 control gap -0.002",
}


def gate(results: Results) -> list:
    """Cross pooled K = 2..4: deliberative against the stronger of the reactive and oracle-flat agents (the gate's
    strongest baseline; the oracle where its cells are in), with the depth-1 control."""
    delib, reactive = results.pooled("cross", "deliberative"), results.pooled("cross", "reactive")
    oracle = results.pooled("cross", "oracle")
    arms = sorted(set(delib) & set(reactive))
    if not arms:
        return []
    baselines = {"reactive": np.array([reactive[a] for a in arms])}
    if set(arms) <= set(oracle):
        baselines["oracle"] = np.array([oracle[a] for a in arms])
    c1, r1 = results.paired(("cross", "deliberative", 1), ("cross", "reactive", 1))
    control_ci = diff(c1, r1)
    control = control_ci.mean if control_ci else None
    return [
        acceptance_gate(
            "cross-morphology deliberative, pooled K=2..4",
            [delib[a] for a in arms],
            baselines,
            control=f"depth-1 gap delib−reactive within ±{CONTROL_MARGIN} (our pre-registration)",
            control_value=control,
            control_holds=control is not None and abs(control) <= CONTROL_MARGIN,
            control_ci=control_ci,
        )
    ]


def fig1b(results: Results):
    """Success against depth after transfer (the paper's Fig. 1b)."""
    series = [("cross", a, PAPER[a]) for a in AGENTS] + [("cross", n, None) for n in results.plugin_agents("cross")]
    return depth_figure(results, "cross", series, "Fig. 1b: cross-morphology transfer")


CROSS = Experiment(
    name="cross",
    title="Table 1 (lower): cross-morphology transfer",
    builders=BUILDERS,
    cells=lambda profile: agent_sweep(profile, "cross", tuple(BUILDERS), transfer=True),
    table=lambda results: block_table(results, "cross", PAPER),
    figures={"fig1b.png": fig1b, "fig_rliable_cross.png": lambda results: rliable_figure(results, "cross")},
    gate=gate,
    paper=PAPER,
    run_order=7,
    readings=lambda results: offsets_readings(results, "cross"),
    findings=lambda results, agg: findings(
        results,
        agg,
        "cross",
        PAPER,
        where="transferred to a new body (frozen trunk)",
        control=f": this is the gate's depth-1 control, whose pre-registered margin is ±{CONTROL_MARGIN}.",
    ),
)
