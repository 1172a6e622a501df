"""Within morphology (paper §4.1): Table 1 upper block, Table A1 and Figure 1a.

Each agent is trained and evaluated on each arm separately, sweeping depth.
Every depth-K cell's agents train on the same depth-K rollouts: the flat agents
on whole rollouts, the deliberative skill on their reach segments, so at K = 1
every agent sees identical transitions and gradient steps. Beside the paper's
three agents the table shows the depth-4 skill serving every depth (the
paper's "one skill serves all depths" accounting), a diagnostic oracle view
without the target block (not an agent of the paper), and the expert itself.
"""

from __future__ import annotations

import numpy as np

from benchmarks.experiments.base import Experiment, agent_sweep
from benchmarks.experiments.recurrent import PAPER as RECURRENT_PAPER
from benchmarks.experiments.table1 import (
    AGENTS,
    EXTRA_ROWS,
    GAP_DEPTH_PAPER,
    PAPER_DEPTHS,
    Appendix,
    block_table,
    findings,
    offsets_readings,
    rliable_figure,
    run_scores,
)
from benchmarks.results import ONE_ARM, Results, depth_figure, markdown_table
from benchmarks.stats import probability_of_improvement, rliable_aggregates

BUILDERS = {**AGENTS, **{name: build for name, (_, build) in EXTRA_ROWS.items()}}

PAPER = {
    "deliberative": (0.631, 0.592, 0.569, 0.558),
    "oracle": (0.617, 0.581, 0.569, 0.558),
    "reactive": (0.628, 0.069, 0.000, 0.003),
    "delib-reactive": (
        "+0.003 [-0.01, +0.02]",
        "+0.522 [+0.33, +0.69]",
        "+0.569 [+0.31, +0.82]",
        "+0.556 [+0.28, +0.81]",
    ),
    "delib-oracle": ("+0.014 [-0.01, +0.03]", "+0.011 [-0.02, +0.04]", "+0.000 [-0.04, +0.03]", "0.000 [-0.02, +0.02]"),
    # Table A1: (arm, agent) -> success at K = 1..4
    "A1": {
        ("panda", "deliberative"): (0.73, 0.77, 0.85, 0.88),
        ("panda", "oracle"): (0.68, 0.80, 0.85, 0.90),
        ("panda", "reactive"): (0.68, 0.05, 0.00, 0.00),
        ("kinova_gen3", "deliberative"): (0.88, 0.93, 1.00, 0.98),
        ("kinova_gen3", "oracle"): (0.85, 0.90, 0.98, 0.98),
        ("kinova_gen3", "reactive"): (0.87, 0.15, 0.00, 0.02),
        ("sawyer", "deliberative"): (0.83, 0.78, 0.77, 0.82),
        ("sawyer", "oracle"): (0.85, 0.75, 0.78, 0.80),
        ("sawyer", "reactive"): (0.85, 0.10, 0.00, 0.00),
        ("kuka_iiwa_14", "deliberative"): (0.40, 0.42, 0.33, 0.25),
        ("kuka_iiwa_14", "oracle"): (0.38, 0.35, 0.28, 0.22),
        ("kuka_iiwa_14", "reactive"): (0.42, 0.03, 0.00, 0.00),
        ("ur10e", "deliberative"): (0.50, 0.50, 0.38, 0.35),
        ("ur10e", "oracle"): (0.52, 0.50, 0.47, 0.40),
        ("ur10e", "reactive"): (0.50, 0.05, 0.00, 0.00),
        ("franka_fr3", "deliberative"): (0.43, 0.15, 0.08, 0.07),
        ("franka_fr3", "oracle"): (0.42, 0.18, 0.05, 0.05),
        ("franka_fr3", "reactive"): (0.45, 0.03, 0.00, 0.00),
    },
    "gap-depth-correlation": 0.54,
}


def table_a1(results: Results, experiment: str = "within") -> tuple[str, dict]:
    """Every arm's success per agent and depth (means over seeds), with the paper's where it has one."""
    depths = results.depths(experiment)
    agents = [a for a in ("expert", *AGENTS) if any(results.units(experiment, a, k) for k in depths)]
    arms = sorted({arm for k in depths for a in agents for arm in results.units(experiment, a, k)})
    rows = []
    for arm in arms:
        for agent in agents:
            values = [results.units(experiment, agent, k).get(arm) for k in depths]
            ref = PAPER["A1"].get((arm, agent))
            shown = ("–" if v is None else f"{v:.2f}" for v in values)
            rows.append((arm, agent, *shown, " / ".join(f"{x:.2f}" for x in ref) if ref else "–"))
    lines = [markdown_table(("arm", "agent", *(f"K={k}" for k in depths), "paper"), rows)]
    correlations = expert_correlations(results, experiment)
    if correlations:
        lines.append("")
        agents = {a: r for a, r in correlations.items() if not a.startswith("gap-depth")}
        if agents:
            lines.append(
                "Pearson r over (arm, K) cells between the expert's success and each agent's: "
                + ", ".join(f"{a} {r:+.2f}" for a, r in agents.items())
            )
        else:
            lines.append(
                "Expert-agent correlation: not computed (no expert cells in this run, or the expert's success "
                "does not vary across them)."
            )
        paper_r = f"{PAPER['gap-depth-correlation']:+.2f}"
        if GAP_DEPTH_PAPER in correlations:
            lines.append(
                f"Pooled Pearson r between the delib.−reactive gap and K over the paper's K = 1..4: "
                f"{correlations[GAP_DEPTH_PAPER]:+.2f} (the paper's §4.1 figure, over the same depths: {paper_r}); "
                f"over every K run ({', '.join(map(str, depths))}): {correlations['gap-depth']:+.2f}"
            )
        elif "gap-depth" in correlations:
            lines.append(
                f"Pooled Pearson r between the delib.−reactive gap and K over K = {', '.join(map(str, depths))} "
                f"(the paper's §4.1 figure, over K = 1..4: {paper_r}): {correlations['gap-depth']:+.2f}"
            )
    return "\n".join(lines), correlations


def expert_correlations(results: Results, experiment: str) -> dict[str, float]:
    """Pearson r of expert vs agent success over (arm, depth) cells, and of the delib.−reactive gap vs depth."""
    out = {}
    depths = results.depths(experiment)
    for agent in AGENTS:
        pairs = [
            (results.units(experiment, "expert", k).get(a), v)
            for k in depths
            for a, v in results.units(experiment, agent, k).items()
        ]
        pairs = [(x, y) for x, y in pairs if x is not None]
        if len(pairs) >= 3 and np.std([x for x, _ in pairs]) > 0 and np.std([y for _, y in pairs]) > 0:
            out[agent] = float(np.corrcoef(np.array(pairs).T)[0, 1])
    gaps = [
        (k, g)
        for k in depths
        for g in np.subtract(*results.paired((experiment, "deliberative", k), (experiment, "reactive", k)))
    ]
    # Over every K run, and over the paper's K = 1..4 alone (its §4.1 figure's depths) where the run has more.
    spans = {"gap-depth": gaps}
    if any(k > PAPER_DEPTHS[-1] for k in depths):
        spans[GAP_DEPTH_PAPER] = [(k, g) for k, g in gaps if k in PAPER_DEPTHS]
    for name, pairs in spans.items():
        if len({k for k, _ in pairs}) >= 2 and np.std([g for _, g in pairs]) > 0:
            out[name] = float(np.corrcoef(np.array(pairs).T)[0, 1])
    return out


def rliable_section(results: Results) -> tuple[str, dict]:
    """IQM per agent over (arm x seed runs, depth tasks) and P(deliberative > reactive) at K >= 2."""
    depths = results.depths("within")
    scores, arms_run = run_scores(results, "within")
    if not scores:
        return "", {}
    iqm = rliable_aggregates(scores)
    interval = lambda v: ONE_ARM if len(arms_run) < 2 else f"{v['low']:.2f}, {v['high']:.2f}"  # noqa: E731
    header = ("agent", "IQM over arm×seed runs and K tasks [95% stratified-bootstrap CI]")
    lines = [markdown_table(header, ((a, f"{v['iqm']:.3f} [{interval(v)}]") for a, v in iqm.items()))]
    out = {"iqm": iqm}
    deep = [i for i, d in enumerate(depths) if d >= 2]
    if (
        "deliberative" in scores
        and "reactive" in scores
        and deep
        and len(scores["deliberative"]) == len(scores["reactive"])
    ):
        poi = probability_of_improvement(scores["deliberative"][:, deep], scores["reactive"][:, deep])
        lines.append(f"\nP(deliberative > reactive) at K ≥ 2: {poi['probability']:.3f} [{interval(poi)}]")
        out["poi_delib_reactive"] = poi
    return "\n".join(lines), out


def fig1a(results: Results):
    """Success against depth within morphology, with the tuned GRU overlaid (the paper's Fig. 1a)."""
    series = [("within", a, PAPER[a]) for a in AGENTS] + [("within", "expert", None)]
    series += [("recurrent", "gru_tuned", RECURRENT_PAPER["gru_tuned"])]
    series += [("within", name, None) for name in results.plugin_agents("within")]
    return depth_figure(results, "within", series, "Fig. 1a: within morphology")


WITHIN = Experiment(
    name="within",
    title="Table 1 (upper): within morphology",
    builders=BUILDERS,
    cells=lambda profile: agent_sweep(profile, "within", tuple(BUILDERS), transfer=False),
    table=lambda results: block_table(
        results,
        "within",
        PAPER,
        (
            Appendix("Table A1: every arm (means over seeds)", "correlations", table_a1),
            Appendix("rliable aggregates (within)", "rliable", rliable_section),
        ),
    ),
    figures={"fig1a.png": fig1a, "fig_rliable_within.png": lambda results: rliable_figure(results, "within")},
    paper=PAPER,
    run_order=5,
    readings=lambda results: offsets_readings(results, "within"),
    findings=lambda results, agg: findings(
        results,
        agg,
        "within",
        PAPER,
        where="within a morphology",
        control="; the gate's depth-1 control reads the same gap after transfer (the cross block).",
    ),
)
