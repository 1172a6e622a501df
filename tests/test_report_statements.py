"""The report's sentences say what the data support, each rule tested on numbers built to sit on either side of it
(issue 52): equivalence only for a CI inside the margin, no catching up at the floor, chance from the labels, and the
section of claims that go the other way listing exactly those."""

import pytest

from benchmarks.experiments import budget, grounding, table1
from benchmarks.experiments.within import PAPER as WITHIN_PAPER
from benchmarks.narrative import DIFFERENT, EQUIVALENT, UNRESOLVED, Finding, differs_section, equivalence
from benchmarks.results import Results


def gap(mean, low, high, n=6):
    return {"mean": mean, "low": low, "high": high, "n_units": n}


@pytest.mark.parametrize(
    "d, reading",
    [
        (gap(0.01, -0.03, 0.04), EQUIVALENT),  # inside ±0.05
        (gap(0.02, 0.01, 0.04), EQUIVALENT),  # a real but small gap, still inside the margin
        (gap(0.031, -0.05, 0.12), UNRESOLVED),  # the tuned GRU's K = 1 gap: includes 0, wider than the margin
        (gap(-0.042, -0.10, 0.03), UNRESOLVED),  # NoHintOffsets within: its mean is inside, its CI is not
        (gap(0.30, 0.24, 0.38), DIFFERENT),
        (gap(0.01, -0.01, 0.02, n=1), UNRESOLVED),  # one unit has no CI to read
    ],
)
def test_equivalence_reads_the_ci_against_the_margin_never_the_mean(d, reading):
    assert equivalence(d, 0.05) == reading


def test_the_offsets_prediction_and_the_oracle_tie_follow_the_ci():
    assert table1.offsets_held(gap(-0.042, -0.10, 0.03)) == "unresolved"
    assert table1.offsets_held(gap(-0.01, -0.04, 0.03)) == "holds"
    assert table1.offsets_held(gap(-0.12, -0.20, -0.06)) == "fails"
    tie = table1.oracle_tie_reading({2: gap(0.0, -0.03, 0.03), 3: gap(0.01, -0.02, 0.04)})
    assert tie.startswith("The oracle tie reproduces")
    assert table1.oracle_tie_reading({2: gap(0.02, -0.06, 0.09)}).startswith("The oracle tie is unresolved")
    assert table1.oracle_tie_reading({2: gap(0.35, 0.3, 0.4)}).startswith("The oracle tie does not reproduce")


def _budget_agg(levels: dict[int, tuple[float, float, dict]]) -> dict:
    """Budget aggregates: per rollout count the deliberative and oracle means and their gap."""
    return {
        f"n{b}": {"deliberative": gap(d, d, d), "oracle": gap(o, o, o), "delib-oracle": g}
        for b, (d, o, g) in levels.items()
    }


def test_no_catching_up_is_read_at_the_floor():
    at_floor = _budget_agg({3: (0.003, 0.001, gap(0.002, -0.001, 0.01)), 100: (0.98, 0.60, gap(0.38, 0.3, 0.49))})
    lines = budget.catch_up_readings(at_floor, [3, 100])
    assert not any(line.startswith("The oracle-flat agent catches up") for line in lines)
    assert any("does not catch up" in line for line in lines)
    assert any("At 3 rollouts both agents sit at the floor" in line for line in lines)
    caught = _budget_agg({3: (0.003, 0.001, gap(0.0, 0.0, 0.0)), 1000: (0.99, 0.99, gap(0.002, 0.0, 0.01))})
    assert budget.catch_up_readings(caught, [3, 1000])[0].startswith("The oracle-flat agent catches up at 1000")


def test_chance_is_computed_from_the_labels():
    assert grounding.chance({"n_frames": 96, "n_near": 48}) == 0.5
    assert grounding.chance({"n_frames": 100, "n_near": 30}) == 0.7
    low, high = grounding.clopper_pearson(76 / 96, 96)
    assert 0.69 < low < 0.71 and 0.86 < high < 0.88  # about [0.70, 0.87], as the issue computed


def _within_agg(delib, oracle, delib_oracle, k4_at_1=None) -> dict:
    agg = {}
    for k in (1, 2, 3, 4):
        agg[f"K{k}"] = {
            "deliberative": gap(delib[k - 1], 0, 1),
            "oracle": gap(oracle[k - 1], 0, 1),
            "reactive": gap(0.0, 0, 0),
            "delib-oracle": delib_oracle[k - 1],
        }
    if k4_at_1 is not None:
        agg["rows"] = {f"deliberative_k4/K{k}": gap(k4_at_1, 0, 1) for k in (1, 4)}
    return agg


def test_the_differs_section_lists_exactly_the_claims_that_go_the_other_way():
    """The paper: the oracle ties and success falls with K. A block that agrees lists nothing; one that reverses
    both lists both, each with its explanation or "Not explained."."""
    tie = gap(0.0, -0.03, 0.03)
    agrees = _within_agg([0.63, 0.60, 0.58, 0.56], [0.62, 0.60, 0.58, 0.56], [tie] * 4)
    assert table1.table1_differs(Results([]), agrees, "within", WITHIN_PAPER) == []
    apart = gap(0.35, 0.30, 0.40)
    reverses = _within_agg([0.69, 0.89, 0.96, 0.98], [0.69, 0.55, 0.60, 0.62], [tie, apart, apart, apart], 1.0)
    lines = table1.table1_differs(Results([]), reverses, "within", WITHIN_PAPER)
    assert len(lines) == 2
    assert lines[0].startswith("The oracle tie") and lines[0].endswith("Not explained.")  # no budget sweep here
    assert lines[1].startswith("Success against depth") and "scores 1.000 at K = 1" in lines[1]
    found = differs_section(
        [("A", Finding("c", "o", "r", differs=tuple(lines)), []), ("B", Finding("c", "o", "r"), [])]
    )
    assert sum(line.startswith("- **A.**") for line in found) == 2 and not any("**B.**" in line for line in found)
    assert "No claim measured here" in " ".join(differs_section([("B", Finding("c", "o", "r"), [])]))
