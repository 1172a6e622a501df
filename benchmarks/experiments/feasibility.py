"""Feasibility screening by a typed plan (paper §4.8): twenty goals on an arm and a quadruped.

The typed planner type-checks each goal against its platform's declared
capabilities and refuses the six that need a sensor the platform lacks, naming
it; the fourteen feasible goals are executed in simulation through the plan and
a body-general skill (the analytic DLS skill on the arm, the base controller on
the quadruped). The unconstrained planner writes the same steps without the
check.
"""

from __future__ import annotations

from benchmarks.experiments.base import EVAL_SEED_BASE, Experiment, make_cell
from benchmarks.narrative import Finding
from benchmarks.results import Results
from policies.typed_plans import GOALS, PLATFORMS, MissingCapabilityError, typed_plan, unconstrained_plan
from seqreach_gym.keys import TaskKey

N_EPISODES = 10  # executions of each feasible goal
PAPER = {"typed_executes": 14, "typed_refuses": 6, "unconstrained_refuses": 0, "feasible": 14, "infeasible": 6}


def execute(goal, seed: int) -> float:
    """Success over ``N_EPISODES`` executions of a feasible goal through its platform's plan view."""
    from policies import evaluate  # lazy: loads torch
    from policies.bodygeneral import AnalyticBaseController, AnalyticReachSkill, BodyGeneralAgent  # lazy: loads torch

    platform = PLATFORMS[goal.platform]
    key = TaskKey(platform.body, goal.subgoals, "AgentPointer", platform.task)
    agent = BodyGeneralAgent(AnalyticReachSkill(), key) if platform.task == "SeqReach" else AnalyticBaseController()
    return evaluate(agent, key, n_episodes=N_EPISODES, seed=seed).success_rate


def compute(runner, cell, config) -> dict:
    rows = []
    for i, goal in enumerate(GOALS):
        row = {"goal": goal.name, "platform": goal.platform, "subgoals": goal.subgoals}
        try:
            typed_plan(goal)
            row.update(typed="executed", success=execute(goal, EVAL_SEED_BASE + cell.seed * 100 + i))
        except MissingCapabilityError as exc:
            row.update(typed="refused", reason=str(exc))
        unconstrained_plan(goal)
        row["unconstrained"] = "planned"
        rows.append(row)
    executed = [r for r in rows if r["typed"] == "executed"]
    return {
        "success": sum(r["success"] for r in executed) / len(executed),
        "n_executions": N_EPISODES * len(executed),
        "goals": rows,
    }


def cells(profile):
    yield make_cell(profile, "feasibility", "typed", "panda+go2", 1, profile.seeds[0], len(GOALS))


def table(results: Results) -> tuple[str, dict]:
    lines = ["| goal | platform | typed planner | execution success | unconstrained planner |", "|---|---|---|---|---|"]
    aggregates = {}
    for r in results.records:
        if r["cell"]["experiment"] != "feasibility":
            continue
        for g in r["goals"]:
            typed = (
                "executed"
                if g["typed"] == "executed"
                else f"refused: {g['reason'].split(' needs ')[1].split(',')[0].split(' which')[0]} missing"
            )
            success = f"{g['success']:.2f}" if "success" in g else "–"
            lines.append(f"| {g['goal']} | {g['platform']} | {typed} | {success} | {g['unconstrained']} |")
        executed = sum(g["typed"] == "executed" for g in r["goals"])
        refused = sum(g["typed"] == "refused" for g in r["goals"])
        lines += [
            "",
            f"Typed planner: executes {executed} (paper {PAPER['typed_executes']}), refuses {refused} "
            f"(paper {PAPER['typed_refuses']}); unconstrained planner: refuses 0 (paper "
            f"{PAPER['unconstrained_refuses']}), "
            f"planning all {refused} infeasible goals for sensors the robot lacks. Execution: {N_EPISODES} "
            f"episodes a goal.",
        ]
        aggregates = {"executed": executed, "refused": refused, "mean_execution_success": r["success"]}
    return "\n".join(lines), aggregates


def findings(agg: dict) -> Finding | None:
    """The feasibility section of ``REPORT.md``."""
    if "executed" not in agg:
        return None
    exact = (agg["executed"], agg["refused"]) == (PAPER["typed_executes"], PAPER["typed_refuses"])
    return Finding(
        f"A typed plan screens goals by the body's capabilities: of {PAPER['feasible']} feasible and "
        f"{PAPER['infeasible']} infeasible goals, the typed planner executes {PAPER['typed_executes']} and refuses "
        f"{PAPER['typed_refuses']}; an unconstrained planner refuses {PAPER['unconstrained_refuses']}.",
        f"The typed planner executes {agg['executed']} (mean execution success {agg['mean_execution_success']:.2f}) "
        f"and refuses {agg['refused']}, each refusal naming the missing capability.",
        "The screening reproduces exactly." if exact else "The screening differs from the paper's counts.",
    )


FEASIBILITY = Experiment(
    name="feasibility",
    title="Feasibility screening by a typed plan (§4.8)",
    builders={"typed": None},
    cells=cells,
    table=table,
    findings=lambda results, agg: findings(agg),
    paper=PAPER,
    run_order=4,
    compute=compute,
    budget_unit="goals",
)
