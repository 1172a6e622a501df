"""Zero-shot on the 13 unseen arms (paper §4.6): Figure 3a and its table.

The plan plus a morphology-general reach skill runs on arms it has never seen,
with no target data: the analytic skill (DLS on each arm's own model) and the
learned graph skill (trained on the six source arms' reach segments only). A
per-morphology policy cannot enter at all (a typed error, the zero line). The
expert's own success on each arm bounds what a skill can show, and each arm's
Jacobian conditioning near home is recorded beside it.
"""

from __future__ import annotations

import numpy as np

from benchmarks.experiments.base import SKILL_DEPTH, Built, Experiment, expert, make_cell
from benchmarks.narrative import Finding, compare, depths_text, mean, series
from benchmarks.results import (
    Results,
    estimate,
    finish_figure,
    fmt,
    markdown_table,
    n_arms_text,
    paper_value,
    plot_paper,
    plot_series,
)
from policies.config import AgentConfig
from seqreach_gym.arms import SOURCE_ARMS, UNSEEN_ARMS
from seqreach_gym.keys import TaskKey

PAPER = {
    "analytic": (0.454, 0.371, 0.345, 0.304),
    "learned": (0.076, 0.015, 0.006, 0.003),
    "learned_single_reach": 0.14,
}


def analytic(runner, cell, config: AgentConfig) -> Built:
    from policies.bodygeneral import AnalyticReachSkill, BodyGeneralAgent  # lazy: loads torch

    key = TaskKey(cell.arm, cell.depth, "AgentPointer")
    return Built(
        BodyGeneralAgent(AnalyticReachSkill(), key), key, {"conditioning": BodyGeneralAgent.conditioning(cell.arm)}
    )


def learned(runner, cell, config: AgentConfig) -> Built:
    """The graph skill of this seed, trained on the source arms' depth-4 reach segments (never an unseen arm)."""
    from policies.bodygeneral import BodyGeneralAgent, train_graph_skill  # lazy: loads torch

    skill = runner.cached_agent(
        f"graph-skill-{cell.regime}-n{cell.budget}-s{cell.seed}-{runner.tag(config)}",
        lambda: train_graph_skill(
            {
                arm: runner.demos(TaskKey(arm, SKILL_DEPTH, "AgentPointer"), cell.budget, cell.seed, cell.regime)
                for arm in SOURCE_ARMS
            },
            seed=cell.seed,
            config=config,
        ),
    )
    key = TaskKey(cell.arm, cell.depth, "AgentPointer")
    return Built(BodyGeneralAgent(skill, key), key, {"skill_source_arms": list(skill.source_arms)})


AGENTS = {"analytic": analytic, "learned": learned, "expert": expert}
ONE_SEED = ("analytic", "expert")  # deterministic skills: one evaluation seed; the learned skill gets every seed


def cells(profile):
    arms = [a for a in profile.arms if a not in SOURCE_ARMS] or list(UNSEEN_ARMS)
    for seed in profile.seeds:
        for arm in arms:
            for agent in AGENTS:
                if agent in ONE_SEED and seed != profile.seeds[0]:
                    continue
                for depth in profile.depths:
                    yield make_cell(profile, "zeroshot", agent, arm, depth, seed, profile.n_demos)


def _conditioning(results: Results) -> dict[str, dict]:
    return {
        r["cell"]["arm"]: r["conditioning"]
        for r in results.records
        if r["cell"]["experiment"] == "zeroshot" and "conditioning" in r
    }


def table(results: Results) -> tuple[str, dict]:
    depths = results.depths("zeroshot")
    rows, aggregates = [], {}
    for k in depths:
        est = {a: estimate(results.units("zeroshot", a, k).values()) for a in AGENTS}
        paper = {a: paper_value(PAPER[a], k - 1) for a in ("analytic", "learned")}
        ours = (fmt(est["analytic"]), paper["analytic"], fmt(est["learned"]), paper["learned"], fmt(est["expert"]))
        rows.append((k, *ours, "0 (cannot enter)"))
        aggregates[f"K{k}"] = {a: e and e.to_dict() for a, e in est.items()}
    header = ("K", "analytic skill", "paper", "learned graph skill", "paper", "expert (bound)", "per-morphology policy")
    lines = [markdown_table(header, rows)]
    single = results.units("zeroshot", "learned", 1)
    if single:
        lines += [
            "",
            f"The learned skill's single-reach (K = 1) zero-shot rate: {np.mean(list(single.values())):.3f} "
            f"over {n_arms_text(len(single))} (paper about {PAPER['learned_single_reach']}).",
        ]
    conditioning = _conditioning(results)
    arms = sorted(
        {a for k in depths for a in results.units("zeroshot", "analytic", k)}
        | {a for k in depths for a in results.units("zeroshot", "learned", k)}
    )
    if arms:
        rows = []
        for arm in arms:
            c = conditioning.get(arm, {})
            values = [
                results.units("zeroshot", a, k).get(arm) for a in ("expert", "analytic", "learned") for k in depths
            ]
            rows.append(
                (
                    arm,
                    c.get("n_joints", "–"),
                    f"{c.get('condition_number', float('nan')):.1f}",
                    f"{c.get('manipulability', float('nan')):.4f}",
                    *("–" if v is None else f"{v:.2f}" for v in values),
                )
            )
        skills = (f"{a} K={k}" for a in ("expert", "analytic", "learned") for k in depths)
        lines += ["", markdown_table(("arm", "joints", "cond. J(home)", "manipulability", *skills), rows)]
        correlations = _correlations(results, conditioning, depths)
        if correlations:
            lines += [
                "",
                "Pearson r over arms of the analytic skill's success (mean over K) with: "
                + ", ".join(f"{name} {r:+.2f}" for name, r in correlations.items())
                + ".",
            ]
            aggregates["correlations"] = correlations
    lines += [
        "",
        "A per-morphology BC policy cannot act on an unseen arm at all: its encoder and head are sized and "
        "normalized for its own body (MorphologyMismatchError), the figure's zero line.",
    ]
    return "\n".join(lines), aggregates


N_WEAKEST = 4  # the report lists this many of the learned skill's weakest arms
WEAK_R = 0.3  # the report's reading: |r| below this is "does not follow"


def findings(results: Results, agg: dict) -> Finding | None:
    """The zero-shot section of ``REPORT.md``."""
    depths = [k for k in results.depths("zeroshot") if k <= len(PAPER["analytic"]) and agg.get(f"K{k}")]
    if not depths or not all(agg[f"K{k}"].get(a) for k in depths for a in ("analytic", "learned")):
        return None
    at = lambda a: series([mean(agg[f"K{k}"][a]) for k in depths])  # noqa: E731
    arms = len(results.units("zeroshot", "analytic", depths[0]))
    claim = (
        f"Under the morphology-invariant plan, a skill enters unseen arms zero-shot: the analytic DLS skill succeeds "
        f"{series(PAPER['analytic'])} at K = 1..4 and the learned body-general skill {series(PAPER['learned'])}; a "
        "per-morphology policy cannot enter at all."
    )
    ours = f"On {arms} unseen arms at {depths_text(depths)}: analytic {at('analytic')}, learned {at('learned')}."
    same, total = identical_to_expert(results)
    corr = agg.get("correlations", {})
    level = {a: float(np.mean([mean(agg[f"K{k}"][a]) for k in depths])) for a in ("analytic", "learned")}
    paper = {a: float(np.mean([PAPER[a][k - 1] for k in depths])) for a in ("analytic", "learned")}
    reading = (
        f"Averaged over these depths the analytic skill's {level['analytic']:.3f} is "
        f"{compare(level['analytic'], paper['analytic'])} the paper's {paper['analytic']:.3f}, and the learned "
        f"skill's {level['learned']:.3f} {compare(level['learned'], paper['learned'])} the paper's "
        f"{paper['learned']:.3f}. The analytic skill is the expert's own controller, so it sits at the expert's "
        f"level ({at('expert')})."
        + (
            f" Its success {'does not follow' if _weak(corr) else 'follows'} "
            f"the arms' conditioning (Pearson r with manipulability "
            f"{corr['manipulability']:+.2f}, with the Jacobian's condition number {corr['condition number']:+.2f})."
            if "manipulability" in corr and "condition number" in corr
            else ""
        )
    )
    notes = [f"The analytic row is the expert itself: identical episodes in {same} of {total} cells."] if total else []
    first, last = depths[0], depths[-1]
    learned = {k: results.units("zeroshot", "learned", k) for k in (first, last)}
    weakest = sorted(learned[last], key=learned[last].get)[:N_WEAKEST]
    if weakest:
        notes.append(
            f"The learned skill's weakest arms at K = {last}: "
            + ", ".join(
                f"{a} ({learned[first].get(a, float('nan')):.2f} at K = {first}, {learned[last][a]:.2f})"
                for a in weakest
            )
            + "."
        )
    return Finding(claim, ours, reading, tuple(notes))


def _weak(corr: dict) -> bool:
    return max(abs(corr["manipulability"]), abs(corr["condition number"])) < WEAK_R


def identical_to_expert(results: Results) -> tuple[int, int]:
    """(analytic cells whose every episode matches the expert's cell of the same arm, depth and seed, cells paired)."""
    by = {}
    for r in results.records:
        c = r["cell"]
        if c["experiment"] == "zeroshot" and c["agent"] in ("analytic", "expert"):
            by[(c["agent"], c["arm"], c["depth"], c["seed"])] = (r["success"], r.get("episodes"))
    pairs = [(v, by[("expert", *k[1:])]) for k, v in by.items() if k[0] == "analytic" and ("expert", *k[1:]) in by]
    return sum(a == b for a, b in pairs), len(pairs)


def _correlations(results: Results, conditioning: dict, depths: list[int]) -> dict[str, float]:
    per_arm = {}
    for arm, c in conditioning.items():
        values = [results.units("zeroshot", "analytic", k).get(arm) for k in depths]
        expert_values = [results.units("zeroshot", "expert", k).get(arm) for k in depths]
        if None not in values:
            per_arm[arm] = (float(np.mean(values)), c, None if None in expert_values else float(np.mean(expert_values)))
    if len(per_arm) < 3:
        return {}
    success = np.array([v[0] for v in per_arm.values()])
    out = {}
    for name, column in (
        ("manipulability", [v[1]["manipulability"] for v in per_arm.values()]),
        ("condition number", [v[1]["condition_number"] for v in per_arm.values()]),
        ("expert success", [v[2] for v in per_arm.values()]),
    ):
        column = np.array(column, dtype=np.float64)
        if np.all(np.isfinite(column)) and np.std(column) > 0 and np.std(success) > 0:
            out[name] = float(np.corrcoef(success, column)[0, 1])
    return out


def fig3a(results: Results):
    import matplotlib.pyplot as plt  # lazy: loads matplotlib

    depths = results.depths("zeroshot")
    if not depths:
        return None
    fig, ax = plt.subplots(figsize=(8.0, 4.2))
    # The expert first, wide and pale, so the analytic skill (its own controller, the same episodes) shows on top.
    styles = {"expert": "oracle", "analytic": "deliberative", "learned": "gru_tuned"}
    for agent, style in styles.items():
        points = [(k, estimate(results.units("zeroshot", agent, k).values())) for k in depths]
        points = [(k, e) for k, e in points if e is not None]
        if not points:
            continue
        plot_series(
            ax,
            [k for k, _ in points],
            [e for _, e in points],
            style,
            label=f"{agent} skill" if agent != "expert" else "expert (bound)",
        )
        if agent == "expert":
            ax.lines[-1].set(linewidth=6, alpha=0.35, markersize=11)
        elif agent == "analytic":
            ax.lines[-1].set(linestyle="--")
        for k in depths:  # each arm, faint
            units = results.units("zeroshot", agent, k)
            ax.scatter(
                [k + {"analytic": -0.08, "learned": 0.08, "expert": 0.0}[agent]] * len(units),
                list(units.values()),
                s=6,
                alpha=0.25,
                color=ax.lines[-1].get_color(),
            )
        if agent in PAPER:
            plot_paper(ax, [k for k in depths if k <= 4], [PAPER[agent][k - 1] for k in depths if k <= 4], style)
    ax.plot(depths, [0.0] * len(depths), color="black", linewidth=2, label="per-morphology policy (cannot enter)")
    ax.set(xlabel="depth K", ylabel="zero-shot success", title="Fig. 3a: zero-shot on unseen arms", ylim=(-0.02, 1.02))
    ax.set_xticks(depths)
    finish_figure(fig, ax, results, "zeroshot", caption="Faint dots: each unseen arm's mean over seeds.", outside=True)
    return fig


ZEROSHOT = Experiment(
    name="zeroshot",
    title="Zero-shot on unseen arms (§4.6, Fig. 3a)",
    builders=AGENTS,
    cells=cells,
    table=table,
    findings=findings,
    figures={"fig3a.png": fig3a},
    paper=PAPER,
    run_order=0,
)
