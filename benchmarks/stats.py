"""Statistics over independent units (arms): bootstrap CIs, paired differences, the exact
sign-flip test, rliable aggregates, and the acceptance gate.

Every resampling takes an explicit seed, so the same inputs give the same CIs.
"""

from __future__ import annotations

import contextlib
import itertools
import warnings
from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np

from seqreach_gym.errors import InvalidArgumentError

N_BOOTSTRAP = 10_000
CONFIDENCE = 0.95
# A bootstrap over one or two arms has no spread to speak of (over one, every resample is that arm, so
# any positive gap "excludes zero"): the gate judges a claim only on at least this many independent arms.
MIN_GATE_UNITS = 3
# Our pre-registration, fixed before any run (the paper gives no margin): the cross row's depth-1 gap (deliberative
# minus reactive) within this is "no gap", so the control holds. The NoHintOffsets readings and the math-noise
# analysis measure against the same margin.
CONTROL_MARGIN = 0.05


@dataclass(frozen=True)
class Estimate:
    """A mean over units with its percentile-bootstrap CI."""

    mean: float
    low: float
    high: float
    n_units: int

    def excludes_zero(self) -> bool:
        return self.low > 0 or self.high < 0

    def to_dict(self) -> dict:
        return asdict(self)


def bootstrap_mean_ci(
    values, *, seed: int = 0, n_resamples: int = N_BOOTSTRAP, confidence: float = CONFIDENCE
) -> Estimate:
    """Mean of ``values`` (one per unit) with a percentile-bootstrap CI, units resampled with replacement."""
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1 or len(values) == 0:
        raise InvalidArgumentError(f"need a non-empty 1-D array of per-unit values, got shape {values.shape}")
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, len(values), size=(n_resamples, len(values)))].mean(axis=1)
    alpha = (1 - confidence) / 2
    low, high = np.quantile(means, [alpha, 1 - alpha])
    return Estimate(float(values.mean()), float(low), float(high), len(values))


def paired_difference(a, b, *, seed: int = 0, n_resamples: int = N_BOOTSTRAP) -> Estimate:
    """Mean of ``a - b`` over paired units, with its bootstrap CI (units resampled jointly)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        raise InvalidArgumentError(f"paired values need equal shapes, got {a.shape} and {b.shape}")
    return bootstrap_mean_ci(a - b, seed=seed, n_resamples=n_resamples)


def sign_flip_test(differences) -> float:
    """Exact two-sided p of the sign-flip (paired permutation) test on the mean difference.

    All ``2^n`` sign patterns are enumerated; ``p`` is the fraction whose
    absolute mean is at least the observed one (a small tolerance keeps ties).
    """
    d = np.asarray(differences, dtype=np.float64)
    if d.ndim != 1 or not 0 < len(d) <= 20:
        raise InvalidArgumentError(f"need 1..20 paired differences for exact enumeration, got shape {d.shape}")
    signs = np.array(list(itertools.product((1.0, -1.0), repeat=len(d))))
    stats = np.abs(signs @ d) / len(d)
    observed = abs(d.mean())
    return float(np.mean(stats >= observed - 1e-12))


@contextlib.contextmanager
def _seeded_rliable(seed: int):
    """rliable resamples from NumPy's global RandomState (and hands arch a deprecated
    ``random_state``): seed the global state for the call and put it back afterwards."""
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
            yield
    finally:
        np.random.set_state(saved)


def iqm(scores: np.ndarray) -> float:
    """rliable's ``metrics.aggregate_iqm`` (``scipy.stats.trim_mean(scores, 0.25, axis=None)``), computed
    the way SciPy does but without its per-call dispatch, which dominated each of the thousands of
    bootstrap replicates; the result is bit-for-bit SciPy's (tested)."""
    a = np.asarray(scores).ravel()
    low = int(0.25 * a.size)
    high = a.size - low
    return np.mean(np.partition(a, (low, high - 1))[low:high].astype(np.float64, copy=False))


def score_distribution(scores: np.ndarray, taus) -> np.ndarray:
    """rliable's ``score_distributions`` (the fraction of all scores above each tau), one comparison for every tau
    at once instead of ``np.vectorize``'s Python call per tau; the fraction of 0/1 values is an exact count over
    the same size, so the result is bit-for-bit rliable's (tested)."""
    flat = np.asarray(scores).reshape(-1, 1)
    return np.mean(flat > np.asarray(taus, dtype=np.float64).reshape(1, -1), axis=0)


def improvement_probability(scores_x: np.ndarray, scores_y: np.ndarray) -> float:
    """rliable's ``metrics.probability_of_improvement``: P(X_m > Y_m) averaged over tasks m.

    Per task, rliable takes the Mann-Whitney U statistic of x over y (from SciPy) over
    ``n_x * n_y``, or 0.5 when the columns are equal. U counts the pairs with x > y
    plus half the ties; counted here directly, it is the same half-integer, so the
    result is bit-for-bit rliable's (tested) at a fraction of SciPy's per-call cost.
    """
    probabilities = []
    for task in range(scores_x.shape[1]):
        x, y = scores_x[:, task], scores_y[:, task]
        if np.array_equal(x, y):
            probabilities.append(0.5)
            continue
        greater = np.count_nonzero(x[:, None] > y[None, :])
        ties = np.count_nonzero(x[:, None] == y[None, :])
        probabilities.append((greater + 0.5 * ties) / (x.size * y.size))
    return np.mean(probabilities)


def rliable_aggregates(scores: Mapping[str, np.ndarray], *, seed: int = 0, reps: int = 2000) -> dict:
    """rliable's IQM (stratified bootstrap CI) per agent; ``scores[agent]`` is (n_runs, n_tasks)."""
    from rliable import library as rly  # lazy: loads matplotlib

    with _seeded_rliable(seed):
        point, intervals = rly.get_interval_estimates(
            {k: np.asarray(v, dtype=np.float64) for k, v in scores.items()},
            lambda x: np.array([iqm(x)]),
            reps=reps,
            random_state=np.random.RandomState(seed),
        )
    return {
        k: {"iqm": float(point[k][0]), "low": float(intervals[k][0, 0]), "high": float(intervals[k][1, 0])}
        for k in point
    }


def probability_of_improvement(x: np.ndarray, y: np.ndarray, *, seed: int = 0, reps: int = 2000) -> dict:
    """rliable's P(X > Y) with a stratified-bootstrap CI; arrays are (n_runs, n_tasks)."""
    from rliable import library as rly  # lazy: loads matplotlib

    pair = {"x,y": (np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))}
    with _seeded_rliable(seed):
        point, intervals = rly.get_interval_estimates(
            pair, improvement_probability, reps=reps, random_state=np.random.RandomState(seed)
        )
    low, high = np.ravel(intervals["x,y"])[:2]
    return {"probability": float(np.ravel(point["x,y"])[0]), "low": float(low), "high": float(high)}


@dataclass(frozen=True)
class GateRow:
    """One claim put through the acceptance gate.

    The claim passes only if it beats its strongest baseline with a paired
    bootstrap CI excluding zero on at least :data:`MIN_GATE_UNITS` independent
    units, and its pre-registered control holds.
    """

    claim: str
    claim_mean: float
    baseline: str
    baseline_mean: float
    gap: Estimate
    p_sign_flip: float
    control: str
    control_value: float | None
    control_holds: bool
    control_ci: Estimate | None = None

    @property
    def enough_units(self) -> bool:
        return self.gap.n_units >= MIN_GATE_UNITS

    @property
    def passed(self) -> bool:
        return self.enough_units and self.gap.low > 0 and self.control_holds

    @property
    def verdict(self) -> str:
        if not self.enough_units:
            return (
                f"FAIL ({self.gap.n_units} arm{'s' if self.gap.n_units != 1 else ''}; the gate needs {MIN_GATE_UNITS})"
            )
        return "PASS" if self.passed else "FAIL"

    @property
    def reason(self) -> str:
        """Why the verdict is what it is, in one sentence read off the row (the gate's reading)."""
        if not self.enough_units:
            return (
                f"a slice of {self.gap.n_units} arm{'s' if self.gap.n_units != 1 else ''} cannot certify a claim: "
                f"the gate needs {MIN_GATE_UNITS} independent arms"
            )
        clear = self.gap.low > 0
        if self.passed:
            return "the gap's CI excludes 0 and the pre-registered control holds"
        if clear:
            return (
                "the claim's own gap is clear (its CI excludes 0), and the verdict is the pre-registered "
                "control's, which does not hold: a measured result, not a fault"
            )
        if self.control_holds:
            return "the gap's CI includes 0 (the control holds)"
        return "the gap's CI includes 0, and the pre-registered control does not hold"

    def to_dict(self) -> dict:
        return {
            **asdict(self),
            "gap": self.gap.to_dict(),
            "control_ci": self.control_ci and self.control_ci.to_dict(),
            "passed": self.passed,
            "verdict": self.verdict,
        }


def acceptance_gate(
    claim: str,
    claim_values,
    baselines: Mapping[str, np.ndarray],
    *,
    control: str,
    control_value: float | None,
    control_holds: bool,
    control_ci: Estimate | None = None,
    seed: int = 0,
) -> GateRow:
    """Gate ``claim`` (per-unit values) against the strongest of ``baselines`` (same units).

    ``control_ci`` is the control's own bootstrap CI where it is a paired gap, shown beside its
    value so a reader sees how much noise the control can tell apart; the verdict does not read it.
    """
    if not baselines:
        raise InvalidArgumentError("the gate needs at least one baseline")
    claim_values = np.asarray(claim_values, dtype=np.float64)
    strongest = max(baselines, key=lambda k: float(np.mean(baselines[k])))
    base = np.asarray(baselines[strongest], dtype=np.float64)
    gap = paired_difference(claim_values, base, seed=seed)
    return GateRow(
        claim=claim,
        claim_mean=float(claim_values.mean()),
        baseline=strongest,
        baseline_mean=float(base.mean()),
        gap=gap,
        p_sign_flip=sign_flip_test(claim_values - base),
        control=control,
        control_value=control_value,
        control_holds=bool(control_holds),
        control_ci=control_ci,
    )
