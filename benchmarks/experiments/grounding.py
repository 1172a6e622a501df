"""Grounding the near-target predicate from pixels (paper §4.8, Table 6).

96 staged frames (balanced near and far; three quarters clear of the threshold
by 3 cm; frame design 2, see :mod:`policies.grounding`), regenerated from a seed
and checked against their hashes; pixel probes on 16x16 and 64x64 frames
(logistic regression, random forest; 5-fold cross-validation with folds fixed
by seed); an untrained colour heuristic; and
vision-language models when ``--vlm-endpoint`` names an OpenAI-compatible
server (no model can be downloaded here, so otherwise those rows say "not measured").
"""

from __future__ import annotations

import numpy as np

from benchmarks.experiments.base import Experiment, make_cell
from benchmarks.narrative import Finding, compare
from benchmarks.results import Results
from policies.grounding import (
    ARM_ALPHA,
    FRAME_DESIGN,
    FRAMING_DISTANCE,
    N_FRAMES,
    PROBE_SIZES,
    VLMGrounder,
    colour_heuristic,
    downsample,
    frame_hash,
    png_bytes,
    probe_scores,
    render_frame,
    scores,
    stage_frames,
)

# Frame design 1's record (the target alone, the arm's default view), which design 2 replaced: its one cell,
# grounding-frames-panda-K1-s0-n96-887b22253e55d520, in results/paper/summary.json at commit 75449422155c
# (`git show 75449422155c:results/paper/summary.json`), on the same 96-frame protocol (48 near).
DESIGN_1 = {"random_forest": 35 / 96, "logistic_regression": 39 / 96, "colour_heuristic": 40 / 96}
DESIGN_1_SOURCE = "results/paper/summary.json at commit 75449422155c"


def chance(record: dict) -> float:
    """The accuracy of always answering the frames' more common label: chance, from the labels themselves."""
    near = record["n_near"]
    return max(near, record["n_frames"] - near) / record["n_frames"]


def clopper_pearson(accuracy: float, n: int) -> tuple[float, float]:
    """The exact (Clopper-Pearson) 95% CI of an accuracy over ``n`` frames."""
    from scipy.stats import binomtest  # lazy: scipy loads in a fraction of a second, only for the report

    ci = binomtest(round(accuracy * n), n).proportion_ci(confidence_level=0.95, method="exact")
    return float(ci.low), float(ci.high)


PAPER = {
    "Qwen3.6-27B, one view": (0.854, 0.851, 0.944),
    "Qwen3.6-27B, two views": (0.823, 0.809, 0.875),
    "Gemma-4-E4B, one view": (0.740, 0.762, 0.792),
    "Gemma-4-E4B, two views": (0.635, 0.667, 0.667),
    "random_forest": (0.792, None, None),
    "logistic_regression": (0.657, None, None),
    "colour_heuristic": (0.500, 0.667, None),
}


def n_frames(n_episodes: int) -> int:
    """The paper's 96 frames at the paper profile's 60 episodes; 16 for small runs (rendering on CPU is slow)."""
    return N_FRAMES if n_episodes >= 60 else 16


def frames(runner, seed: int, n: int = N_FRAMES):
    """The staged frames, their two views' hashes, probe inputs and heuristic answers (cached)."""
    staged = stage_frames(seed, n)

    def build():
        out = []
        for frame in staged:
            views = [render_frame(frame, camera) for camera in (0, 1)]
            out.append(
                {
                    "hashes": [frame_hash(v) for v in views],
                    **{f"probe{size}": downsample(views[0], size).tolist() for size in PROBE_SIZES},
                    "heuristic": colour_heuristic(views[0]),
                }
            )
        return {"frames": out, "staged": [f.to_dict() for f in staged]}

    return staged, runner.cached_json(f"grounding/frames-v{FRAME_DESIGN}-s{seed}-n{n}", build)


def compute(runner, cell, config) -> dict:
    staged, rendered = frames(runner, cell.seed, cell.budget)
    truth = [f.near for f in staged]
    clear = [f.clear for f in staged]
    rows = {}
    for size in PROBE_SIZES:
        x = np.array([f[f"probe{size}"] for f in rendered["frames"]])
        for name, p in probe_scores(x, np.array(truth), seed=cell.seed).items():
            rows[name if size == PROBE_SIZES[0] else f"{name}_{size}"] = scores(p["predictions"], truth, clear)
    rows["colour_heuristic"] = scores([f["heuristic"] for f in rendered["frames"]], truth, clear)
    vlm = dict(cell.tuning)
    if vlm.get("vlm_endpoint"):
        grounder = VLMGrounder(vlm["vlm_endpoint"], vlm.get("vlm_model", "default"))
        views = [[png_bytes(render_frame(f, camera)) for camera in (0, 1)] for f in staged]
        for two in (False, True):
            rows[f"{grounder.model}, {'two views' if two else 'one view'}"] = scores(
                grounder.judge(views, two), truth, clear
            )
    return {
        "success": rows["random_forest"]["accuracy"],
        "n_frames": len(staged),
        "grounding": rows,
        "frame_hashes": [f["hashes"] for f in rendered["frames"]],
        "n_clear": int(sum(clear)),
        "n_near": int(sum(truth)),
    }


def cells(profile):
    vlm = (("vlm_endpoint", profile.vlm_endpoint), ("vlm_model", profile.vlm_model)) if profile.vlm_endpoint else ()
    tuning = (("frame_design", FRAME_DESIGN), *vlm)
    yield make_cell(
        profile, "grounding", "frames", "panda", 1, profile.seeds[0], n_frames(profile.n_episodes), tuning=tuning
    )


def table(results: Results) -> tuple[str, dict]:
    lines = [
        "| model or comparator | accuracy [exact 95% CI] | F1 | clear-case accuracy | paper (acc / F1 / clear) |",
        "|---|---|---|---|---|",
    ]
    aggregates = {}
    for r in results.records:
        if r["cell"]["experiment"] != "grounding":
            continue
        rows = r["grounding"]
        measured_vlm = [k for k in rows if ", " in k]
        for name in (
            "Qwen3.6-27B, one view",
            "Qwen3.6-27B, two views",
            "Gemma-4-E4B, one view",
            "Gemma-4-E4B, two views",
        ):
            ref = " / ".join(f"{v:.3f}" for v in PAPER[name])
            lines.append(f"| {name} (VLM, zero-shot) | not measured | not measured | not measured | {ref} |")
        for name in measured_vlm:
            s = rows[name]
            lines.append(
                f"| {name} (VLM, zero-shot) | {s['accuracy']:.3f} | {s['f1']:.3f} | {s['clear_accuracy']:.3f} | – |"
            )
        for name, label in (
            ("random_forest", "pixel probe, random forest, 16x16 (trained)"),
            ("logistic_regression", "pixel probe, logistic regression, 16x16 (trained)"),
            ("random_forest_64", "pixel probe, random forest, 64x64 (trained; beyond the paper)"),
            ("logistic_regression_64", "pixel probe, logistic regression, 64x64 (trained; beyond the paper)"),
            ("colour_heuristic", "colour heuristic (untrained)"),
        ):
            if name not in rows:  # a record of frame design 1 has the 16x16 probes only
                continue
            s, ref = rows[name], PAPER.get(name, (None, None, None))
            paper = " / ".join("–" if v is None else f"{v:.3f}" for v in ref)
            low, high = clopper_pearson(s["accuracy"], r["n_frames"])
            lines.append(
                f"| {label} | {s['accuracy']:.3f} [{low:.2f}, {high:.2f}] | {s['f1']:.3f} | "
                f"{s['clear_accuracy']:.3f} | {paper} |"
            )
        lines += [
            "",
            f"{r['n_frames']} frames ({r['n_near']} near, {r['n_clear']} clear), frame design "
            f"{dict(r['cell'].get('tuning', {})).get('frame_design', 1)} (docs/grounding_frames.png); chance "
            f"{chance(r):.2f} (the more common label's share). Accuracy CIs: Clopper-Pearson over the frames. "
            "VLM rows are measured only with --vlm-endpoint (an OpenAI-compatible server: vLLM, Ollama); none can be "
            "downloaded here.",
        ]
        aggregates = rows
    return "\n".join(lines), aggregates


def findings(results: Results, agg: dict) -> Finding | None:
    """The grounding section of ``REPORT.md``."""
    if "random_forest" not in agg:
        return None
    record = next(r for r in results.records if r["cell"]["experiment"] == "grounding")
    design = dict(record["cell"].get("tuning", {})).get("frame_design", 1)
    acc = {name: agg[name]["accuracy"] for name in agg if "accuracy" in agg[name]}

    def with_ci(value: float) -> str:
        low, high = clopper_pearson(value, record["n_frames"])
        return f"{value:.3f} [{low:.2f}, {high:.2f}]"

    claim = (
        f"The predicate 'the end effector is within 0.1 m of the target' is grounded from 16x16 pixels by trained "
        f"probes (random forest {PAPER['random_forest'][0]}, logistic regression {PAPER['logistic_regression'][0]}) "
        f"and by zero-shot VLMs (up to {max(v[0] for k, v in PAPER.items() if ', ' in k)}); an untrained colour "
        f"heuristic scores {PAPER['colour_heuristic'][0]}."
    )
    sizes = [("16x16", ""), ("64x64", "_64")]
    ours = (
        f"On {record['n_frames']} frames of design {design} (chance {chance(record):.2f}, the more common label's "
        "share; exact 95% CIs over the frames): "
        + "; ".join(
            f"at {size}, random forest {with_ci(acc['random_forest' + tag])}, logistic regression "
            f"{with_ci(acc['logistic_regression' + tag])}"
            for size, tag in sizes
            if "random_forest" + tag in acc
        )
        + f"; the colour heuristic {with_ci(acc['colour_heuristic'])}."
    )
    measured = [k for k in agg if ", " in k]
    reading = (
        f"The random-forest probe is {compare(acc['random_forest'], PAPER['random_forest'][0])} the paper's, the "
        f"logistic probe {compare(acc['logistic_regression'], PAPER['logistic_regression'][0])} it, the heuristic "
        f"{compare(acc['colour_heuristic'], PAPER['colour_heuristic'][0])} it. "
        + (
            f"VLM rows measured: {', '.join(measured)}."
            if measured
            else "The VLM rows are not measured: no model can be downloaded here (`--vlm-endpoint` measures them)."
        )
    )
    notes = ()
    if design == 2:
        notes = (
            "This is the second frame design. The first (the target alone, in the arm's default view) scored, on "
            f"the same {record['n_frames']}-frame protocol, random forest {DESIGN_1['random_forest']:.3f}, "
            f"logistic regression {DESIGN_1['logistic_regression']:.3f} and the colour heuristic "
            f"{DESIGN_1['colour_heuristic']:.3f}: at chance or below ({DESIGN_1_SOURCE}). Design 2 followed, "
            "fixed before any probe saw its frames: each camera looks at the end effector-target midpoint from "
            f"{FRAMING_DISTANCE} m, the target drawn red and the end effector green, the arm at alpha {ARM_ALPHA}; "
            "contact sheets at full size and 16x16: [docs/grounding_frames.png](../../docs/grounding_frames.png), "
            "[docs/grounding_frames_16x16.png](../../docs/grounding_frames_16x16.png).",
        )
    differs = ()
    probes = [acc[name] for name in ("random_forest", "logistic_regression") if name in acc]
    paper_probes = [PAPER[name][0] for name in ("random_forest", "logistic_regression")]
    if probes and acc["colour_heuristic"] > max(probes) and PAPER["colour_heuristic"][0] < min(paper_probes):
        differs = (
            f"The colour heuristic against the probes: the paper's untrained heuristic scores "
            f"{PAPER['colour_heuristic'][0]:.3f}, below both trained probes; ours scores "
            f"{with_ci(acc['colour_heuristic'])}, above them (random forest {with_ci(acc['random_forest'])}). "
            + (
                "Measured beside it: our frames (design 2) draw the target red and the end effector green, markers "
                "a colour rule reads directly; the paper's frames are not described to that level."
                if design == 2
                else "Not explained."
            ),
        )
    return Finding(claim, ours, reading, notes, differs)


GROUNDING = Experiment(
    name="grounding",
    title="Grounding the predicate from pixels (§4.8, Table 6)",
    builders={"frames": None},
    cells=cells,
    table=table,
    findings=lambda results, agg: findings(results, agg),
    paper=PAPER,
    run_order=3,
    compute=compute,
    budget_unit="staged frames",
)
