"""The committed evaluation-only cells, recomputed: the step (one implementation, batch-first) gives their episodes.

A cell whose agent trains nothing (the DLS expert on the bare task and through each interface coding, the analytic
IK controller on the unseen arms, the humanoid's walk-then-reach expert) is exact across hosts (physics and the expert
are), so its committed episodes are an oracle for every change to the step, the pointer, the reward path, the
evaluation loop or the env pool: each must come back episode by episode, length for length. The default run
recomputes the shallowest cell of each kind (experiment, agent, regime); the slow run one cell of every other kind
and depth, in both regimes and at K = 1..4 (and the K = 6 of the depth sweep).
"""

import json
from pathlib import Path

import pytest

from benchmarks.cells import Cell, CellStore
from benchmarks.runner import CellRunner

ROOT = Path(__file__).resolve().parents[1]
SUMMARIES = (ROOT / "results" / "paper" / "summary.json", ROOT / "results" / "paper-workspace" / "summary.json")
EVALUATION_ONLY = ("expert", "analytic", "expert_V1", "expert_V2", "expert_V3", "arm_expert")


def _committed() -> list[dict]:
    records = []
    for path in SUMMARIES:
        for record in json.loads(path.read_text())["cells"]:
            if record["cell"]["agent"] in EVALUATION_ONLY and "episodes" in record and "train" not in record:
                records.append(record)
    return records


def _params() -> list:
    """One committed cell of each kind and depth, the first in the summary: the shallowest of each kind in the default
    run, the rest in the slow run (the walk-then-reach humanoid, 20 s a cell, only there; ``tests/test_mobile.py``
    evaluates it by default)."""
    first = {}
    for record in _committed():
        cell = record["cell"]
        first.setdefault((cell["experiment"], cell["agent"], cell["regime"], cell["depth"]), record)
    shallowest = {}
    for (*kind, _depth), record in sorted(first.items(), key=lambda item: item[0][3]):
        if tuple(kind) != ("composition", "expert", "near_home"):
            shallowest.setdefault(tuple(kind), record["key"])
    return [
        pytest.param(r, id=r["key"], marks=() if r["key"] in shallowest.values() else pytest.mark.slow)
        for r in first.values()
    ]


def test_the_oracle_covers_every_kind_of_evaluation_only_cell():
    records = _committed()
    kinds = {(r["cell"]["experiment"], r["cell"]["agent"], r["cell"]["regime"]) for r in records}
    assert {
        ("within", "expert", "near_home"),
        ("within", "expert", "workspace"),
        ("zeroshot", "analytic", "near_home"),
    } <= kinds
    assert {"expert_V1", "expert_V2", "expert_V3", "arm_expert"} <= {agent for _, agent, _ in kinds}
    assert {r["cell"]["depth"] for r in records} >= {1, 2, 3, 4}
    assert len(records) >= 400
    assert sum(not p.marks for p in _params()) == len(kinds) - 1


@pytest.mark.parametrize("record", _params())
def test_a_committed_evaluation_only_cell_gives_its_episodes_again(record, tmp_path):
    recomputed = CellRunner(CellStore(tmp_path)).run(Cell.from_dict(record["cell"]))
    assert set(record["episodes"]) == {"lengths", "subgoals_reached"}  # what a record keeps of its episodes
    for field in ("subgoals_reached", "lengths"):
        assert recomputed["episodes"][field] == record["episodes"][field], field
    assert recomputed["success"] == record["success"]
