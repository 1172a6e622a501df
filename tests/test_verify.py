"""``run.py --verify``: committed cells recomputed from nothing come out identical, on either gymnasium stack.

``tests/data/tiny-run/summary.json`` is a tiny committed run: BC agents that reach some subgoals and miss others
(so a change of weights shows in the episodes), GRUs, and evaluation-only cells (the analytic skill and the expert on
the unseen arms). It was computed on the README's stack (gymnasium 0.29) under the pinned math path, with

    python benchmarks/run.py --experiments within,recurrent,zeroshot --arms panda --depths 1,2 --seeds 0 \\
        --episodes 6 --demos 40 --epochs 20 --min-steps 0 --tune-grid 16:0.001:2:3 --out /tmp/tiny-run

(its summary.json copied here). CI runs these tests on both stacks, so each stack gives the same episodes as the other
(issue 53), and any host gives the committed ones (issue 54). Regenerate it only when a change moves its numbers, and
say so in the commit.
"""

import hashlib
import json
import shutil

import pytest
from runs import ROOT, run_benchmark

from benchmarks.verify import compare_records, episode_differences

TINY = ROOT / "tests" / "data" / "tiny-run"
# trained (a plan and its skill, a flat agent, a GRU) and evaluation-only (the analytic skill, the expert)
SAMPLE = (
    "within-deliberative-panda-K2",
    "within-oracle-panda-K1",
    "recurrent-gru_matched-panda-K1",
    "zeroshot-analytic-ur5e-K2",
    "zeroshot-expert-xarm7-K2",
)


def _records() -> dict[str, dict]:
    return {r["key"]: r for r in json.loads((TINY / "summary.json").read_text())["cells"]}


def _key(prefix: str) -> str:
    (key,) = [k for k in _records() if k.startswith(prefix + "-")]
    return key


def _verify(out, *keys: str, timeout: int = 600):
    return run_benchmark(out, "--verify", *keys, "--workers", "2", timeout=timeout)


def test_the_tiny_run_mixes_outcomes_and_evaluation_only_cells():
    """What makes the identical-cells check bite: trained cells that neither always fail nor always succeed."""
    records = _records()
    trained = [r for r in records.values() if r["cell"]["agent"] in ("deliberative", "oracle", "reactive")]
    assert any(0 < r["success"] < 1 for r in trained)
    assert {r["cell"]["agent"] for r in records.values()} >= {"analytic", "expert", "gru_matched", "deliberative"}


def test_committed_cells_recompute_identically_and_nothing_is_written():
    before = hashlib.sha256((TINY / "summary.json").read_bytes()).hexdigest()
    keys = [_key(p) for p in SAMPLE]
    result = _verify(TINY, *keys)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    for key in keys:
        assert f"{key}: identical" in result.stdout
    assert f"{len(keys)} of {len(keys)} identical" in result.stdout
    assert sorted(p.name for p in TINY.iterdir()) == ["summary.json"]
    assert hashlib.sha256((TINY / "summary.json").read_bytes()).hexdigest() == before


def test_an_altered_record_is_reported_with_its_episodes_and_not_overwritten(tmp_path):
    summary = json.loads((TINY / "summary.json").read_text())
    key = _key("zeroshot-analytic-ur5e-K2")
    (record,) = [r for r in summary["cells"] if r["key"] == key]
    record["episodes"]["subgoals_reached"][1] = 0
    record["success"] = 0.5
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    altered = (tmp_path / "summary.json").read_bytes()
    result = _verify(tmp_path, key, _key("zeroshot-expert-xarm7-K2"))
    assert result.returncode == 1, result.stderr[-3000:]
    assert f"{key}: DIFFERENT" in result.stdout
    assert "success: 0.5 -> 1.0" in result.stdout
    assert "1 of 6 episodes differ: #1 (lengths" in result.stdout and "subgoals_reached 0 -> 2" in result.stdout
    assert "1 of 2 identical" in result.stdout
    assert (tmp_path / "summary.json").read_bytes() == altered
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_verify_refuses_an_unknown_key_and_other_modes(tmp_path):
    shutil.copy(TINY / "summary.json", tmp_path / "summary.json")
    result = _verify(tmp_path, "within-nobody-K9")
    assert result.returncode == 2 and "'within-nobody-K9' is not a cell of" in result.stderr
    result = run_benchmark(tmp_path, "--verify", _key("zeroshot-expert-xarm7-K2"), "--report-only")
    assert result.returncode == 2 and "not with --report-only" in result.stderr


def test_compare_records_names_fields_and_episodes_and_ignores_timing():
    stored = {
        "key": "k",
        "success": 0.5,
        "seconds": 3.0,
        "provenance": {"commit": "a"},
        "train": {"n_gradient_steps": 10},
        "episodes": {"lengths": [90, 20, 30], "subgoals_reached": [0, 1, 1]},
    }
    same = {**stored, "seconds": 9.0, "provenance": {"commit": "b"}, "cpu_seconds": 1.0, "twin": "within-..."}
    assert compare_records(stored, same) == []
    moved = {
        **stored,
        "train": {"n_gradient_steps": 11},
        "episodes": {"lengths": [90, 25, 30], "subgoals_reached": [0, 1, 1]},
    }
    assert compare_records(stored, moved) == [
        "train.n_gradient_steps: 10 -> 11",
        "1 of 3 episodes differ: #1 (lengths 20 -> 25, subgoals_reached 1 -> 1)",
    ]
    assert episode_differences({"lengths": [1, 2]}, {"lengths": [1]}) == [1]
    assert compare_records({"success": 1}, {"success": 1.0}) == ["success: 1 -> 1.0"]


@pytest.mark.slow
def test_every_cell_of_the_tiny_run_recomputes_identically(tmp_path):
    keys = sorted(_records())
    result = _verify(TINY, *keys, timeout=1200)
    assert result.returncode == 0, "\n".join(line for line in result.stdout.splitlines() if "identical" not in line)
    assert f"{len(keys)} of {len(keys)} identical" in result.stdout
