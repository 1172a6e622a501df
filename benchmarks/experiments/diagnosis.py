"""Failure attribution across bodies and simulators (paper §4.8, Table 5).

A three-class classifier (deliberation, grounding, environmental failure) over
the interface's divergence features is trained on one arm's episodes (panda,
MuJoCo) and tested zero-shot on a quadruped's (Go2 ``Goto``, the same plan)
and, as a negative control, on the same arm in another physics engine
(PyBullet), each time recalibrating only the nominal baseline on the new
side's fault-free episodes. Baselines on the same test episodes: trivial
(episode length and success), divergence-only (no pointer-event features), and
a matched classifier trained on the test side's own episodes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from benchmarks.experiments.base import Experiment, make_cell
from benchmarks.narrative import Finding
from benchmarks.results import Results
from policies.diagnosis import DIVERGENCE, FULL, TRIVIAL, Episode, NominalBaseline, feature_matrix, record_episodes
from seqreach_gym.errors import InvalidArgumentError
from seqreach_gym.keys import TaskKey
from seqreach_gym.pybullet_reach import PyBulletReachEnv
from seqreach_gym.registration import make
from wrappers.faults import CLASSES
from wrappers.skill import AgentPointerObservation

if TYPE_CHECKING:
    from policies.diagnosis import Episode

DEPTH = 3


def sizes(n_episodes: int) -> tuple[int, int, int]:
    """``(train per class, test per class, nominal)`` for a profile's episode count: 60 gives the paper's
    100 / 40 (a 120-episode test set) / 60 nominal calibration episodes."""
    return min(100, 2 * n_episodes), max(2, (2 * n_episodes) // 3), min(60, max(3, n_episodes))


AXES = {"arm_to_quadruped": ("panda", "go2"), "sim_to_sim": ("panda", "panda_pybullet")}

PAPER = {
    "arm_to_quadruped": {
        "zero_shot": 0.667,
        "ci": (0.578, 0.745),
        "trivial": 0.242,
        "gap": "+0.425 [0.311, 0.539]",
        "divergence_only": 0.525,
        "matched": 0.808,
        "env_f1": 0.43,
    },
    "sim_to_sim": {
        "zero_shot": 0.700,
        "ci": (0.613, 0.775),
        "trivial": 0.642,
        "gap": "+0.058 [-0.060, 0.177]",
        "divergence_only": 0.600,
        "matched": 0.933,
    },
}


class PyBulletDLSFromView:
    """DLS on PyBullet's own Panda model, fed from the plan view (qpos, target error), like the analytic skill."""

    def __init__(self, env):
        from policies.bodygeneral import dls_step  # lazy: loads torch

        self.env, self._dls_step = env, dls_step

    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        q, error = obs[:7].astype(np.float64), obs[-3:].astype(np.float64)
        return self._dls_step(self.env.jacobian(q), error, q, self.env.home), state


def side(name: str):
    """``(make_env, agent, body type)`` of one side of an axis."""
    from policies.bodygeneral import AnalyticBaseController, AnalyticReachSkill, BodyGeneralAgent  # lazy: loads torch

    if name == "panda":
        key = TaskKey("panda", DEPTH, "AgentPointer")
        return (lambda: make(key)), BodyGeneralAgent(AnalyticReachSkill(), key), "arm"
    if name == "go2":
        key = TaskKey("go2", DEPTH, "AgentPointer", "Goto")
        return (lambda: make(key)), AnalyticBaseController(), "base"
    if name == "panda_pybullet":
        env = AgentPointerObservation(PyBulletReachEnv("panda", DEPTH))
        return (lambda: env), PyBulletDLSFromView(env.unwrapped), "arm"
    raise InvalidArgumentError(f"unknown diagnosis side {name!r}; one of panda, go2, panda_pybullet")


def episodes(runner, name: str, n_per_class: int, n_nominal: int, seed: int, regime: str) -> list[Episode]:
    """Cached episodes of one side (nominal and faulted), by seed."""

    make_env, agent, body = side(name)

    def build():
        recorded = record_episodes(make_env, agent, n_per_class=n_per_class, n_nominal=n_nominal, seed=seed, body=body)
        return {"episodes": [e.to_dict() for e in recorded]}

    data = runner.cached_json(f"diagnosis/{name}-d{DEPTH}-n{n_per_class}-m{n_nominal}-s{seed}", build)
    return [Episode.from_dict(e) for e in data["episodes"]]


def _classifier(seed: int):
    from sklearn.ensemble import RandomForestClassifier  # lazy: loads scikit-learn

    return RandomForestClassifier(n_estimators=300, min_samples_leaf=2, random_state=seed)


def wilson(correct: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    p = correct / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return float(centre - half), float(centre + half)


def paired(a: np.ndarray, b: np.ndarray, seed: int) -> dict:
    """Accuracy gap of two classifiers on the same episodes: bootstrap CI and the exact McNemar p-value."""
    from scipy import stats as scipy_stats  # lazy: loads SciPy

    rng = np.random.default_rng(seed)
    diff = a.astype(float) - b.astype(float)
    boots = diff[rng.integers(0, len(diff), (10_000, len(diff)))].mean(1)
    discordant_a, discordant_b = int(np.sum(a & ~b)), int(np.sum(~a & b))
    n = discordant_a + discordant_b
    p = float(scipy_stats.binomtest(discordant_a, n, 0.5).pvalue) if n else 1.0
    return {
        "gap": float(diff.mean()),
        "low": float(np.quantile(boots, 0.025)),
        "high": float(np.quantile(boots, 0.975)),
        "p": p,
    }


def compute(runner, cell, config) -> dict:
    from sklearn.metrics import f1_score  # lazy: loads scikit-learn

    source, target = AXES[cell.agent]
    n_train, n_test, n_nominal = sizes(cell.n_episodes)
    train = episodes(runner, source, n_train, n_nominal, cell.seed, cell.regime)
    test = episodes(runner, target, n_test, n_nominal, cell.seed + 1, cell.regime)
    matched_train = episodes(runner, target, n_train, n_nominal, cell.seed + 2, cell.regime)
    base_src, base_tgt = NominalBaseline.fit(train), NominalBaseline.fit(test)
    fit_set = [e for e in train if e.label != "nominal"]
    test_set = [e for e in test if e.label != "nominal"]
    matched_set = [e for e in matched_train if e.label != "nominal"]
    y_train, y_test = [e.label for e in fit_set], np.array([e.label for e in test_set])
    results = {}
    for name, names, train_on, train_base in (
        ("zero_shot", FULL, fit_set, base_src),
        ("divergence_only", DIVERGENCE, fit_set, base_src),
        ("trivial", TRIVIAL, fit_set, base_src),
        ("matched", FULL, matched_set, NominalBaseline.fit(matched_train)),
    ):
        model = _classifier(cell.seed).fit(feature_matrix(train_on, train_base, names), [e.label for e in train_on])
        predicted = model.predict(
            feature_matrix(test_set, base_tgt, names)
        )  # the target body's own recalibrated baseline
        correct = predicted == y_test
        results[name] = {
            "accuracy": float(correct.mean()),
            "ci": wilson(int(correct.sum()), len(correct)),
            "f1": dict(
                zip(CLASSES, map(float, f1_score(y_test, predicted, labels=list(CLASSES), average=None)), strict=True)
            ),
            "correct": correct.tolist(),
        }
    zero = np.array(results["zero_shot"]["correct"])
    for name in ("trivial", "divergence_only", "matched"):
        results[name]["vs_zero_shot"] = paired(zero, np.array(results[name]["correct"]), cell.seed)
    return {
        "success": results["zero_shot"]["accuracy"],
        "n_test": len(test_set),
        "diagnosis": results,
        "train_episodes": len(fit_set),
        "source": source,
        "target": target,
        "y_train_counts": {c: y_train.count(c) for c in CLASSES},
    }


def cells(profile):
    for axis in AXES:
        yield make_cell(
            profile, "diagnosis", axis, AXES[axis][1], DEPTH, profile.seeds[0], sizes(profile.n_episodes)[1]
        )


def table(results: Results) -> tuple[str, dict]:

    lines = [
        "| transfer axis | zero-shot | 95% CI (Wilson) | paper | trivial | Δ vs trivial [95% CI], exact p | "
        "paper | divergence-only "
        "| Δ, p | paper | matched | paper |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    aggregates, f1_lines = {}, []
    for r in results.records:
        if r["cell"]["experiment"] != "diagnosis":
            continue
        axis, d = r["cell"]["agent"], r["diagnosis"]
        ref = PAPER[axis]
        zs, tv, dv, mt = d["zero_shot"], d["trivial"], d["divergence_only"], d["matched"]
        vt, vd = tv["vs_zero_shot"], dv["vs_zero_shot"]
        lines.append(
            f"| {r['source']} → {r['target']} | {zs['accuracy']:.3f} | [{zs['ci'][0]:.3f}, {zs['ci'][1]:.3f}] | "
            f"{ref['zero_shot']} [{ref['ci'][0]}, {ref['ci'][1]}] | {tv['accuracy']:.3f} | "
            f"{vt['gap']:+.3f} [{vt['low']:+.3f}, {vt['high']:+.3f}], p = {vt['p']:.3g} | {ref['trivial']} "
            f"({ref['gap']}) | "
            f"{dv['accuracy']:.3f} | {vd['gap']:+.3f}, p = {vd['p']:.3g} | {ref['divergence_only']} | "
            f"{mt['accuracy']:.3f} | {ref['matched']} |"
        )
        f1_lines.append(
            f"| {r['source']} → {r['target']} | " + " | ".join(f"{zs['f1'][c]:.2f}" for c in CLASSES) + " |"
        )
        aggregates[axis] = {k: {kk: vv for kk, vv in v.items() if kk != "correct"} for k, v in d.items()}
    if f1_lines:
        lines += [
            "",
            "Per-class F1 of the zero-shot classifier (paper: environmental worst on the quadruped, 0.43):",
            "",
            "| axis | " + " | ".join(CLASSES) + " |",
            "|---" * (len(CLASSES) + 1) + "|",
            *f1_lines,
        ]
    n = next((r for r in results.records if r["cell"]["experiment"] == "diagnosis"), None)
    if n is not None:
        n_train, n_test, n_nominal = sizes(n["cell"]["n_episodes"])
        lines += [
            "",
            f"Training: {n_train} episodes per class on the source side; test: {n_test} per class ({3 * n_test} "
            f"episodes) on the target side; {n_nominal} nominal episodes calibrate each side's baseline; "
            f"depth {DEPTH}; "
            "random forests (300 trees). The sim-to-sim axis is a negative control, not a claim.",
        ]
    return "\n".join(lines), aggregates


def findings(agg: dict) -> Finding | None:
    """The failure-attribution section of ``REPORT.md``."""
    if "arm_to_quadruped" not in agg:
        return None
    a, ref = agg["arm_to_quadruped"], PAPER["arm_to_quadruped"]
    vt = a["trivial"]["vs_zero_shot"]
    claim = (
        f"A failure classifier trained on an arm's symbolic traces attributes failures on a quadruped zero-shot: "
        f"accuracy {ref['zero_shot']} [{ref['ci'][0]}, {ref['ci'][1]}] against a trivial {ref['trivial']} "
        f"(gap {ref['gap']}), divergence-only {ref['divergence_only']}, matched {ref['matched']}; environmental "
        f"faults transfer worst (F1 {ref['env_f1']})."
    )
    ours = (
        f"Zero-shot {a['zero_shot']['accuracy']:.3f} [{a['zero_shot']['ci'][0]:.3f}, {a['zero_shot']['ci'][1]:.3f}], "
        f"trivial {a['trivial']['accuracy']:.3f} (gap {vt['gap']:+.3f} [{vt['low']:+.3f}, {vt['high']:+.3f}]), "
        f"divergence-only {a['divergence_only']['accuracy']:.3f}, matched {a['matched']['accuracy']:.3f}; per-class "
        "F1 " + ", ".join(f"{c} {f:.2f}" for c, f in a["zero_shot"]["f1"].items()) + "."
    )
    worst = min(a["zero_shot"]["f1"], key=a["zero_shot"]["f1"].get)
    clear = vt["low"] > 0
    readings = [
        (
            "Attribution transfers: the zero-shot classifier beats the trivial one (the CI excludes 0)"
            if clear
            else "Attribution is not shown to transfer: the gap to the trivial classifier's CI includes 0"
        )
        + f"; {worst} faults transfer worst."
    ]
    if "sim_to_sim" in agg:
        s, sref = agg["sim_to_sim"], PAPER["sim_to_sim"]
        st = s["trivial"]["vs_zero_shot"]
        spans = st["low"] <= 0 <= st["high"]
        readings.append(
            f"The MuJoCo → PyBullet negative control scores {s['zero_shot']['accuracy']:.3f} against trivial "
            f"{s['trivial']['accuracy']:.3f}, a difference of {st['gap']:+.3f} [{st['low']:+.3f}, {st['high']:+.3f}] "
            f"that {'spans zero, as in the paper' if spans else 'excludes zero, unlike the paper'} ({sref['gap']})."
        )
    return Finding(claim, ours, " ".join(readings))


DIAGNOSIS = Experiment(
    name="diagnosis",
    title="Failure attribution across bodies (§4.8, Table 5)",
    builders={axis: None for axis in AXES},
    cells=cells,
    table=table,
    paper=PAPER,
    run_order=2,
    compute=compute,
    findings=lambda results, agg: findings(agg),
    budget_unit="test episodes per fault class",
)
