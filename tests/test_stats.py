import numpy as np
import pytest
from scipy import stats as scipy_stats

from benchmarks.stats import (
    acceptance_gate,
    bootstrap_mean_ci,
    improvement_probability,
    iqm,
    paired_difference,
    probability_of_improvement,
    rliable_aggregates,
    score_distribution,
    sign_flip_test,
)


def test_all_six_positive_gives_exact_p_2_over_64():
    assert sign_flip_test([0.5, 0.2, 0.3, 0.1, 0.7, 0.4]) == pytest.approx(2 / 64) == 0.03125


def test_sign_flip_agrees_with_scipy_permutation_test():
    rng = np.random.default_rng(1)
    for _ in range(5):
        d = rng.normal(0.1, 0.3, size=7)
        ref = scipy_stats.permutation_test(
            (d,), np.mean, permutation_type="samples", alternative="two-sided", n_resamples=np.inf
        )
        assert sign_flip_test(d) == pytest.approx(ref.pvalue)


def test_bootstrap_agrees_with_scipy_percentile_bootstrap():
    rng = np.random.default_rng(2)
    x = rng.uniform(size=12)
    ours = bootstrap_mean_ci(x, seed=0, n_resamples=20_000)
    ref = scipy_stats.bootstrap((x,), np.mean, method="percentile", n_resamples=20_000, random_state=0)
    assert ours.mean == pytest.approx(x.mean())
    assert ours.low == pytest.approx(ref.confidence_interval.low, abs=0.01)
    assert ours.high == pytest.approx(ref.confidence_interval.high, abs=0.01)


def test_fixed_seed_gives_identical_cis():
    x = np.random.default_rng(3).uniform(size=6)
    assert bootstrap_mean_ci(x, seed=5) == bootstrap_mean_ci(x, seed=5)
    assert bootstrap_mean_ci(x, seed=5) != bootstrap_mean_ci(x, seed=6)
    a, b = x, x[::-1]
    assert paired_difference(a, b, seed=1) == paired_difference(a, b, seed=1)


def test_gate_passes_and_fails_on_constructed_cases():
    claim = np.array([0.6, 0.7, 0.5, 0.8, 0.6, 0.7])
    weak = np.array([0.0, 0.1, 0.0, 0.05, 0.0, 0.02])
    strong = claim - np.array([0.01, -0.02, 0.03, -0.01, 0.0, 0.01])
    row = acceptance_gate("d", claim, {"reactive": weak}, control="depth-1 gap", control_value=0.0, control_holds=True)
    assert row.passed and row.baseline == "reactive" and row.p_sign_flip == pytest.approx(2 / 64)
    # the strongest baseline is the one the claim must beat
    row = acceptance_gate(
        "d", claim, {"reactive": weak, "oracle": strong}, control="c", control_value=0.0, control_holds=True
    )
    assert row.baseline == "oracle" and not row.passed
    # a failed control fails the claim however large its gap, and the row says the control decided it
    row = acceptance_gate("d", claim, {"reactive": weak}, control="c", control_value=0.3, control_holds=False)
    assert row.gap.low > 0 and not row.passed
    assert "pre-registered control's, which does not hold" in row.reason


def test_each_gate_verdict_gives_its_reason():
    claim, weak = np.array([0.6, 0.7, 0.5, 0.8]), np.array([0.0, 0.1, 0.0, 0.05])
    noisy = np.array([0.7, 0.5, 0.6, 0.75])

    def gate(values, holds, n=4):
        return acceptance_gate("d", claim[:n], {"b": values[:n]}, control="c", control_value=0.0, control_holds=holds)

    assert gate(weak, True).reason.startswith("the gap's CI excludes 0")
    assert gate(noisy, True).reason == "the gap's CI includes 0 (the control holds)"
    assert "does not hold" in gate(noisy, False).reason and "includes 0" in gate(noisy, False).reason
    assert gate(weak, True, n=1).reason.startswith("a slice of 1 arm cannot certify")


def test_gate_does_not_judge_a_claim_on_too_few_arms():
    """Over one arm every bootstrap resample is that arm: a positive gap would 'exclude zero' by construction."""
    for n in (1, 2):
        row = acceptance_gate(
            "d", [0.9] * n, {"reactive": [0.0] * n}, control="c", control_value=0.0, control_holds=True
        )
        assert row.gap.low > 0 and not row.passed and row.verdict.startswith(f"FAIL ({n} arm")
    row = acceptance_gate(
        "d", [0.9, 0.8, 0.95], {"reactive": [0.0, 0.1, 0.0]}, control="c", control_value=0.0, control_holds=True
    )
    assert row.passed and row.verdict == "PASS"


def test_rliable_aggregates_are_seeded():
    rng = np.random.default_rng(0)
    scores = {"a": rng.uniform(size=(6, 4)), "b": rng.uniform(size=(6, 4)) * 0.5}
    first = rliable_aggregates(scores, seed=0, reps=200)
    assert first == rliable_aggregates(scores, seed=0, reps=200)
    assert first["a"]["low"] <= first["a"]["iqm"] <= first["a"]["high"]
    poi = probability_of_improvement(scores["a"], scores["b"], seed=0, reps=200)
    assert 0.5 < poi["probability"] <= 1.0


@pytest.mark.filterwarnings("ignore:random_state is deprecated:FutureWarning")
def test_fast_rliable_statistics_are_rliables_bit_for_bit():
    """The per-replicate IQM and P(X > Y) equal rliable's SciPy-backed metrics exactly, ties included."""
    from rliable import library as rly
    from rliable import metrics

    rng = np.random.default_rng(3)
    taus = np.linspace(0.0, 1.0, 41)  # the figure's grid, for the performance profiles
    for shape_x, shape_y in [((6, 4), (6, 4)), ((5, 3), (7, 3)), ((1, 1), (1, 1)), ((9, 2), (4, 2))]:
        x = rng.integers(0, 21, size=shape_x) / 20  # success rates of 20 episodes: many ties
        y = rng.integers(0, 21, size=shape_y) / 20
        assert iqm(x) == metrics.aggregate_iqm(x)
        assert improvement_probability(x, y) == metrics.probability_of_improvement(x, y)
        assert improvement_probability(x, x) == metrics.probability_of_improvement(x, x) == 0.5
        assert np.array_equal(score_distribution(x, taus), rly.score_distributions(x, taus))
    scores = {"a": rng.integers(0, 21, size=(6, 4)) / 20, "b": rng.uniform(size=(6, 4))}
    ours = rliable_aggregates(scores, seed=1, reps=300)
    np.random.seed(1)
    point, intervals = rly.get_interval_estimates(
        scores, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=300, random_state=np.random.RandomState(1)
    )
    assert ours == {
        k: {"iqm": float(point[k][0]), "low": float(intervals[k][0, 0]), "high": float(intervals[k][1, 0])}
        for k in scores
    }
    np.random.seed(2)  # the figure's performance profiles, CIs included
    reference = rly.create_performance_profile(scores, taus, reps=200)
    np.random.seed(2)
    fast = rly.create_performance_profile(scores, taus, custom_profile_func=score_distribution, reps=200)
    for mine, theirs in zip(fast, reference, strict=True):
        assert mine.keys() == theirs.keys() and all(np.array_equal(mine[k], theirs[k]) for k in scores)


def test_gate_row_shows_the_controls_own_ci_without_judging_by_it():
    from benchmarks.report import gate_markdown

    gap = np.array([0.1, -0.2, 0.15, -0.1])
    row = acceptance_gate(
        "d",
        [0.9] * 4,
        {"reactive": [0.0] * 4},
        control="depth-1 gap",
        control_value=float(gap.mean()),
        control_holds=True,
        control_ci=paired_difference(gap, np.zeros(4)),
    )
    assert row.passed and row.control_ci.low < -0.05 < 0.05 < row.control_ci.high  # wide, yet the value holds
    assert row.to_dict()["control_ci"]["mean"] == pytest.approx(gap.mean())
    line = next(x for x in gate_markdown([row]).splitlines() if x.startswith("| d |"))
    assert f"| {row.control_ci.mean:+.3f} [{row.control_ci.low:+.2f}, {row.control_ci.high:+.2f}] |" in line
    bare = acceptance_gate("d", [0.9] * 3, {"reactive": [0.0] * 3}, control="c", control_value=0.01, control_holds=True)
    assert bare.to_dict()["control_ci"] is None and "| +0.010 |" in gate_markdown([bare])
