"""The RL experiments of the paper profile (rl_targets, rl_gap): their records, their reading rules and the
budget link."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch as th

from benchmarks.experiments.rl_gap import answer, budget_multiple, gap
from benchmarks.experiments.rl_targets import Cellish, cell_grid, smallest_budget, steps_to
from benchmarks.profiles import PROFILES
from benchmarks.results import Results
from policies import evaluate
from policies.zoo import learn_with_checkpoints, make_learner
from seqreach_gym.errors import InvalidArgumentError

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_tiny_rl_gap_grid_runs_end_to_end(tmp_path):
    out = tmp_path / "rl_gap"
    command = [
        sys.executable,
        str(ROOT / "benchmarks" / "run.py"),
        "--experiments",
        "rl_gap",
        "--arms",
        "panda",
        "--seeds",
        "0",
        "--episodes",
        "2",
        "--demos",
        "3",
        "--epochs",
        "1",
        "--min-steps",
        "0",
        "--rl-scale",
        "1000",
        "--workers",
        "2",
        "--out",
        str(out),
    ]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert result.returncode == 0, result.stderr[-3000:]
    records = json.loads((out / "summary.json").read_text())["cells"]
    assert {r["cell"]["agent"] for r in records} == {"rppo_scratch", "rppo_bc", "ppo_stack", "ppo_nohint", "ppo_hint"}
    for r in records:
        assert r["cell"]["budget"] == PROFILES["paper"].rl_gap_steps // 1000
        budget = r["cell"]["budget"]
        points = {budget * i // 10 for i in range(1, 11)} | {budget // 4, budget // 2, budget}  # tenths and the tests
        assert r["env_steps"] >= budget and len(r["curve"]) == len(points) and len(r["tests"]) == 3
        reached = np.array(r["episodes"]["subgoals_reached"])
        assert r["tests"][-1][1] == r["success"] == np.mean(reached == 2)
        assert len(r["first_subgoal"]) == 3 and r["first_subgoal"][-1][1] == np.mean(reached >= 1)
        assert r["hyperparams"].startswith("hyperparams/") and r["hyperparams"].endswith(
            (
                "ppo.yml [default]",
                "ppo_framestack.yml [default]",
                "ppo_lstm.yml [default] with normalize, policy_kwargs",
                "ppo_lstm.yml [default]",
            )
        )
    assert (out / "fig_rl.png").is_file()
    assert "The answer at K = 2" in (out / "tables.md").read_text()


def _record(experiment, agent, arm, seed, success, curve, depth=2, budget=1000, **extra):
    cell = {"experiment": experiment, "agent": agent, "arm": arm, "depth": depth, "seed": seed, "budget": budget}
    return {"cell": cell, "success": success, "curve": curve, **extra}


def _gap_results(rppo: list[float], nohint: list[float], hint: list[float], rppo_curve=None) -> Results:
    runs = [(arm, seed) for arm in ("panda", "ur10e") for seed in (0, 1, 2)]
    hint_curve = [(100, 0.5), (200, 0.9), (1000, 1.0)]
    records = []
    for agent, values in (("rppo_scratch", rppo), ("ppo_nohint", nohint), ("ppo_hint", hint)):
        for (arm, seed), value in zip(runs, values, strict=True):
            curve = hint_curve if agent == "ppo_hint" else (rppo_curve or [(1000, value)])
            records.append(_record("rl_gap", agent, arm, seed, value, curve))
    return Results(records)


def test_rl_gap_reads_recovers_in_part_and_not_by_its_stated_rule():
    ones, zeros = [1.0] * 6, [0.0] * 6
    assert "rppo_scratch recovers progress tracking" in answer(_gap_results(ones, zeros, ones), 2)
    assert "rppo_scratch recovers it in part" in answer(_gap_results([0.5] * 6, zeros, ones), 2)
    assert "rppo_scratch does not recover it" in answer(_gap_results(zeros, zeros, ones), 2)
    assert answer(Results([]), 2) == ""


def test_rl_gap_pairs_runs_by_arm_and_seed():
    results = _gap_results([0.1, 0.2, 0.3, 0.4, 0.5, 0.6], [0.0] * 6, [1.0] * 6)
    g = gap(results, "rppo_scratch", "ppo_hint", 2)
    assert g.n_units == 6 and g.mean == pytest.approx(np.mean([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]) - 1.0)
    # a run the other agent lacks is left out of the pairing
    partial = Results([r for r in results.records if not (r["cell"]["agent"] == "ppo_hint" and r["cell"]["seed"] == 2)])
    assert gap(partial, "rppo_scratch", "ppo_hint", 2).n_units == 4


def test_budget_multiple_compares_steps_to_the_level_with_the_informed_controls():
    reached = _gap_results([1.0] * 6, [0.0] * 6, [1.0] * 6, rppo_curve=[(400, 0.5), (800, 0.85)])
    assert budget_multiple(reached, "rppo_scratch", 2).startswith("needs 4.0x")  # 800 against the control's 200
    never = _gap_results([0.0] * 6, [0.0] * 6, [1.0] * 6)
    assert budget_multiple(never, "rppo_scratch", 2).startswith("would need more than 5.0x")  # its budget 1000 / 200
    assert "6 of 6 runs never do" in budget_multiple(never, "rppo_scratch", 2)


def test_rl_targets_budget_is_the_first_grid_point_whose_validation_mean_meets_the_target():
    """Validation chooses the budget; the test success at the grid's budgets never does (here it says otherwise)."""
    curves = [[(125, 0.1), (250, 0.8), (500, 0.95), (1000, 1.0)], [(125, 0.2), (250, 1.0), (500, 0.85), (1000, 0.9)]]
    records = [{"curve": c, "grid": [(250, 0.0), (500, 0.0), (1000, 1.0)]} for c in curves]
    assert smallest_budget(records, (250, 500, 1000), 0.9) == 250  # validation means 0.9, 0.9, 0.95
    assert smallest_budget(records, (250, 500, 1000), 0.95) == 1000
    assert smallest_budget(records, (250, 500, 1000), 0.99) is None
    fractions = [{"curve": [(10, v)], "grid": []} for v in (0.85, 0.95, 0.9, 0.9, 0.9, 0.85, 0.95)]
    assert smallest_budget(fractions, (10,), 0.9) == 10, "a mean equal to the target in exact arithmetic meets it"
    assert smallest_budget([{"curve": [(5, 1.0)], "grid": []}], (10,), 0.9) is None, "a curve short of the budget"
    assert steps_to([(10, 0.2), (20, 0.9), (30, 0.5)], 0.9) == 20 and steps_to([(10, 0.2)], 0.9) is None
    assert cell_grid(Cellish("ppo_hint", 2, 1_000_000)) == (250_000, 500_000, 1_000_000)
    assert cell_grid(Cellish("ppo_hint", 2, 1000)) == (250, 500, 1000)  # --rl-scale 1000
    assert cell_grid(Cellish("ppo_hint", 1, 200)) == (50, 100, 200)


def test_the_rl_gap_budget_is_four_times_rl_targets_smallest_k2_budget_on_validation():
    from benchmarks.experiments.rl_gap import BUDGET_MULTIPLE
    from benchmarks.experiments.rl_targets import grid

    published = json.loads((ROOT / "results" / "paper" / "summary.json").read_text())
    records = [
        r
        for r in published["cells"]
        if r["cell"]["experiment"] == "rl_targets" and r["cell"]["agent"] == "ppo_hint" and r["cell"]["depth"] == 2
    ]
    if len(records) < 9:
        pytest.skip(f"the committed summary has {len(records)} of rl_targets' 9 PPO K = 2 runs")
    budgets, target = grid("ppo_hint", 2)
    assert smallest_budget(records, budgets, target) == 250_000
    assert PROFILES["paper"].rl_gap_steps == BUDGET_MULTIPLE * smallest_budget(records, budgets, target)


def test_checkpoints_score_along_the_way_without_changing_what_is_learned():
    def trained(checkpoints):
        th.manual_seed(0)
        learner = make_learner("ppo", "SeqReach-panda-K1-Hint-v0", seed=0, n_steps=64, batch_size=64)
        scores = []
        if checkpoints:
            curve = learn_with_checkpoints(
                learner,
                512,
                checkpoints,
                lambda lr: (
                    scores.append(evaluate(lr, "SeqReach-panda-K1-Hint-v0", n_episodes=2, seed=5).success_rate)
                    or len(scores)
                ),
            )
            assert [s for s, _ in curve] == [256, 512] and [v for _, v in curve] == [1, 2]
        else:
            learner.model.learn(512)
        return th.nn.utils.parameters_to_vector(learner.model.policy.parameters()).detach()

    assert th.equal(trained([256, 512]), trained([]))
    with pytest.raises(InvalidArgumentError, match="checkpoints must lie in 1..total_timesteps=512"):
        learn_with_checkpoints(make_learner("ppo", "SeqReach-panda-K1-Hint-v0", seed=0), 512, [0, 600], lambda lr: 0)
