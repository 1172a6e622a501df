"""Cells, caches and summaries: what is not a finished cell is set aside and rebuilt, never mixed into a report.

Each test keeps the number of the defect it pins in its docstring (round one: 1-12, round two: D1-D27)."""

import json
import os
import shutil
import stat
from pathlib import Path

import pytest
from runs import SMALL, run_benchmark

from policies import collect_demos, save_demos


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("small")
    result = run_benchmark(out, *SMALL, "--workers", "1")
    assert result.returncode == 0, result.stderr[-2000:]
    return out


@pytest.mark.slow
def test_corrupt_cell_and_cache_files_are_set_aside_and_rebuilt(small_run, tmp_path):
    """Round one, 2: a corrupt cell file or cached artifact is moved aside (by path) and recomputed."""
    out = tmp_path / "copy"
    shutil.copytree(small_run, out)
    (out / "summary.json").unlink()  # else the deleted cells are restored from it instead of recomputed
    cells = sorted((out / "cells").glob("*.json"))
    good = json.loads(cells[0].read_text())
    cells[0].write_text('{"cell": {"truncated')
    cells[1].write_text(json.dumps({**json.loads(cells[1].read_text()), "success": 7.0}))
    model = sorted((out / "cache" / "models").rglob("*.safetensors"))[0]
    model.write_bytes(model.read_bytes()[:300])
    for cell in cells:  # every cell needs its model again
        if "reactive" in cell.name or "oracle" in cell.name or "deliberative" in cell.name:
            cell.unlink(missing_ok=True)
    result = run_benchmark(out, *SMALL, "--workers", "1")
    assert result.returncode == 0, result.stderr[-2000:]
    assert str(model) in result.stderr and "moved to" in result.stderr
    assert len(list((out / "corrupt").iterdir())) >= 1
    assert json.loads(cells[0].read_text())["success"] == good["success"]
    # the report path also sets a corrupt cell aside instead of crashing
    cells[0].write_text("not json")
    report = run_benchmark(out, *SMALL, "--report-only")
    assert report.returncode == 0 and str(cells[0]) in report.stderr


@pytest.mark.slow
def test_report_does_not_mix_configurations(small_run, tmp_path):
    """Round one, 3: the report uses exactly the profile's cells and says when the folder holds others."""
    out = tmp_path / "mixed"
    shutil.copytree(small_run, out)
    result = run_benchmark(out, *SMALL, "--episodes", "3", "--workers", "1")
    assert result.returncode == 0, result.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert {c["n_episodes"] for c in summary["cells"]} == {3}
    assert "belong to other configurations" in result.stdout
    again = run_benchmark(out, *SMALL, "--report-only")
    assert {c["n_episodes"] for c in json.loads((out / "summary.json").read_text())["cells"]} == {2}, again.stderr


def test_outputs_are_renamed_into_place_with_umask_permissions(small_run):
    """Round one, 6: outputs are written atomically (a rename) and honour the umask."""
    before = {name: (small_run / name).stat().st_ino for name in ("tables.md", "gate.md", "summary.json")}
    result = run_benchmark(small_run, *SMALL, "--report-only")
    assert result.returncode == 0
    mask = os.umask(0)
    os.umask(mask)
    for path in [*(small_run / n for n in before), *(small_run / "cells").glob("*.json"), small_run / "fig1a.png"]:
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask, path
    assert all((small_run / n).stat().st_ino != ino for n, ino in before.items()), "rewritten in place, not renamed"
    assert not list(small_run.rglob("*.tmp")) and not list(small_run.rglob("*.lock"))


def _cells_of(out: Path) -> dict[str, float]:
    return {p.name: json.loads(p.read_text())["success"] for p in sorted((out / "cells").glob("*.json"))}


@pytest.mark.slow
def test_d5_demos_of_another_arm_under_a_tasks_cache_name_are_set_aside_and_rebuilt(small_run, tmp_path):
    """Round two, D5."""
    out = tmp_path / "copy"
    shutil.copytree(small_run, out)
    (out / "summary.json").unlink()
    before = _cells_of(out)
    panda = out / "cache" / "demos" / "near_home" / "SeqReach-panda-K1-v0-n2-s0.npz"
    kinova = "SeqReach-kinova_gen3-K1-v0"
    save_demos(collect_demos(kinova, 2, seed=0), panda, key=kinova)
    for done in (
        *(out / "cells").glob("*K1*.json"),
        *(out / "cache" / "models").rglob("*K1*"),
    ):  # so demos are read again
        done.unlink()
    result = run_benchmark(out, *SMALL, "--workers", "1")
    assert result.returncode == 0, result.stderr[-2000:]
    assert f"holds demonstrations of {kinova}, not of SeqReach-panda-K1-v0" in result.stderr
    assert _cells_of(out) == before  # rebuilt from panda's own stream


@pytest.mark.slow
def test_d6_a_model_of_another_view_under_a_models_cache_name_is_set_aside_and_rebuilt(small_run, tmp_path):
    """Round two, D6."""
    out = tmp_path / "copy"
    shutil.copytree(small_run, out)
    (out / "summary.json").unlink()
    before = _cells_of(out)
    models = out / "cache" / "models"
    nohint = next(models.rglob("bc-near_home-NoHint-panda-K1-*.safetensors"))  # under the math path's folder
    pointer = next(models.rglob("bc-near_home-AgentPointer-panda-K1-*.safetensors"))
    shutil.copy(nohint, pointer)
    for cell in (out / "cells").glob("*deliberative*K1*.json"):
        cell.unlink()
    result = run_benchmark(out, *SMALL, "--workers", "1")
    assert result.returncode == 0, result.stderr[-2000:]
    assert "holds an agent for SeqReach-panda-K1-NoHint-v0, not for SeqReach-panda-K1-AgentPointer-v0" in result.stderr
    assert _cells_of(out) == before


def test_d3_bad_records_of_an_only_summary_are_named_and_the_summary_kept(small_run, tmp_path):
    """Round two, D3."""
    out = tmp_path / "only-summary"
    out.mkdir()
    summary = json.loads((small_run / "summary.json").read_text())
    for record, value in zip(summary["cells"][:3], (float("nan"), "0.5", 1.5), strict=True):
        record["success"] = value
    original = json.dumps(summary)
    (out / "summary.json").write_text(original)
    result = run_benchmark(out, *SMALL, "--report-only")
    assert result.returncode == 0, result.stderr[-2000:]
    assert "3 of its records are not finished cells" in result.stderr
    assert all(r["key"] in result.stderr for r in summary["cells"][:3])
    kept = list((out / "corrupt").glob("summary.json.*"))
    assert len(kept) == 1 and kept[0].read_text() == original


def test_d3_an_unreadable_summary_is_kept_before_the_report_rewrites_it(small_run, tmp_path):
    """Round two, D3."""
    out = tmp_path / "copy"
    shutil.copytree(small_run, out)
    (out / "summary.json").write_text('{"cells": [ truncated')
    result = run_benchmark(out, *SMALL, "--report-only")
    assert result.returncode == 0 and "it is unreadable" in result.stderr
    assert [p.read_text() for p in (out / "corrupt").glob("summary.json.*")] == ['{"cells": [ truncated']


@pytest.mark.slow
def test_d4_cells_whose_report_fields_are_malformed_are_set_aside_and_recomputed(small_run, tmp_path):
    """Round two, D4."""
    out = tmp_path / "copy"
    shutil.copytree(small_run, out)
    (out / "summary.json").unlink()
    before = _cells_of(out)
    with_train = [p for p in sorted((out / "cells").glob("*.json")) if "train" in json.loads(p.read_text())]
    bad = {
        with_train[0]: ("episodes", {}),
        with_train[1]: ("train", "x"),
        with_train[2]: ("episodes", {"lengths": [1], "subgoals_reached": "a"}),
    }
    for cell, (field, value) in bad.items():
        cell.write_text(json.dumps({**json.loads(cell.read_text()), field: value}))
    result = run_benchmark(out, *SMALL, "--workers", "1")
    assert result.returncode == 0, result.stderr[-2000:]
    assert all(str(cell) in result.stderr for cell in bad) and result.stderr.count("moved to") >= 3
    assert _cells_of(out) == before
