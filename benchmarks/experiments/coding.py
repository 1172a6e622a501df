"""Interface codings (paper §4.5): Table 4 and the coding gate row.

The deliberative skill's planner-to-skill channel coded three ways at identical
upstream information (V1 structured coordinates, V2 78-way token, V3 8-centroid
latent), each under the cross-morphology protocol. Beside the skills, a
scripted reader of each channel (the DLS expert steering on the decoded offset;
a diagnostic row, not an agent of the paper) shows how much of the task each
channel's information supports without learning.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from benchmarks.cells import Cell
from benchmarks.experiments.base import Builder, Built, Experiment, agent_sweep, deliberative
from benchmarks.narrative import Finding, est, excludes_zero, mean, series
from benchmarks.results import Results, beside_paper, diff, estimate, fmt, fmt_p, markdown_table, paper_value
from benchmarks.stats import acceptance_gate, paired_difference, sign_flip_test
from seqreach_gym.keys import TaskKey

VIEWS = {"V1": "AgentPointer", "V2": "Token", "V3": "Latent"}
READERS = {f"expert_{name}": view for name, view in VIEWS.items()}


def reader(view: str) -> Builder:
    """The DLS expert steering on the offset decoded from ``view``'s channel
    (:class:`policies.expert.CodedChannelExpert`)."""

    def build(runner, cell: Cell, config) -> Built:
        from policies.expert import CodedChannelExpert  # lazy: loads torch

        return Built(functools.partial(CodedChannelExpert, coding=view), TaskKey(cell.arm, cell.depth))

    return build


AGENTS = {
    **{name: deliberative(view) for name, view in VIEWS.items()},
    **{name: reader(v) for name, v in READERS.items()},
}

# Last entry: pooled K = 2..4.
PAPER = {
    "V1": (0.631, 0.608, 0.586, 0.574, 0.590),
    "V2": (0.574, 0.506, 0.480, 0.455, 0.480),
    "V3": (0.237, 0.145, 0.091, 0.069, 0.102),
    "V1-V2": (
        "+0.057 [+0.010, +0.103]",
        "+0.102 [+0.017, +0.183]",
        "+0.106 [+0.042, +0.169]",
        "+0.119 [+0.056, +0.183]",
        "+0.109 [+0.041, +0.175]",
    ),
    "p": (0.0625, 0.0781, 0.0312, 0.0312, 0.0312),
    "gate": "V1 0.590 vs V2 0.480, gap +0.109 [+0.041, +0.175], exact p = 0.031",
}


def paper_p(j: int | None) -> str:
    """The paper's exact p at its column ``j`` (K = 1..4, pooled), or a dash where it has none."""
    return "–" if j is None else format(PAPER["p"][j], ".4f")


def table4(results: Results) -> tuple[str, dict]:
    header = ("K", "V1 structured", "paper", "V2 token", "paper", "V3 latent", "paper", "Δ V1−V2", "paper")
    table, aggregates = [], {}
    rows = [(k, {v: results.units("coding", v, k) for v in VIEWS}) for k in results.depths("coding")]
    if rows:
        rows.append(("pooled 2–4", {v: results.pooled("coding", v) for v in VIEWS}))
    for k, units in rows:
        est = {v: estimate(u.values()) for v, u in units.items()}
        arms = sorted(set(units["V1"]) & set(units["V2"]))
        a, b = np.array([units["V1"][x] for x in arms]), np.array([units["V2"][x] for x in arms])
        d = diff(a, b)
        p = sign_flip_test(a - b) if len(arms) else None
        j = 4 if isinstance(k, str) else (k - 1 if k <= 4 else None)
        ours = (fmt(est["V1"]), fmt(est["V2"]), fmt(est["V3"]), fmt(d, True), fmt_p(p, len(arms)))
        theirs = (*(paper_value(PAPER[c], j) for c in ("V1", "V2", "V3", "V1-V2")), paper_p(j))
        table.append((k, *beside_paper(ours, theirs)))
        aggregates[str(k)] = {**{v: e and e.to_dict() for v, e in est.items()}, "V1-V2": d and d.to_dict(), "p": p}
    lines = [markdown_table((*header, "exact p", "paper"), table)]
    if rows:
        lines += [
            "",
            "; ".join(f"{v}: {results.coverage('coding', v)}" for v in VIEWS)
            + ". Each Δ and p pairs V1 with V2 on the arms both have.",
        ]
    reader_lines, aggregates["readers"] = readers_table(results)
    return "\n".join(lines + reader_lines), aggregates


def twin(cell: Cell) -> Cell | None:
    """The expert reading V1 reads the exact offset: the within experiment's expert cell (same task, same episodes)."""
    if cell.agent != "expert_V1":
        return None
    return dataclasses.replace(cell, experiment="within", agent="expert", source=None)


def readers_table(results: Results) -> tuple[list[str], dict]:
    """Each channel read by the scripted DLS reader, beside the skill trained on it."""
    depths = [k for k in results.depths("coding") if any(results.units("coding", r, k) for r in READERS)]
    if not depths:
        return [], {}
    lines = [
        "",
        (
            "What each channel lets a scripted reader do: the DLS expert steering on the offset decoded from the "
            "channel (the token's direction times its bin's length; the latent's centroid mean under its weights). "
            "A diagnostic, not an agent of the paper."
        ),
        "",
    ]
    rows, aggregates = [], {}
    for k in depths:
        est = {a: estimate(results.units("coding", a, k).values()) for a in (*READERS, *VIEWS)}
        rows.append((k, *(fmt(est[a]) for a in (*READERS, *VIEWS))))
        aggregates[str(k)] = {a: est[a] and est[a].to_dict() for a in READERS}
    lines.append(markdown_table(("K", "expert reading V1", "V2", "V3", "skill on V1", "V2", "V3"), rows))
    lines += ["", "; ".join(f"{a}: {results.coverage('coding', a)}" for a in READERS) + "."]
    return lines, aggregates


def gate(results: Results) -> list:
    """V1 pooled K = 2..4 against the stronger of V2 and V3, with V2 clearing the cross reactive floor."""
    v1, v2, v3 = (results.pooled("coding", v) for v in VIEWS)
    reactive = results.pooled("cross", "reactive")
    arms = sorted(set(v1) & set(v2) & set(v3))
    if not arms:
        return []
    floor = [reactive.get(a) for a in arms]
    v2_arr = np.array([v2[a] for a in arms])
    clearance = None if None in floor else paired_difference(v2_arr, np.array(floor))
    holds = clearance is not None and clearance.low > 0
    return [
        acceptance_gate(
            "structured coding V1, cross-morphology, pooled K=2..4",
            [v1[a] for a in arms],
            {"V2 token": v2_arr, "V3 latent": np.array([v3[a] for a in arms])},
            control="V2 clears the cross reactive floor, CI excludes 0 (our pre-registration)",
            control_value=clearance and clearance.mean,
            control_holds=bool(holds),
            control_ci=clearance,
        )
    ]


def same_cells(results: Results, a: tuple[str, str], b: tuple[str, str]) -> tuple[int, int]:
    """(cells of series ``a`` with the same success as ``b``'s cell of the same arm, depth and seed, cells paired)."""
    index = {
        (c["arm"], c["depth"], c["seed"]): r["success"]
        for r in results.records
        if ((c := r["cell"])["experiment"], c["agent"]) == b
    }
    pairs = [
        (r["success"], index[key])
        for r in results.records
        if ((c := r["cell"])["experiment"], c["agent"]) == a and (key := (c["arm"], c["depth"], c["seed"])) in index
    ]
    return sum(x == y for x, y in pairs), len(pairs)


def findings(results: Results, agg: dict) -> Finding | None:
    """Table 4's section of ``REPORT.md``."""
    pooled = agg.get("pooled 2–4")
    if not pooled or not all(pooled.get(v) for v in VIEWS):
        return None
    claim = (
        f"Coding the planner-to-skill channel as structured coordinates (V1) transfers best: pooled over K = 2..4, "
        f"V1 {PAPER['V1'][4]:.3f}, the 78-way token V2 {PAPER['V2'][4]:.3f}, the 8-centroid latent V3 "
        f"{PAPER['V3'][4]:.3f}; V1 − V2 {PAPER['V1-V2'][4]}, exact p = {PAPER['p'][4]}."
    )
    ours = (
        f"Pooled over K = 2..4: V1 {est(pooled['V1'])}, V2 {est(pooled['V2'])}, V3 {est(pooled['V3'])}; "
        f"V1 − V2 {est(pooled['V1-V2'], True)}, exact p = {fmt_p(pooled['p'], pooled['V1-V2']['n_units'])}."
    )
    gap = pooled["V1-V2"]
    order = sorted(VIEWS, key=lambda v: -pooled[v]["mean"])
    reading = (
        f"The ordering is {' > '.join(order)}"
        + (" as in the paper" if order == list(VIEWS) else ", not the paper's V1 > V2 > V3")
        + (
            "; V1's lead over V2 is clear (its CI excludes 0)."
            if excludes_zero(gap) and gap["mean"] > 0
            else "; V1's lead over V2 is not established (its CI includes 0)."
        )
        + (
            f" V3 keeps {pooled['V3']['mean'] / pooled['V1']['mean']:.2f} of V1's success, against the paper's "
            f"{PAPER['V3'][4] / PAPER['V1'][4]:.2f}."
            if pooled["V1"]["mean"] > 0
            else ""
        )
    )
    notes = []
    same, total = same_cells(results, ("coding", "V1"), ("cross", "deliberative"))
    if total:
        notes.append(
            f"V1 is the cross block's deliberative agent: the same builder under the same protocol, with the same "
            f"success in {same} of {total} cells."
        )
    readers = agg.get("readers", {})
    if readers:
        depths = sorted(readers, key=int)
        notes.append(
            "What each channel lets a scripted reader do (the DLS expert steering on the decoded offset; a "
            "diagnostic): "
            + "; ".join(
                f"reading {v} {series([mean(readers[k].get(f'expert_{v}')) for k in depths])}"
                for v in VIEWS
                if all(readers[k].get(f"expert_{v}") for k in depths)
            )
            + f" at K = {', '.join(depths)}."
        )
    same, total = same_cells(results, ("coding", "expert_V1"), ("within", "expert"))
    if total:
        notes.append(
            f"The expert reading V1 is the within expert itself (a twin cell): the same success in {same} of "
            f"{total} cells."
        )
    differs = []
    if not (excludes_zero(gap) and gap["mean"] > 0):
        deep = sorted((k for k in readers if int(k) >= 2), key=int)
        explained = (
            "Measured beside it: a scripted reader (the DLS expert steering on the decoded offset) scores "
            + series([mean(readers[k].get("expert_V1")) for k in deep])
            + " on V1 and "
            + series([mean(readers[k].get("expert_V2")) for k in deep])
            + f" on V2 at K = {', '.join(deep)}: the 78-way token keeps what a controller needs."
            if deep and all(readers[k].get("expert_V1") and readers[k].get("expert_V2") for k in deep)
            else "Not explained."
        )
        differs.append(
            f"V1 against V2: the paper's structured coordinates lead the 78-way token by {PAPER['V1-V2'][4]} pooled "
            f"over K = 2..4; ours V1 − V2 is {est(gap, True)}, no lead. " + explained
        )
    return Finding(claim, ours, reading, tuple(notes), tuple(differs))


CODING = Experiment(
    name="coding",
    title="Table 4: interface codings, cross-morphology",
    builders=AGENTS,
    cells=lambda profile: agent_sweep(profile, "coding", tuple(AGENTS), transfer=True),
    table=table4,
    gate=gate,
    paper=PAPER,
    run_order=8,
    twin=twin,
    findings=findings,
)
