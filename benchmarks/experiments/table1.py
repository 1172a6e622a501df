"""Table 1's two blocks, within and across morphologies: what both records share.

Each block (:data:`benchmarks.experiments.within.WITHIN`,
:data:`benchmarks.experiments.cross.CROSS`) scores the paper's three agents
by depth beside the paper's values, with further rows, the depth-1 views'
contrasts, the supervision each agent got, rliable's figure and the report's
reading; a record declares what differs (its cells, its paper values, its
appendices, where its agents are scored), never a branch on its name here.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from benchmarks.cells import TRAIN_FIELDS
from benchmarks.experiments.base import SKILL_DEPTH, deliberative, expert, flat
from benchmarks.narrative import (
    DIFFERENT,
    EQUIVALENT,
    UNRESOLVED,
    Finding,
    compare,
    depths_text,
    equivalence,
    est,
    mean,
    series,
)
from benchmarks.results import (
    AGENT_STYLES,
    Results,
    beside_paper,
    diff,
    estimate,
    fmt,
    fmt_p,
    markdown_table,
    n_arms_text,
    paper_value,
)
from benchmarks.stats import (
    CONTROL_MARGIN,
    _seeded_rliable,
    probability_of_improvement,
    score_distribution,
    sign_flip_test,
)

CONTRASTS = ("delib-reactive", "delib-oracle")  # the paired gaps Table 1 shows, as its paper values name them
CONTRAST_TITLES = ("Δ delib−reactive", "Δ delib−oracle")
AGENTS = {"deliberative": deliberative("AgentPointer"), "oracle": flat("Hint"), "reactive": flat("NoHint")}
EXTRA_ROWS = {
    "deliberative_k4": ("Delib., one depth-4 skill for every K", deliberative("AgentPointer", SKILL_DEPTH)),
    "oracle_no_targets": ("Hint without targets (diagnostic, not a paper agent)", flat("HintNoTargets")),
    "nohint_offsets": ("NoHint plus every target's offset (diagnostic, not a paper agent)", flat("NoHintOffsets")),
    "expert": ("DLS expert (the demonstrator)", expert),
}
POI_REPS = 2000  # stratified-bootstrap resamples of the rliable figures
REACTIVE_COLLAPSE = 0.1  # the report's reading: "collapses" means at most this from K = 2 on
PAPER_DEPTHS = (1, 2, 3, 4)  # the depths of the paper's tables and its §4.1 gap-depth correlation
GAP_DEPTH_PAPER = "gap-depth-K1-4"  # the correlation's aggregate over PAPER_DEPTHS, where a run has more


@dataclass(frozen=True)
class Appendix:
    """A section a block adds under its main tables: ``build(results) -> (markdown, aggregates)``, shown under
    ``heading`` where it has text, its aggregates kept under ``name``."""

    heading: str
    name: str
    build: Callable[[Results], tuple[str, dict]]


def agents_table(results: Results, experiment: str, paper: Mapping) -> tuple[str, dict]:
    """Table 1's layout: the three agents by depth and both paired contrasts, beside the paper's."""
    header = ["K"] + [c for column in ("Delib.", "Oracle", "Reactive", *CONTRAST_TITLES) for c in (column, "paper")]
    rows, aggregates = [], {}
    for k in results.depths(experiment):
        est = {a: estimate(results.units(experiment, a, k).values()) for a in AGENTS}
        d_r = diff(*results.paired((experiment, "deliberative", k), (experiment, "reactive", k)))
        d_o = diff(*results.paired((experiment, "deliberative", k), (experiment, "oracle", k)))
        ours = (fmt(est["deliberative"]), fmt(est["oracle"]), fmt(est["reactive"]), fmt(d_r, True), fmt(d_o, True))
        theirs = (paper_value(paper[c], k - 1) for c in ("deliberative", "oracle", "reactive", *CONTRASTS))
        rows.append((k, *beside_paper(ours, theirs)))
        aggregates[f"K{k}"] = {
            **{a: e.to_dict() if e else None for a, e in est.items()},
            "delib-reactive": d_r.to_dict() if d_r else None,
            "delib-oracle": d_o.to_dict() if d_o else None,
        }
    return markdown_table(header, rows), aggregates


def rows_table(results: Results, experiment: str, rows: Mapping[str, str]) -> tuple[str, dict]:
    """Further agents by depth (mean [95% CI over arms]), and each one's paired gap to the deliberative agent."""
    rows = {
        a: label
        for a, label in rows.items()
        if any(results.units(experiment, a, k) for k in results.depths(experiment))
    }
    if not rows:
        return "", {}
    depths = results.depths(experiment)
    lines, out = [], {}
    for agent, label in rows.items():
        cells = [label]
        for k in depths:
            e = estimate(results.units(experiment, agent, k).values())
            d = diff(*results.paired((experiment, agent, k), (experiment, "deliberative", k)))
            cells.append(
                f"{fmt(e)}" + (f" (Δ vs delib. {d.mean:+.3f})" if d is not None and agent != "deliberative" else "")
            )
            out[f"{agent}/K{k}"] = e and e.to_dict()
        lines.append(cells)
    return markdown_table(("agent", *(f"K={k}" for k in depths)), lines), out


def supervision_table(results: Results, experiment: str) -> str:
    """Mean training trajectories, samples and gradient steps per agent and depth, from the cell records."""
    stats = defaultdict(list)
    for r in results.records:
        c = r["cell"]
        if c["experiment"] == experiment and "train" in r:
            stats[(c["agent"], c["depth"])].append(r["train"])
    if not stats:
        return ""
    lines = []
    for (agent, k), rows in sorted(stats.items()):
        mean = {f: np.mean([row[f] for row in rows]) for f in TRAIN_FIELDS}
        shown = (
            f"{mean[f]:,.0f}" if f in ("n_samples", "n_gradient_steps") else f"{mean[f]:.0f}" for f in TRAIN_FIELDS
        )
        lines.append((agent, k, *shown))
    return markdown_table(("agent", "K", "trajectories", "samples", "epochs", "gradient steps"), lines)


def depth1_views_table(results: Results, experiment: str) -> tuple[str, dict]:
    """The three views' paired gaps at K = 1, where they differ only in the offset channel.

    At K = 1 the skill's view is the reactive view plus the offset (target minus
    end effector), and the oracle's is the skill's plus a subgoal index that is
    always 0 (the env's active index cannot pass K - 1). So oracle − reactive
    measures the offset channel, and delib. − oracle compares two views of the
    same information (a null pair: what one initialisation and training seed
    against another gives). Arms a pair does not share are left out of it.
    """
    contrasts = (
        ("oracle", "reactive", "the offset, and a subgoal index that is always 0 at K = 1"),
        ("deliberative", "reactive", "the offset (this is the gate's depth-1 control)"),
        ("deliberative", "oracle", "nothing but the all-zero index column: a null pair"),
    )
    if 1 not in results.depths(experiment) or not all(results.units(experiment, a, 1) for a in AGENTS):
        return "", {}
    rows, out = [], {}
    n_arms = 0
    for a, b, adds in contrasts:
        x, y = results.paired((experiment, a, 1), (experiment, b, 1))
        d, p = diff(x, y), sign_flip_test(x - y) if len(x) else None
        rows.append((f"{a} − {b}", adds, fmt(d, True), fmt_p(p, len(x))))
        out[f"{a}-{b}"] = d and {**d.to_dict(), "sign_flip_p": p}
        n_arms = max(n_arms, len(x))
    header = ("contrast at K = 1", "what the first view adds", "Δ [95% CI over arms]", "exact sign-flip p")
    lines = [markdown_table(header, rows)]
    beyond = _gap_beyond_depth1(results, experiment)
    if beyond is not None:
        d, p = beyond
        lines.append(
            f"\nThe deliberative agent's pooled K = 2..4 gap to the reactive one, less each arm's K = 1 gap "
            f"(a difference in differences over {n_arms_text(d.n_units)}; not a gate row): {fmt(d, True)}, exact "
            f"sign-flip p {fmt_p(p, d.n_units)}."
        )
        out["delib-reactive_pooled_less_K1"] = {**d.to_dict(), "sign_flip_p": p}
    lines.append(
        "\nThe offset is the difference of two fields the reactive view already has (the end effector "
        "and the target), so it adds no information: a gap it opens is one of learning, not of what "
        "the agent can know. The null pair shows how large a gap "
        + (
            f"training seeds alone open with these arms and seeds. Over {n_arms} arms the bootstrap CI runs "
            f"narrow; the exact test's smallest possible p is 2/2^{n_arms} = {2 / 2**n_arms:.4f}."
            if n_arms >= 2
            else "training seeds alone open. Over one arm there is no CI and no test."
        )
    )
    return "\n".join(lines), out


def _gap_beyond_depth1(results: Results, experiment: str):
    """Per arm, (delib. − reactive pooled over K = 2..4) − (delib. − reactive at K = 1): its estimate and exact p."""
    pooled = {a: results.pooled(experiment, a) for a in ("deliberative", "reactive")}
    single = {a: results.units(experiment, a, 1) for a in ("deliberative", "reactive")}
    arms = sorted(set.intersection(*(set(u) for u in (*pooled.values(), *single.values()))))
    if not arms:
        return None
    gaps = np.array(
        [
            pooled["deliberative"][x] - pooled["reactive"][x] - single["deliberative"][x] + single["reactive"][x]
            for x in arms
        ]
    )
    return estimate(gaps), sign_flip_test(gaps)


def run_scores(results: Results, experiment: str) -> tuple[dict[str, np.ndarray], set[str]]:
    """rliable's score matrices: per agent, (arm x seed runs, depth tasks) of success; and the arms they cover."""
    depths = results.depths(experiment)
    scores, arms_run = {}, set()
    for agent in AGENTS:
        runs = defaultdict(dict)
        for r in results.records:
            c = r["cell"]
            if c["experiment"] == experiment and c["agent"] == agent and c["budget"] == results.main_budget(experiment):
                runs[(c["arm"], c["seed"])][c["depth"]] = r["success"]
        complete = [k for k in sorted(runs) if all(d in runs[k] for d in depths)]
        if complete:
            scores[agent] = np.array([[runs[k][d] for d in depths] for k in complete])
            arms_run.update(arm for arm, _ in complete)
    return scores, arms_run


def rliable_figure(results: Results, experiment: str):
    """rliable's performance profiles (fraction of runs above each success level, over all depths) and the
    probability that the deliberative agent beats each rival on a depth task, with stratified-bootstrap CIs."""
    import matplotlib.pyplot as plt  # lazy: loads matplotlib
    from matplotlib.lines import Line2D  # lazy: loads matplotlib
    from rliable import library as rly  # lazy: loads matplotlib
    from rliable import plot_utils  # lazy: loads matplotlib

    scores, arms_run = run_scores(results, experiment)
    rivals = [a for a in AGENTS if a != "deliberative" and a in scores]
    if "deliberative" not in scores or not rivals or len(arms_run) < 2:
        return None
    if any(len(scores[a]) != len(scores["deliberative"]) for a in rivals):
        return None
    taus = np.linspace(0.0, 1.0, 41)
    with _seeded_rliable(0):
        profiles, cis = rly.create_performance_profile(
            scores, taus, custom_profile_func=score_distribution, reps=POI_REPS
        )
    poi = {f"deliberative,{a}": probability_of_improvement(scores["deliberative"], scores[a]) for a in rivals}
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.8), gridspec_kw={"width_ratios": [1.4, 1]})
    colors = {a: AGENT_STYLES[a][0] for a in scores}
    plot_utils.plot_performance_profiles(
        profiles, taus, performance_profile_cis=cis, colors=colors, xlabel=r"success $\tau$", ax=left
    )
    left.set_title(f"{experiment}: performance profiles (arm × seed runs, every K)", fontsize=10)
    left.legend(
        [Line2D([], [], color=colors[a], linewidth=2) for a in profiles], list(profiles), fontsize=9, loc="lower left"
    )
    plot_utils.plot_probability_of_improvement(
        {k: v["probability"] for k, v in poi.items()},
        {k: np.array([v["low"], v["high"]]) for k, v in poi.items()},
        ax=right,
        colors=[AGENT_STYLES[a][0] for a in rivals],
        xlabel="P(deliberative > rival) on a depth task",
        left_ylabel="",
        right_ylabel="",
    )
    fig.text(
        0.01,
        0.005,
        f"95% stratified-bootstrap CIs ({POI_REPS} resamples) over {n_arms_text(len(arms_run))} "
        "x seeds; rliable's estimators.",
        fontsize=7,
    )
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return fig


def block_table(
    results: Results, experiment: str, paper: Mapping, appendices: Sequence[Appendix] = ()
) -> tuple[str, dict]:
    """A Table 1 block: the main table, then the further rows, what the views add at K = 1, the supervision each
    agent got, and the block's own ``appendices`` (each shown, under its heading, where it has text)."""
    text, aggregates = agents_table(results, experiment, paper)
    rows, rows_out = rows_table(results, experiment, {a: label for a, (label, _) in EXTRA_ROWS.items()})
    if rows:
        text += "\n\nFurther rows (mean [95% CI over arms]; Δ paired with the deliberative agent):\n\n" + rows
        aggregates["rows"] = rows_out
    views, views_out = depth1_views_table(results, experiment)
    if views:
        text += "\n\nWhat the views add at K = 1 (paired over arms):\n\n" + views
        aggregates["depth1_views"] = views_out
    supervision = supervision_table(results, experiment)
    if supervision:
        text += "\n\nTraining supervision per cell (means over arms and seeds):\n\n" + supervision
    for appendix in appendices:
        more, out = appendix.build(results)
        if more:
            text += f"\n\n### {appendix.heading}\n\n" + more
            aggregates[appendix.name] = out
    return text, aggregates


def findings(
    results: Results, agg: Mapping, experiment: str, paper: Mapping, where: str, control: str
) -> Finding | None:
    """The section of ``REPORT.md`` for Table 1's ``experiment`` block, from its aggregates: ``where`` its agents
    are scored (the claim's opening words), ``control`` how its depth-1 views note ends (what the block's depth-1
    gap is to the gate)."""
    depths = [k for k in results.depths(experiment) if f"K{k}" in agg]
    # the depths every agent has (a partial run may lack some)
    shown = [k for k in depths if k in PAPER_DEPTHS and all(agg[f"K{k}"].get(a) for a in AGENTS)]
    if not shown:
        return None
    at = lambda agent, k: mean(agg[f"K{k}"].get(agent))  # noqa: E731
    ours = {a: [at(a, k) for k in shown] for a in AGENTS}
    theirs = {a: [paper[a][k - 1] for k in shown] for a in AGENTS}
    deep = [k for k in shown if k >= 2]
    claim = (
        f"{where.capitalize()}, the deliberative agent holds {series(theirs['deliberative'])} at "
        f"{depths_text(shown)}, the oracle-flat agent ties it ({series(theirs['oracle'])}), and the reactive agent "
        f"collapses after one subgoal ({series(theirs['reactive'])})."
    )
    text = (
        f"Over {results.coverage(experiment, 'deliberative')}: deliberative {series(ours['deliberative'])}, "
        f"oracle-flat {series(ours['oracle'])}, reactive {series(ours['reactive'])} at {depths_text(shown)}."
    )
    if deep:
        text += (
            f" At K = {deep[0]}, deliberative − reactive is {est(agg[f'K{deep[0]}']['delib-reactive'], True)} "
            f"and deliberative − oracle {est(agg[f'K{deep[0]}']['delib-oracle'], True)} (paired over arms)."
        )
    readings = []
    if deep:
        worst = max(at("reactive", k) for k in deep)
        collapsed = worst < REACTIVE_COLLAPSE
        readings.append(
            f"The reactive collapse {'reproduces' if collapsed else 'does not reproduce'}: "
            f"{at('reactive', shown[0]):.3f} at K = {shown[0]}, at most {worst:.3f} from K = {deep[0]} on."
        )
        readings.append(oracle_tie_reading({k: agg[f"K{k}"]["delib-oracle"] for k in deep}))
    level = float(np.mean(ours["deliberative"]))
    paper_level = float(np.mean(theirs["deliberative"]))
    readings.append(
        f"The deliberative agent's mean over {depths_text(shown)}, {level:.3f}, is {compare(level, paper_level)} "
        f"the paper's {paper_level:.3f}."
    )
    notes = []
    expert = [agg.get("rows", {}).get(f"expert/K{k}") for k in shown]
    if all(expert):
        notes.append(
            f"The DLS expert, whose successful rollouts are the demos, succeeds {series([mean(e) for e in expert])}: "
            "the agents' ceiling."
        )
    rows = agg.get("rows", {})
    for row, what in (
        ("oracle_no_targets", "The oracle's view without its block of all K targets"),
        ("deliberative_k4", "One depth-4 skill for every K (four times the reach segments a K = 1 cell gets)"),
        ("nohint_offsets", "The reactive view plus every target's offset (no progress state)"),
    ):
        values = [rows.get(f"{row}/K{k}") for k in shown]
        if all(values):
            gaps = [mean(v) - at("deliberative", k) for v, k in zip(values, shown, strict=True)]
            notes.append(
                f"{what} scores {series([mean(v) for v in values])}, {min(gaps):+.3f} to {max(gaps):+.3f} from the "
                "deliberative agent."
            )
    offsets = offsets_readings(results, experiment)
    if offsets:
        notes.append("The NoHintOffsets row's pre-registered readings (as in gate.md): " + " ".join(offsets))
    views = agg.get("depth1_views", {})
    if "deliberative-reactive" in views:
        notes.append(
            f"At K = 1 the deliberative view adds only the offset to the reactive one, and opens "
            f"{est(views['deliberative-reactive'], True)} over it (paper {paper['delib-reactive'][0]}){control}"
        )
    if "oracle-reactive" in views and "deliberative-oracle" in views:
        notes.append(
            f"At K = 1 the oracle's view is the skill's plus a subgoal index that is always 0: oracle − reactive "
            f"{est(views['oracle-reactive'], True)}, deliberative − oracle {est(views['deliberative-oracle'], True)} "
            "(the null pair: how far training seeds alone reach)."
        )
    beyond = views.get("delib-reactive_pooled_less_K1")
    if beyond:
        notes.append(
            f"Each arm's pooled K = 2..4 deliberative − reactive gap less its own K = 1 gap: {est(beyond, True)} "
            f"(exact p = {fmt_p(beyond['sign_flip_p'], beyond['n_units'])}; a difference in differences, not a gate "
            "row)."
        )
    corr = agg.get("correlations", {})
    if GAP_DEPTH_PAPER in corr or "gap-depth" in corr:
        r14 = corr.get(GAP_DEPTH_PAPER, corr.get("gap-depth"))
        notes.append(
            f"Pearson r between the deliberative − reactive gap and K over K = 1..4: {r14:+.2f} (paper "
            f"{paper['gap-depth-correlation']:+.2f}, over the same depths)"
            + (
                f"; over every K run ({', '.join(map(str, depths))}): {corr['gap-depth']:+.2f}."
                if GAP_DEPTH_PAPER in corr
                else "."
            )
        )
    rl = agg.get("rliable", {})
    if rl.get("iqm"):
        iqm = ", ".join(f"{a} {v['iqm']:.3f}" for a, v in rl["iqm"].items())
        poi = rl.get("poi_delib_reactive")
        notes.append(
            f"rliable IQM over arm × seed runs and K tasks: {iqm}"
            + (f"; P(deliberative > reactive) at K ≥ 2 = {poi['probability']:.3f}." if poi else ".")
        )
    differs = tuple(table1_differs(results, agg, experiment, paper))
    return Finding(claim, text, " ".join(readings), tuple(notes), differs)


def table1_differs(results: Results, agg: Mapping, experiment: str, paper: Mapping) -> list[str]:
    """The Table 1 claims our block reverses (see :class:`~benchmarks.narrative.Finding`), each with what we
    measured beside it: the oracle tie, success falling with K, and (cross) the depth-1 control."""
    depths = [k for k in PAPER_DEPTHS if agg.get(f"K{k}") and all(agg[f"K{k}"].get(a) for a in AGENTS)]
    rows, views = agg.get("rows", {}), agg.get("depth1_views", {})
    lines = []
    deep = [k for k in depths if k >= 2]
    apart = [k for k in deep if equivalence(agg[f"K{k}"]["delib-oracle"], CONTROL_MARGIN) == DIFFERENT]
    if apart:
        gaps = [agg[f"K{k}"]["delib-oracle"]["mean"] for k in apart]
        budget = {b: results.units("budget", "oracle", 3, b) for b in results.budgets("budget")}
        budget = {b: float(np.mean(list(u.values()))) for b, u in budget.items() if u}
        shared = 100 if 100 in budget else None
        explained = (
            f"Measured beside it: at K = 3 the oracle-flat agent scores {budget[shared]:.3f} at the shared "
            f"{shared} rollouts and {budget[max(budget)]:.3f} at {max(budget)} (Table 3's sweep, within morphology): "
            "it needs more data than the shared budget gives."
            if shared and max(budget) > shared
            else "Not explained."
        )
        lines.append(
            f"The oracle tie: the paper's oracle-flat agent ties the deliberative one at K ≥ 2; our deliberative "
            f"agent leads it by {min(gaps):+.3f} to {max(gaps):+.3f} at K = {', '.join(map(str, apart))}, each CI "
            "excluding 0. " + explained
        )
    if len(depths) >= 2:
        ours = [agg[f"K{k}"]["deliberative"]["mean"] for k in (depths[0], depths[-1])]
        theirs = [paper["deliberative"][k - 1] for k in (depths[0], depths[-1])]
        if (ours[1] - ours[0]) * (theirs[1] - theirs[0]) < 0:
            k4 = [rows.get(f"deliberative_k4/K{k}") for k in (depths[0], depths[-1])]
            explained = (
                f"Measured beside it: the skill trained on depth-{depths[-1]} rollouts (K segments a rollout) scores "
                f"{k4[0]['mean']:.3f} at K = {depths[0]}, against {ours[0]:.3f} for the K = {depths[0]} skill: "
                "the depth-K skill sees K times the reach segments of the same 100 rollouts."
                if all(k4)
                else "Not explained."
            )
            lines.append(
                f"Success against depth: the paper's deliberative agent goes {theirs[0]:.3f} → {theirs[1]:.3f} from "
                f"K = {depths[0]} to {depths[-1]}; ours goes {ours[0]:.3f} → {ours[1]:.3f}. " + explained
            )
    gap = views.get("deliberative-reactive")
    if experiment == "cross" and gap and equivalence(gap, CONTROL_MARGIN) == DIFFERENT:
        offsets, reactive = rows.get("nohint_offsets/K1"), agg.get("K1", {}).get("reactive")
        delib = agg.get("K1", {}).get("deliberative")
        share = (
            (offsets["mean"] - reactive["mean"]) / (delib["mean"] - reactive["mean"])
            if offsets and reactive and delib and delib["mean"] != reactive["mean"]
            else None
        )
        explained = (
            f"Measured beside it: the reactive view plus the targets' offsets (NoHintOffsets) scores "
            f"{offsets['mean']:.3f} at K = 1, closing {share:.0%} of the gap from the reactive "
            f"{reactive['mean']:.3f} to the deliberative {delib['mean']:.3f}: much of the gap is the offset's "
            "feature form."
            if share is not None
            else "Not explained."
        )
        lines.append(
            f"The depth-1 control: the paper's K = 1 gap deliberative − reactive after transfer is "
            f"{paper['delib-reactive'][0]}; ours is {est(gap, True)}, its CI excluding 0. " + explained
        )
    return lines


def oracle_tie_reading(gaps: dict[int, dict]) -> str:
    """The oracle tie on the deliberative − oracle CIs at K >= 2 (``gaps`` by depth), by :func:`equivalence`: it
    reproduces only where every CI lies inside ``± CONTROL_MARGIN``; where one excludes 0 it does not; else it is
    unresolved at the depths between."""
    reads = {k: equivalence(g, CONTROL_MARGIN) for k, g in gaps.items()}
    apart = [k for k, r in reads.items() if r == DIFFERENT]
    if all(r == EQUIVALENT for r in reads.values()):
        return f"The oracle tie reproduces: every deliberative − oracle CI at K ≥ 2 lies inside ±{CONTROL_MARGIN}."
    if apart:
        values = [gaps[k]["mean"] for k in apart]
        return (
            f"The oracle tie does not reproduce: at {len(apart)} of {len(gaps)} depths from K = 2 the "
            f"deliberative − oracle gap is {min(values):+.3f} to {max(values):+.3f}, each CI excluding 0."
        )
    open_ = [k for k, r in reads.items() if r == UNRESOLVED]
    return (
        f"The oracle tie is unresolved: at K = {', '.join(map(str, open_))} the deliberative − oracle CI includes 0 "
        f"but reaches past ±{CONTROL_MARGIN}."
    )


# What the failed depth-1 control measures (issue 32), fixed before the nohint_offsets cells ran: NoHintOffsets
# holds the skill's K = 1 features and no progress state, so if the control's gap is the offset's feature form,
# (i) its K = 1 gap to the deliberative agent lies within the control's margin and (ii) it still collapses at K >= 2.
OFFSETS_COLLAPSE = 0.10  # "collapses": pooled K = 2..4 success at most this


def offsets_held(gap: dict) -> str:
    """Prediction (i) on the gap's CI: "holds" where the CI lies inside ``± CONTROL_MARGIN``, "fails" where it lies
    wholly outside, "unresolved" where it straddles an edge (its mean alone never decides)."""
    if equivalence(gap, CONTROL_MARGIN) == EQUIVALENT:
        return "holds"
    if gap["low"] > CONTROL_MARGIN or gap["high"] < -CONTROL_MARGIN:
        return "fails"
    return "unresolved"


def offsets_readings(results: Results, experiment: str) -> list[str]:
    """The two pre-registered readings of the ``nohint_offsets`` row in ``experiment`` (see above); none where the
    run has no cells of the row (the quick profile never asks for it)."""
    if not any(results.units(experiment, "nohint_offsets", k) for k in results.depths(experiment)):
        return []
    lines = []
    gap = diff(*results.paired((experiment, "nohint_offsets", 1), (experiment, "deliberative", 1)))
    if gap is None:
        lines.append("(i) needs K = 1 cells of both nohint_offsets and deliberative.")
    else:
        held = offsets_held(gap.to_dict())
        lines.append(
            f"(i) NoHintOffsets − deliberative at K = 1 is {fmt(gap, True)} over "
            f"{n_arms_text(gap.n_units)}; "
            f"prediction |gap| ≤ {CONTROL_MARGIN}, read on the CI: **{held}**."
        )
    pooled = results.pooled(experiment, "nohint_offsets")
    if not pooled:
        lines.append("(ii) needs cells at K = 2..4.")
    else:
        e = estimate(pooled.values())
        held = "holds" if e.mean <= OFFSETS_COLLAPSE else "fails"
        lines.append(
            f"(ii) NoHintOffsets pooled over K = 2..4 is {fmt(e)}; prediction (still collapses) "
            f"≤ {OFFSETS_COLLAPSE}: **{held}**."
        )
    return lines
