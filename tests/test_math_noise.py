"""The math-path noise table (issue 48, item 4) on columns built from the committed records."""

import copy
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _slice() -> dict[str, dict]:
    cells = json.loads((ROOT / "results" / "paper" / "summary.json").read_text())["cells"]
    keep = [
        r
        for r in cells
        if r["cell"]["experiment"] == "within"
        and r["cell"]["seed"] == 0
        and r["cell"]["agent"] in ("reactive", "oracle", "deliberative")
        and not r["cell"]["tuning"]
        and r["cell"]["budget"] == 100
    ]
    return {r["key"]: r for r in keep}


def test_identical_columns_have_no_noise_and_need_one_seed():
    from benchmarks.math_noise import noise

    records = _slice()
    result = noise({"a": records, "b": copy.deepcopy(records)})
    pair = result["pairs"]["a / b"]
    assert pair == {
        "cells": len(records),
        "identical_cells": len(records),
        "median_abs_delta": 0.0,
        "max_abs_delta": 0.0,
    }
    assert set(result["seeds_for_margin"].values()) == {1} and result["arms"] == 6


def test_a_moved_cell_is_counted_and_the_seeds_grow_with_the_spread(tmp_path):
    from benchmarks.math_noise import noise, noise_line, noise_markdown

    records = _slice()
    moved = copy.deepcopy(records)
    k1 = [k for k, r in moved.items() if r["cell"]["depth"] == 1]
    for k in k1:  # every K = 1 cell moves by 0.2, one episode's outcome flipped
        moved[k]["success"] = (
            min(1.0, moved[k]["success"] + 0.2) if moved[k]["success"] < 0.8 else moved[k]["success"] - 0.2
        )
        moved[k]["episodes"]["lengths"] = [*moved[k]["episodes"]["lengths"][:-1], 1]
    result = noise({"pin": records, "other": moved})
    pair = result["pairs"]["pin / other"]
    assert pair["identical_cells"] == len(records) - len(k1) and abs(pair["max_abs_delta"] - 0.2) < 1e-9
    # SD of two values 0.2 apart is 0.2 / sqrt(2); seeds = ceil((1.96 * sqrt(2) * 0.1414 / 0.05)^2 / 6) = 11
    assert result["seeds_for_margin"][1] == 11 and result["seeds_for_margin"][4] == 1
    text = noise_markdown(result)
    assert "| 1 | 2 | 0.141 | 11 |" in text and f"{len(records) - len(k1)} / {len(records)}" in text
    (tmp_path / "noise.json").write_text(json.dumps(result))
    line = noise_line(tmp_path / "noise.json")
    assert "a K = 1 gap needs 11 seeds" in line and "at most 0.200" in line
    assert noise_line(tmp_path / "none.json") is None


def test_the_depth1_control_over_more_seeds_is_a_row_beside_the_committed_three():
    from benchmarks.math_noise import _depth1_markdown, depth1_over_seeds

    records = {k: r for k, r in _slice().items() if r["cell"]["depth"] == 1}
    assert depth1_over_seeds(records) is None, "three seeds or fewer: no row"
    more = dict(records)
    for seed in (1, 2, 3):  # the seed-0 cells again under other seeds: the means stay, the row appears
        for k, r in records.items():
            cell = {**r["cell"], "seed": seed}
            more[f"{k}-s{seed}"] = {**r, "cell": cell}
    result = depth1_over_seeds(more, records)
    assert result["pinned"]["seeds"] == [0, 1, 2, 3] and result["committed"]["seeds"] == [0]
    for agent in ("deliberative", "oracle", "reactive", "gap"):
        assert abs(result["pinned"][agent]["mean"] - result["committed"][agent]["mean"]) < 1e-12
    text = "\n".join(_depth1_markdown(result))
    assert "| pinned (avx2), this host | 4 |" in text and "| committed paper profile | 1 |" in text


def test_a_column_of_one_depth_joins_where_it_has_cells():
    """A math path run at K = 1 only: compared over its cells, a dash elsewhere, counted in K = 1's SD only."""
    from benchmarks.math_noise import noise, noise_markdown

    records = _slice()
    k1 = {k: copy.deepcopy(r) for k, r in records.items() if r["cell"]["depth"] == 1}
    result = noise({"pin": records, "same": copy.deepcopy(records), "k1": k1})
    assert result["pairs"]["pin / k1"]["cells"] == len(k1) and result["columns_at_depth"] == {
        1: 3,
        2: 2,
        3: 2,
        4: 2,
        6: 2,
        8: 2,
    }
    assert result["means"]["k1"]["reactive"][2] is None and result["means"]["k1"]["reactive"][1] is not None
    assert "| reactive | 2 |" in noise_markdown(result) and "— |" in noise_markdown(result)
