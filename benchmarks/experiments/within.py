"""Within morphology (paper §4.1): Table 1 upper block and Figure 1a.

Each agent is trained and evaluated on each arm separately, sweeping depth.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping

import numpy as np

from benchmarks.experiments.base import Experiment, agent_sweep, deliberative, flat
from benchmarks.results import Results, depth_sweep, diff, estimate, fmt, paper_value
from benchmarks.stats import probability_of_improvement, rliable_aggregates

AGENTS = {"deliberative": deliberative("AgentPointer"), "oracle": flat("Hint"), "reactive": flat("NoHint")}

PAPER = {
    "deliberative": (0.631, 0.592, 0.569, 0.558),
    "oracle": (0.617, 0.581, 0.569, 0.558),
    "reactive": (0.628, 0.069, 0.000, 0.003),
    "delib-reactive": ("+0.003 [-0.01, +0.02]", "+0.522 [+0.33, +0.69]", "+0.569 [+0.31, +0.82]", "+0.556 [+0.28, +0.81]"),
    "delib-oracle": ("+0.014 [-0.01, +0.03]", "+0.011 [-0.02, +0.04]", "+0.000 [-0.04, +0.03]", "0.000 [-0.02, +0.02]"),
}


def agents_table(results: Results, experiment: str, paper: Mapping) -> tuple[str, dict]:
    """Table 1's layout: the three agents by depth and both paired contrasts, beside the paper's."""
    lines = [
        "| K | Delib. | paper | Oracle | paper | Reactive | paper | Δ delib−reactive | paper | Δ delib−oracle | paper |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    aggregates = {}
    for k in results.depths(experiment):
        est = {a: estimate(results.units(experiment, a, k).values()) for a in AGENTS}
        d_r = diff(*results.paired((experiment, "deliberative", k), (experiment, "reactive", k)))
        d_o = diff(*results.paired((experiment, "deliberative", k), (experiment, "oracle", k)))
        i = k - 1
        lines.append(
            f"| {k} | {fmt(est['deliberative'])} | {paper_value(paper['deliberative'], i)} | {fmt(est['oracle'])} | "
            f"{paper_value(paper['oracle'], i)} | {fmt(est['reactive'])} | {paper_value(paper['reactive'], i)} | "
            f"{fmt(d_r, True)} | {paper_value(paper['delib-reactive'], i)} | {fmt(d_o, True)} | "
            f"{paper_value(paper['delib-oracle'], i)} |"
        )
        aggregates[f"K{k}"] = {
            **{a: e.to_dict() if e else None for a, e in est.items()},
            "delib-reactive": d_r.to_dict() if d_r else None,
            "delib-oracle": d_o.to_dict() if d_o else None,
        }
    return "\n".join(lines), aggregates


def rliable_section(results: Results) -> tuple[str, dict]:
    """IQM per agent over (arm x seed runs, depth tasks) and P(deliberative > reactive) at K >= 2."""
    depths = results.depths("within")
    scores = {}
    for agent in AGENTS:
        runs = defaultdict(dict)
        for r in results.records:
            c = r["cell"]
            if c["experiment"] == "within" and c["agent"] == agent and c["budget"] == results.main_budget("within"):
                runs[(c["arm"], c["seed"])][c["depth"]] = r["success"]
        complete = [k for k in sorted(runs) if all(d in runs[k] for d in depths)]
        if complete:
            scores[agent] = np.array([[runs[k][d] for d in depths] for k in complete])
    if not scores:
        return "", {}
    iqm = rliable_aggregates(scores)
    lines = ["| agent | IQM over arm×seed runs and K tasks [95% stratified-bootstrap CI] |", "|---|---|"]
    lines += [f"| {a} | {v['iqm']:.3f} [{v['low']:.2f}, {v['high']:.2f}] |" for a, v in iqm.items()]
    out = {"iqm": iqm}
    deep = [i for i, d in enumerate(depths) if d >= 2]
    if "deliberative" in scores and "reactive" in scores and deep and len(scores["deliberative"]) == len(scores["reactive"]):
        poi = probability_of_improvement(scores["deliberative"][:, deep], scores["reactive"][:, deep])
        lines.append(f"\nP(deliberative > reactive) at K ≥ 2: {poi['probability']:.3f} [{poi['low']:.2f}, {poi['high']:.2f}]")
        out["poi_delib_reactive"] = poi
    return "\n".join(lines), out


def within_table(results: Results) -> tuple[str, dict]:
    text, aggregates = agents_table(results, "within", PAPER)
    rl_text, rl = rliable_section(results)
    if rl_text:
        text += "\n\n### rliable aggregates (within)\n\n" + rl_text
        aggregates = {**aggregates, "rliable": rl}
    return text, aggregates


def fig1a(results: Results):
    """Success against depth within morphology, with the tuned GRU overlaid (the paper's Fig. 1a)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 4))
    series = [("within", a) for a in AGENTS] + [("recurrent", "gru_tuned")]
    if not depth_sweep(ax, results, series, "Fig. 1a: within morphology"):
        plt.close(fig)
        return None
    ax.set_xticks(results.depths("within"))
    ax.legend()
    fig.tight_layout()
    return fig


WITHIN = Experiment(
    name="within",
    title="Table 1 (upper): within morphology",
    builders=AGENTS,
    cells=lambda profile: agent_sweep(profile, "within", tuple(AGENTS), transfer=False),
    table=within_table,
    figures={"fig1a.png": fig1a},
    paper=PAPER,
    run_order=0,
)
