"""Tables, gate rows, summary and figures, rebuilt from saved cells alone.

Each table or figure has one function; all read the cell records and nothing
else. Units are arms: each arm's value is its mean over seeds, and CIs
bootstrap over arms.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks import paper_values as paper
from benchmarks.cells import write_json_atomic
from benchmarks.stats import (
    Estimate,
    acceptance_gate,
    bootstrap_mean_ci,
    paired_difference,
    probability_of_improvement,
    rliable_aggregates,
    sign_flip_test,
)

CONTROL_MARGIN = 0.05  # pre-registered: a depth-1 gap within this is "no gap"
POOLED = (2, 3, 4)


class Results:
    """Cell records indexed by (experiment, agent, depth, budget) -> {arm: [success per seed]}."""

    def __init__(self, records: list[dict]):
        self.records = records
        self.index: dict[tuple, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
        for r in records:
            c = r["cell"]
            self.index[(c["experiment"], c["agent"], c["depth"], c["budget"])][c["arm"]].append(r["success"])

    def budgets(self, experiment: str) -> list[int]:
        return sorted({k[3] for k in self.index if k[0] == experiment})

    def depths(self, experiment: str) -> list[int]:
        return sorted({k[2] for k in self.index if k[0] == experiment})

    def main_budget(self, experiment: str) -> int | None:
        budgets = self.budgets(experiment)
        return max(budgets) if budgets else None

    def coverage(self, experiment: str, agent: str) -> str:
        """``"6 arms x seeds [0, 1, 2] (72 cells)"``: what a column averages, so a partial run says so."""
        cells = [r["cell"] for r in self.records if r["cell"]["experiment"] == experiment and r["cell"]["agent"] == agent]
        arms, seeds = {c["arm"] for c in cells}, sorted({c["seed"] for c in cells})
        return f"{len(arms)} arms x seeds {seeds} ({len(cells)} cells)" if cells else "no cells"

    def units(self, experiment: str, agent: str, depth: int, budget: int | None = None) -> dict[str, float]:
        """Per-arm success (mean over seeds)."""
        budget = self.main_budget(experiment) if budget is None else budget
        cells = self.index.get((experiment, agent, depth, budget), {})
        return {arm: float(np.mean(v)) for arm, v in sorted(cells.items())}

    def paired(self, a: tuple, b: tuple) -> tuple[np.ndarray, np.ndarray]:
        """Per-arm values of two (experiment, agent, depth[, budget]) series on their common arms."""
        ua, ub = self.units(*a), self.units(*b)
        arms = sorted(set(ua) & set(ub))
        return np.array([ua[x] for x in arms]), np.array([ub[x] for x in arms])

    def pooled(self, experiment: str, agent: str) -> dict[str, float]:
        """Per-arm mean over the run's depths in K = 2..4 (the regime where progress matters)."""
        depths = [d for d in self.depths(experiment) if d in POOLED]
        per_depth = [self.units(experiment, agent, d) for d in depths]
        arms = sorted(set.intersection(*(set(u) for u in per_depth))) if per_depth else []
        return {arm: float(np.mean([u[arm] for u in per_depth])) for arm in arms}


def _fmt(e: Estimate | None, signed: bool = False) -> str:
    if e is None:
        return "n/a"
    s = "+" if signed else ""
    return f"{e.mean:{s}.3f} [{e.low:{s}.2f}, {e.high:{s}.2f}]"


def _estimate(values) -> Estimate | None:
    values = np.asarray(list(values), dtype=np.float64)
    return bootstrap_mean_ci(values) if len(values) else None


def _diff(a: np.ndarray, b: np.ndarray) -> Estimate | None:
    return paired_difference(a, b) if len(a) else None


def _pv(values, i) -> str:
    v = values[i]
    return f"{v:.3f}" if isinstance(v, float) else str(v)


def table1(results: Results, experiment: str) -> tuple[str, dict]:
    ref = paper.TABLE1_WITHIN if experiment == "within" else paper.TABLE1_CROSS
    lines = [
        "| K | Delib. | paper | Oracle | paper | Reactive | paper | Δ delib−reactive | paper | Δ delib−oracle | paper |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    aggregates = {}
    for k in results.depths(experiment):
        est = {a: _estimate(results.units(experiment, a, k).values()) for a in ("deliberative", "oracle", "reactive")}
        d_r = _diff(*results.paired((experiment, "deliberative", k), (experiment, "reactive", k)))
        d_o = _diff(*results.paired((experiment, "deliberative", k), (experiment, "oracle", k)))
        i = k - 1
        lines.append(
            f"| {k} | {_fmt(est['deliberative'])} | {_pv(ref['deliberative'], i)} | {_fmt(est['oracle'])} | "
            f"{_pv(ref['oracle'], i)} | {_fmt(est['reactive'])} | {_pv(ref['reactive'], i)} | "
            f"{_fmt(d_r, True)} | {ref['delib-reactive'][i]} | {_fmt(d_o, True)} | {ref['delib-oracle'][i]} |"
        )
        aggregates[f"K{k}"] = {
            **{a: e.to_dict() if e else None for a, e in est.items()},
            "delib-reactive": d_r.to_dict() if d_r else None,
            "delib-oracle": d_o.to_dict() if d_o else None,
        }
    return "\n".join(lines), aggregates


def table2(results: Results) -> tuple[str, dict]:
    lines = [
        "| K | GRU (matched) | paper | GRU (tuned) | paper | Delib. (within) | paper | Δ delib−tuned | paper |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    aggregates = {}
    for k in results.depths("recurrent"):
        matched = _estimate(results.units("recurrent", "gru_matched", k).values())
        tuned = _estimate(results.units("recurrent", "gru_tuned", k).values())
        delib = _estimate(results.units("within", "deliberative", k).values())
        a, b = results.paired(("within", "deliberative", k), ("recurrent", "gru_tuned", k))
        d = _diff(a, b)
        i = k - 1
        lines.append(
            f"| {k} | {_fmt(matched)} | {_pv(paper.TABLE2['gru_matched'], i)} | {_fmt(tuned)} | "
            f"{_pv(paper.TABLE2['gru_tuned'], i)} | {_fmt(delib)} | {_pv(paper.TABLE2['deliberative'], i)} | "
            f"{_fmt(d, True)} | {paper.TABLE2['delib-tuned'][i]} |"
        )
        aggregates[f"K{k}"] = {"gru_matched": matched and matched.to_dict(), "gru_tuned": tuned and tuned.to_dict(), "delib-tuned": d and d.to_dict()}
    lines += [
        "",
        f"GRU (matched): {results.coverage('recurrent', 'gru_matched')}; "
        f"GRU (tuned): {results.coverage('recurrent', 'gru_tuned')}.",
    ]
    chosen = {r["cell"]["arm"]: r["tuned_config"] for r in results.records if "tuned_config" in r}
    if chosen:
        lines += ["", "| arm | tuned hidden | lr | epochs | validation success (K=1) |", "|---|---|---|---|---|"]
        lines += [f"| {arm} | {c['hidden_size']} | {c['lr']:g} | {c['epochs']} | {c['val_success']:.2f} |" for arm, c in sorted(chosen.items())]
    return "\n".join(lines), aggregates


def table3(results: Results) -> tuple[str, dict]:
    lines = [
        "| rollouts | Delib. | paper | Oracle | paper | Reactive | paper | Δ delib−oracle | paper |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    aggregates = {}
    for b in results.budgets("budget"):
        k = 3
        est = {a: _estimate(results.units("budget", a, k, b).values()) for a in ("deliberative", "oracle", "reactive")}
        d = _diff(*results.paired(("budget", "deliberative", k, b), ("budget", "oracle", k, b)))
        i = paper.TABLE3_BUDGETS.index(b) if b in paper.TABLE3_BUDGETS else None
        pv = (lambda key: _pv(paper.TABLE3[key], i)) if i is not None else (lambda key: "–")
        lines.append(
            f"| {b} | {_fmt(est['deliberative'])} | {pv('deliberative')} | {_fmt(est['oracle'])} | {pv('oracle')} | "
            f"{_fmt(est['reactive'])} | {pv('reactive')} | {_fmt(d, True)} | {pv('delib-oracle')} |"
        )
        aggregates[f"n{b}"] = {**{a: e and e.to_dict() for a, e in est.items()}, "delib-oracle": d and d.to_dict()}
    return "\n".join(lines), aggregates


def table4(results: Results) -> tuple[str, dict]:
    lines = [
        "| K | V1 structured | paper | V2 token | paper | V3 latent | paper | Δ V1−V2 | paper | exact p | paper |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    aggregates = {}
    rows = [(k, {v: results.units("coding", v, k) for v in ("V1", "V2", "V3")}) for k in results.depths("coding")]
    if rows:
        rows.append(("pooled 2–4", {v: results.pooled("coding", v) for v in ("V1", "V2", "V3")}))
    for k, units in rows:
        est = {v: _estimate(u.values()) for v, u in units.items()}
        arms = sorted(set(units["V1"]) & set(units["V2"]))
        a, b = np.array([units["V1"][x] for x in arms]), np.array([units["V2"][x] for x in arms])
        d = _diff(a, b)
        p = sign_flip_test(a - b) if len(arms) else None
        j = 4 if isinstance(k, str) else k - 1
        lines.append(
            f"| {k} | {_fmt(est['V1'])} | {_pv(paper.TABLE4['V1'], j)} | {_fmt(est['V2'])} | {_pv(paper.TABLE4['V2'], j)} | "
            f"{_fmt(est['V3'])} | {_pv(paper.TABLE4['V3'], j)} | {_fmt(d, True)} | {paper.TABLE4['V1-V2'][j]} | "
            f"{'n/a' if p is None else f'{p:.4f}'} | {paper.TABLE4['p'][j]:.4f} |"
        )
        aggregates[str(k)] = {**{v: e and e.to_dict() for v, e in est.items()}, "V1-V2": d and d.to_dict(), "p": p}
    return "\n".join(lines), aggregates


def gate_rows(results: Results) -> list:
    """The gate's two quoted rows: cross pooled deliberative contrast, V1-vs-V2 pooled contrast."""
    rows = []
    delib, reactive = results.pooled("cross", "deliberative"), results.pooled("cross", "reactive")
    arms = sorted(set(delib) & set(reactive))
    if arms:
        c1, r1 = results.paired(("cross", "deliberative", 1), ("cross", "reactive", 1))
        control = float(np.mean(c1 - r1)) if len(c1) else None
        rows.append(acceptance_gate(
            "cross-morphology deliberative, pooled K=2..4",
            [delib[a] for a in arms], {"reactive": np.array([reactive[a] for a in arms])},
            control=f"depth-1 gap delib−reactive within ±{CONTROL_MARGIN}", control_value=control,
            control_holds=control is not None and abs(control) <= CONTROL_MARGIN,
        ))
    v1, v2, v3 = (results.pooled("coding", v) for v in ("V1", "V2", "V3"))
    arms = sorted(set(v1) & set(v2) & set(v3))
    if arms:
        floor = [reactive.get(a) for a in arms]
        v2_arr = np.array([v2[a] for a in arms])
        holds = None not in floor and paired_difference(v2_arr, np.array(floor)).low > 0
        rows.append(acceptance_gate(
            "structured coding V1, cross-morphology, pooled K=2..4",
            [v1[a] for a in arms], {"V2 token": v2_arr, "V3 latent": np.array([v3[a] for a in arms])},
            control="V2 clears the cross reactive floor (CI excludes 0)",
            control_value=None if None in floor else float(np.mean(v2_arr - np.array(floor))),
            control_holds=bool(holds),
        ))
    return rows


def gate_markdown(rows) -> str:
    lines = [
        "# Acceptance gate",
        "",
        "A claim passes only if it beats its strongest baseline with a paired bootstrap 95% CI excluding zero",
        "over independent arms, and its pre-registered control holds.",
        "",
        "| claim | claim mean | strongest baseline | baseline mean | gap [95% CI] | exact sign-flip p | control | control value | result |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        cv = "n/a" if r.control_value is None else f"{r.control_value:+.3f}"
        lines.append(
            f"| {r.claim} | {r.claim_mean:.3f} | {r.baseline} | {r.baseline_mean:.3f} | {_fmt(r.gap, True)} | "
            f"{r.p_sign_flip:.4f} | {r.control} ({'holds' if r.control_holds else 'fails'}) | {cv} | "
            f"**{'PASS' if r.passed else 'FAIL'}** |"
        )
    if not rows:
        lines.append("| (no cross or coding cells in this run) | | | | | | | | |")
    lines += ["", "Paper: " + "; ".join(f"{k}: {v}" for k, v in paper.GATE.items())]
    return "\n".join(lines) + "\n"


def rliable_section(results: Results) -> tuple[str, dict]:
    """IQM per agent over (arm x seed runs, depth tasks) and P(deliberative > reactive) at K >= 2."""
    depths = results.depths("within")
    if not depths:
        return "", {}
    scores = {}
    for agent in ("deliberative", "oracle", "reactive"):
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


def _legend(ax) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend()
    else:  # an experiment this run did not include
        ax.text(0.5, 0.5, "no cells in this run", ha="center", va="center", transform=ax.transAxes)


def figures(results: Results, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    styles = {"deliberative": ("tab:blue", "o"), "oracle": ("tab:green", "s"), "reactive": ("tab:red", "^"), "gru_tuned": ("tab:purple", "d")}

    def sweep(ax, experiment, agents, title):
        for agent in agents:
            exp = "recurrent" if agent == "gru_tuned" else experiment
            depths = results.depths(exp)
            ests = [(d, _estimate(results.units(exp, agent, d).values())) for d in depths]
            ests = [(d, e) for d, e in ests if e is not None]
            if not ests:
                continue
            color, marker = styles[agent]
            x = [d for d, _ in ests]
            ax.plot(x, [e.mean for _, e in ests], marker=marker, color=color, label=agent.replace("_", " "))
            ax.fill_between(x, [e.low for _, e in ests], [e.high for _, e in ests], color=color, alpha=0.15)
        ax.set(xlabel="depth K", ylabel="success", title=title, ylim=(-0.02, 1.02), xticks=[1, 2, 3, 4])
        _legend(ax)

    for name, experiment, agents, title in (
        ("fig1a.png", "within", ("deliberative", "oracle", "reactive", "gru_tuned"), "Fig. 1a: within morphology"),
        ("fig1b.png", "cross", ("deliberative", "oracle", "reactive"), "Fig. 1b: cross-morphology transfer"),
    ):
        fig, ax = plt.subplots(figsize=(5, 4))
        sweep(ax, experiment, agents, title)
        fig.tight_layout()
        fig.savefig(out / name, dpi=120)
        plt.close(fig)
        written.append(out / name)

    fig, ax = plt.subplots(figsize=(5, 4))
    budgets = results.budgets("budget")
    best_oracle = None
    for agent in ("deliberative", "oracle", "reactive"):
        ests = [(b, _estimate(results.units("budget", agent, 3, b).values())) for b in budgets]
        ests = [(b, e) for b, e in ests if e is not None]
        if not ests:
            continue
        color, marker = styles[agent]
        ax.plot([b for b, _ in ests], [e.mean for _, e in ests], marker=marker, color=color, label=agent)
        ax.fill_between([b for b, _ in ests], [e.low for _, e in ests], [e.high for _, e in ests], color=color, alpha=0.15)
        if agent == "oracle":
            best_oracle = max(e.mean for _, e in ests)
    if best_oracle is not None:
        ax.axhline(best_oracle, color="tab:green", linestyle="--", linewidth=1, label="oracle best")
    ax.set(xscale="log", xlabel="expert rollouts", ylabel="success at K = 3", title="Fig. 2: data efficiency", ylim=(-0.02, 1.02))
    if budgets:
        ax.set_xticks(budgets, [str(b) for b in budgets])
    _legend(ax)
    fig.tight_layout()
    fig.savefig(out / "fig2.png", dpi=120)
    plt.close(fig)
    written.append(out / "fig2.png")
    return written


def build_report(records: list[dict], out: Path) -> dict:
    """Write ``tables.md``, ``gate.md``, ``summary.json`` and the figures into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    results = Results(records)
    sections, aggregates = ["# SeqReach results (ours beside the paper's)", ""], {}
    if results.depths("within"):
        text, aggregates["table1_within"] = table1(results, "within")
        sections += ["## Table 1 (upper): within morphology", "", text, ""]
        rl_text, aggregates["rliable_within"] = rliable_section(results)
        if rl_text:
            sections += ["### rliable aggregates (within)", "", rl_text, ""]
    if results.depths("cross"):
        text, aggregates["table1_cross"] = table1(results, "cross")
        sections += ["## Table 1 (lower): cross-morphology transfer", "", text, ""]
    if results.depths("recurrent"):
        text, aggregates["table2"] = table2(results)
        sections += ["## Table 2: recurrent reactive controls", "", text, ""]
    if results.budgets("budget"):
        text, aggregates["table3"] = table3(results)
        sections += [
            "## Table 3: depth-3 success by expert-rollout budget", "",
            "Depth accounting: the deliberative skill's segments come from depth-4 rollouts, the flat agents "
            "train on depth-3 rollouts, so a matched rollout count gives the skill about 4/3 the reach supervisions.",
            "", text, "",
        ]
    if results.depths("coding"):
        text, aggregates["table4"] = table4(results)
        sections += ["## Table 4: interface codings, cross-morphology", "", text, ""]
    sections += [
        "Cells are means over arms (each arm: mean over seeds) with percentile-bootstrap 95% CIs over arms; "
        "Δ columns are paired over arms. Paper columns are the paper's reported values.", "",
    ]
    (out / "tables.md").write_text("\n".join(sections))
    gates = gate_rows(results)
    (out / "gate.md").write_text(gate_markdown(gates))
    written = figures(results, out)
    summary = {
        "cells": [
            {**{k: r["cell"][k] for k in ("experiment", "agent", "arm", "depth", "seed", "budget", "source")},
             "success": r["success"], "n_episodes": r["n_episodes"]}
            for r in records
        ],
        "aggregates": aggregates,
        "gate": [g.to_dict() for g in gates],
        "figures": [p.name for p in written],
    }
    write_json_atomic(out / "summary.json", summary)
    return summary
