"""Walk-then-reach on the Unitree G1 (paper §4.7): Figure 3b and its table.

* The composed agent: the two-step plan ``goto`` then ``reach`` sequences a
  locomotion skill trained on quadruped ``Goto`` demonstrations (Go2 and
  ANYmal C, the body-invariant ``BaseFrame`` view) and a manipulation skill
  trained on the G1 right arm's reach demonstrations; it never sees a
  composite demonstration.
* The monolith: one flat policy (the shared architecture and budget) trained on
  5 to 80 composite demonstrations.
* The arm subsystem: a reach skill trained on a source arm (panda, 100 rollouts)
  transferred to the G1 right arm with 3 or 10 target demonstrations (frozen
  trunk, new encoder and head), against the same architecture trained from
  scratch on the same demonstrations; paired per seed.
* Beside them, the locomotion skill alone on the G1's own base (``Goto-g1``),
  and the composite task's expert.
"""

from __future__ import annotations

import numpy as np

from benchmarks.experiments.base import SKILL_DEPTH, Built, Experiment, make_cell
from benchmarks.narrative import Finding
from benchmarks.results import Results
from benchmarks.stats import bootstrap_mean_ci
from policies.config import AgentConfig
from seqreach_gym.bases import QUADRUPEDS
from seqreach_gym.keys import TaskKey

BODY = "g1"
ARM = "g1_right_arm"
ARM_SOURCE = "panda"
MONOLITH_DEMOS = (5, 10, 20, 40, 80)
ARM_SHOTS = (3, 10)  # fixed before any run
WALKREACH = TaskKey(BODY, 2, None, "WalkReach")

PAPER = {
    "composed": 0.983,
    "composed_seeds": (1.0, 1.0),
    "phase1": 1.0,
    "monolith": {10: 0.283, 20: 0.700, 40: 0.983},
    "arm_transfer": (0.322, 0.096),
    "arm_scratch": (0.094, 0.039),
    "arm_gain": (0.228, 0.100),
    "arm_gain_seeds": (0.183, 0.367, 0.133),
}


def locomotion_skill(runner, cell, config: AgentConfig):
    """One BaseFrame skill trained on the quadrupeds' depth-4 Goto demonstrations (their reach segments), pooled."""
    key = TaskKey(QUADRUPEDS[0], SKILL_DEPTH, "BaseFrame", "Goto")

    def build(resume):
        from policies import train_bc  # lazy: loads torch

        demos = [
            d for base in QUADRUPEDS for d in runner.demos(key.with_arm(base), cell.budget, cell.seed, cell.regime)
        ]
        return train_bc(key, demos, seed=cell.seed, config=config, resume=resume)

    return runner.cached_training(
        f"loco-{cell.regime}-{'+'.join(QUADRUPEDS)}-K{SKILL_DEPTH}-n{cell.budget}-s{cell.seed}-{runner.tag(config)}",
        build,
    )


def manipulation_skill(runner, cell, config: AgentConfig):
    return runner.bc_agent(TaskKey(ARM, SKILL_DEPTH, "AgentPointer"), cell.budget, cell.seed, config, cell.regime)


def composed(runner, cell, config: AgentConfig) -> Built:
    from policies.composition import ComposedAgent  # lazy: loads torch

    key = WALKREACH.with_view("Composed")
    agent = ComposedAgent(locomotion_skill(runner, cell, config), manipulation_skill(runner, cell, config), key)
    return Built(agent, key, {"composite_demos": 0})


def locomotion_on_g1(runner, cell, config: AgentConfig) -> Built:
    """The quadruped-trained locomotion skill alone, on the humanoid's base (a body it never saw)."""
    from policies import DeliberativeAgent  # lazy: loads torch

    key = TaskKey(BODY, cell.depth, "BaseFrame", "Goto")
    return Built(DeliberativeAgent(locomotion_skill(runner, cell, config)), key)


def monolith(runner, cell, config: AgentConfig) -> Built:
    key = WALKREACH.with_view("Monolith")
    agent = runner.bc_agent(key, cell.budget, cell.seed, config, cell.regime)
    return Built(agent, key, {"composite_demos": cell.budget})


def walkreach_expert(runner, cell, config: AgentConfig) -> Built:
    from policies.expert import WalkReachExpert  # lazy: loads torch

    return Built(WalkReachExpert, WALKREACH)


def arm_transfer(runner, cell, config: AgentConfig) -> Built:
    from policies import transfer  # lazy: loads torch

    key = TaskKey(ARM, 1, "AgentPointer")
    source = runner.bc_agent(key.with_arm(ARM_SOURCE), 100, cell.seed, config, cell.regime)
    agent = runner.cached_training(
        f"arm-xfer-{cell.regime}-{ARM_SOURCE}-to-{ARM}-n{cell.budget}-s{cell.seed}-{runner.tag(config)}",
        lambda resume: transfer(
            source, key, runner.demos(key, cell.budget, cell.seed, cell.regime), seed=cell.seed, resume=resume
        ),
    )
    return Built(agent, key)


def arm_scratch(runner, cell, config: AgentConfig) -> Built:
    key = TaskKey(ARM, 1, "AgentPointer")
    return Built(runner.bc_agent(key, cell.budget, cell.seed, config, cell.regime), key)


def arm_expert(runner, cell, config: AgentConfig) -> Built:
    from policies import DLSExpert  # lazy: loads torch

    return Built(DLSExpert, TaskKey(ARM, 1))


AGENTS = {
    "composed": composed,
    "monolith": monolith,
    "expert": walkreach_expert,
    "locomotion_on_g1": locomotion_on_g1,
    "arm_transfer": arm_transfer,
    "arm_scratch": arm_scratch,
    "arm_expert": arm_expert,
}


def cells(profile):
    first = profile.seeds[0]
    for seed in profile.seeds:
        yield make_cell(profile, "composition", "composed", BODY, 2, seed, profile.n_demos)
        yield make_cell(profile, "composition", "locomotion_on_g1", BODY, 2, seed, profile.n_demos)
        for n in MONOLITH_DEMOS:
            yield make_cell(profile, "composition", "monolith", BODY, 2, seed, n)
        for n in ARM_SHOTS:
            for agent in ("arm_transfer", "arm_scratch"):
                yield make_cell(profile, "composition", agent, ARM, 1, seed, n)
        if seed == first:
            yield make_cell(profile, "composition", "expert", BODY, 2, seed, profile.n_demos)
            yield make_cell(profile, "composition", "arm_expert", ARM, 1, seed, profile.n_demos)


def _per_seed(results: Results, agent: str, budget: int | None = None, field: str = "success") -> dict[int, float]:
    out = {}
    for r in results.records:
        c = r["cell"]
        if c["experiment"] == "composition" and c["agent"] == agent and (budget is None or c["budget"] == budget):
            if field == "phase1":
                reached = np.asarray(r["episodes"]["subgoals_reached"])
                out[c["seed"]] = float(np.mean(reached >= 1))
            else:
                out[c["seed"]] = float(r[field])
    return out


def _ms(values) -> str:
    values = np.asarray(list(values), dtype=np.float64)
    if not len(values):
        return "n/a"
    sd = f" ± {values.std(ddof=1):.3f}" if len(values) > 1 else ""
    return f"{values.mean():.3f}{sd} (n={len(values)})"


def table(results: Results) -> tuple[str, dict]:
    composed_s, phase1 = _per_seed(results, "composed"), _per_seed(results, "composed", field="phase1")
    loco = _per_seed(results, "locomotion_on_g1")
    expert = _per_seed(results, "expert")
    lines = [
        "| agent | composite demos | success (mean ± sd over seeds) | paper | phase-1 completion | paper |",
        "|---|---|---|---|---|---|",
        f"| composed: plan + quadruped locomotion skill + arm skill | 0 | {_ms(composed_s.values())} | "
        f"{PAPER['composed']} "
        f"| {_ms(phase1.values())} | {PAPER['phase1']} |",
    ]
    aggregates = {"composed": composed_s, "phase1": phase1}
    for n in MONOLITH_DEMOS:
        values, p1 = _per_seed(results, "monolith", n), _per_seed(results, "monolith", n, "phase1")
        if values:
            lines.append(
                f"| monolith (flat BC) | {n} | {_ms(values.values())} | {PAPER['monolith'].get(n, '–')} | "
                f"{_ms(p1.values())} | – |"
            )
            aggregates[f"monolith_n{n}"] = values
    if expert:
        lines.append(f"| the composite task's expert | – | {_ms(expert.values())} | – | – | – |")
    if loco:
        lines += [
            "",
            f"The quadruped-trained locomotion skill alone on the G1's base (Goto-g1-K2, a body it never saw): "
            f"{_ms(loco.values())}.",
        ]
        aggregates["locomotion_on_g1"] = loco
    lines += [
        "",
        "Arm subsystem (G1 right arm, single reach, K = 1): a panda skill transferred (frozen trunk, new encoder "
        "and head) against the same architecture from scratch, on the same target demonstrations, paired per seed.",
        "",
        "| target demos | transfer | scratch | gain | per-seed gains | paper (transfer / scratch / gain) |",
        "|---|---|---|---|---|---|",
    ]
    arm_expert = _per_seed(results, "arm_expert")
    for n in ARM_SHOTS:
        few, scratch = _per_seed(results, "arm_transfer", n), _per_seed(results, "arm_scratch", n)
        seeds = sorted(set(few) & set(scratch))
        if not seeds:
            continue
        gains = [few[s] - scratch[s] for s in seeds]
        paper = (
            f"{PAPER['arm_transfer'][0]} ± {PAPER['arm_transfer'][1]} / {PAPER['arm_scratch'][0]} ± "
            f"{PAPER['arm_scratch'][1]} / "
            f"+{PAPER['arm_gain'][0]} ± {PAPER['arm_gain'][1]}"
        )
        lines.append(
            f"| {n} | {_ms(few[s] for s in seeds)} | {_ms(scratch[s] for s in seeds)} | {_ms(gains)} | "
            f"{', '.join(f'{g:+.3f}' for g in gains)} | {paper} |"
        )
        aggregates[f"arm_n{n}"] = {"transfer": few, "scratch": scratch, "gains": gains}
    if arm_expert:
        lines.append(f"\nThe arm task's expert: {_ms(arm_expert.values())}.")
    return "\n".join(lines), aggregates


def findings(results: Results, agg: dict) -> Finding | None:
    """The walk-then-reach section of ``REPORT.md``."""
    if not agg.get("composed"):
        return None
    avg = lambda values: float(np.mean(list(values.values())))  # noqa: E731
    monolith = {n: avg(agg[f"monolith_n{n}"]) for n in MONOLITH_DEMOS if agg.get(f"monolith_n{n}")}
    claim = (
        f"On the Unitree G1, composing the plan with a locomotion skill trained on the Go2 and an arm skill "
        f"succeeds {PAPER['composed']} with no composite demos (phase-1 completion {PAPER['phase1']}), while a flat "
        f"monolith needs composite demos ({', '.join(f'{v} at {n}' for n, v in PAPER['monolith'].items())}); a "
        f"panda skill transferred to the G1's arm gains {PAPER['arm_gain'][0]:+.3f} over scratch."
    )
    ours = f"Composed {avg(agg['composed']):.3f} (phase 1 {avg(agg['phase1']):.3f}, mean over seeds)" + (
        "; monolith " + ", ".join(f"{v:.3f} at {n}" for n, v in monolith.items()) + " composite demos"
        if monolith
        else ""
    )
    arm = [(n, agg[f"arm_n{n}"]) for n in ARM_SHOTS if agg.get(f"arm_n{n}")]
    if arm:
        ours += "; arm transfer − scratch " + ", ".join(
            f"{np.mean(a['gains']):+.3f} at {n} target demos" for n, a in arm
        )
    readings = [
        f"Composition {'reproduces' if avg(agg['composed']) >= PAPER['composed'] - 0.05 else 'falls short'}: "
        f"{avg(agg['composed']):.3f} against the paper's {PAPER['composed']}."
    ]
    shared = [n for n in monolith if n in PAPER["monolith"]]
    if shared:
        weaker = all(monolith[n] < PAPER["monolith"][n] for n in shared)
        readings.append(
            f"Our monolith is {'weaker than' if weaker else 'not uniformly weaker than'} the paper's at every shared "
            "demo count (" + ", ".join(f"{monolith[n]:.3f} vs {PAPER['monolith'][n]}" for n in shared) + ")."
        )
    differs = []
    if arm:
        gains = [g for _, a in arm for g in a["gains"]]
        if sum(g < 0 for g in gains) > len(gains) / 2 and PAPER["arm_gain"][0] > 0:
            differs.append(
                f"The G1 arm transfer: the paper's panda skill transferred to the G1's arm gains "
                f"{PAPER['arm_gain'][0]:+.3f} over scratch; ours is below scratch in {sum(g < 0 for g in gains)} of "
                f"{len(gains)} seed pairs (mean {np.mean(gains):+.3f}). Not explained."
            )
        readings.append(
            "The arm subsystem does not reproduce: the transferred skill is below scratch in "
            f"{sum(g < 0 for g in gains)} of {len(gains)} seed pairs."
            if sum(g < 0 for g in gains) > len(gains) / 2
            else f"The transferred arm skill beats scratch in {sum(g > 0 for g in gains)} of {len(gains)} seed pairs."
        )
    notes = ()
    if agg.get("locomotion_on_g1"):
        notes = (
            f"The quadruped-trained locomotion skill alone on the G1's base, a body it never saw: "
            f"{avg(agg['locomotion_on_g1']):.3f}.",
        )
    return Finding(claim, ours + ".", " ".join(readings), notes, tuple(differs))


def fig3b(results: Results):
    import matplotlib.pyplot as plt  # lazy: loads matplotlib

    points = [(n, list(_per_seed(results, "monolith", n).values())) for n in MONOLITH_DEMOS]
    points = [(n, v) for n, v in points if v]
    composed_s = list(_per_seed(results, "composed").values())
    if not points and not composed_s:
        return None
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    if points:
        est = [bootstrap_mean_ci(v) for _, v in points]
        x = [n for n, _ in points]
        ax.plot(x, [e.mean for e in est], marker="s", color="tab:green", label="monolith (flat BC on composite demos)")
        ax.fill_between(x, [e.low for e in est], [e.high for e in est], color="tab:green", alpha=0.15)
        ax.plot(
            list(PAPER["monolith"]),
            list(PAPER["monolith"].values()),
            ":",
            marker="s",
            markerfacecolor="none",
            color="tab:green",
        )
    if composed_s:
        e = bootstrap_mean_ci(composed_s)
        ax.axhline(e.mean, color="tab:blue", label="composed agent, 0 composite demos")
        ax.axhspan(e.low, e.high, color="tab:blue", alpha=0.12)
        ax.axhline(
            PAPER["composed"],
            color="tab:blue",
            linestyle=":",
            linewidth=1,
            label=f"paper's composed agent ({PAPER['composed']})",
        )
    ax.set(
        xscale="log",
        xlabel="composite demonstrations",
        ylabel="walk-then-reach success",
        ylim=(-0.02, 1.02),
        title="Fig. 3b: composition on the Unitree G1",
    )
    ax.set_xticks(list(MONOLITH_DEMOS), [str(n) for n in MONOLITH_DEMOS])
    ax.minorticks_off()
    ax.legend(fontsize=8, title="dotted, hollow: paper", title_fontsize=7)
    n_seeds = len({r["cell"]["seed"] for r in results.records if r["cell"]["experiment"] == "composition"})
    fig.text(0.01, 0.005, f"Lines: mean over {n_seeds} seeds; bands: 95% bootstrap CIs over seeds.", fontsize=7)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    return fig


COMPOSITION = Experiment(
    name="composition",
    title="Walk-then-reach on the Unitree G1 (§4.7, Fig. 3b)",
    builders=AGENTS,
    cells=cells,
    table=table,
    findings=findings,
    figures={"fig3b.png": fig3b},
    paper=PAPER,
    run_order=1,
    budget_unit=None,
)
