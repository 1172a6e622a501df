"""What a newcomer meets first: the quick profile's outputs, the README's examples, start-up and conventions."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str, timeout: int = 900) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


def _check_quick_outputs(out: Path) -> None:
    summary = json.loads((out / "summary.json").read_text())
    assert {c["cell"]["experiment"] for c in summary["cells"]} == {"within", "cross", "budget"}
    gate = (out / "gate.md").read_text()
    assert "cross-morphology deliberative, pooled K=2..4" in gate and "no cross or coding cells" not in gate
    assert "depth-1 gap" in gate
    assert "Why each verdict:" in gate and "a verdict on the data, not an error" in gate  # a FAIL is not a fault
    assert sorted(summary["figures"]) == [
        "fig1a.png",
        "fig1b.png",
        "fig2.png",
        "fig_rliable_cross.png",
        "fig_rliable_within.png",
    ]
    for name in summary["figures"]:
        assert (out / name).stat().st_size > 10_000, name
    tables = (out / "tables.md").read_text()
    for title in ("Table 1 (upper)", "Table 1 (lower)", "Table 3"):
        assert title in tables
    assert "0.631" in tables and "Training budget:" in tables


@pytest.mark.slow
def test_quick_profile_writes_the_gate_row_and_every_figure(tmp_path):
    """The quick profile's shape, at a fraction of its size (the full one is a slow test)."""
    result = _run(
        "--episodes",
        "3",
        "--demos",
        "3",
        "--budgets",
        "3,5",
        "--epochs",
        "2",
        "--min-steps",
        "0",
        "--out",
        str(tmp_path / "q"),
    )
    assert result.returncode == 0, result.stderr[-2000:]
    _check_quick_outputs(tmp_path / "q")
    assert "AdroitHand" not in result.stderr  # gymnasium-robotics' notice, printed in every process, is dropped
    # H44: no tables on stdout (they are in the files), and the last line names every file the run wrote
    assert not [line for line in result.stdout.splitlines() if line.startswith("|")]
    last = result.stdout.strip().splitlines()[-1]
    for name in ("summary.json", "tables.md", "gate.md", "REPORT.md", "leaderboard.md"):
        assert name in last, last


@pytest.mark.slow
def test_the_quick_profile_as_shipped(tmp_path):
    result = _run("--out", str(tmp_path / "quick"), timeout=1800)
    assert result.returncode == 0, result.stderr[-2000:]
    _check_quick_outputs(tmp_path / "quick")


def _readme_snippets() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(_readme_snippets())))
def test_readme_python_snippets_run(index, tmp_path):
    """The README's examples run (a newcomer's first five minutes; in the slow run, which CI runs: each trains)."""
    code = _readme_snippets()[index]
    result = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-3000:]


def test_readme_has_python_snippets():
    assert len(_readme_snippets()) >= 2


def test_readme_is_short_links_what_exists_and_types_no_result():
    """At most 200 lines, no times of day or run dates, every local link resolves, and its one results table is
    the one `python -m benchmarks.readme` writes from the committed summary."""
    from benchmarks import readme

    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    assert not re.search(r"\b\d{1,2}:\d{2}\b|\b20\d\d-\d\d-\d\d\b", text), "a time of day or a run date"
    for target in re.findall(r"\]\(([^)#]+)\)", text):
        if "://" not in target:
            assert (ROOT / target).exists(), target
    assert readme.main(["--check"]) == 0, "run python -m benchmarks.readme"


@pytest.mark.parametrize("argv", [["--help"], ["--agents", "bogus"]], ids=["help", "bad-flag"])
def test_help_and_bad_flags_do_not_import_the_heavy_stack(argv):
    """--help and a bad flag answer before torch, SB3 or SciPy's statistics load (a bad flag took 3.8 s)."""
    code = (
        f"import sys, runpy; sys.argv = ['run.py', *{argv!r}]\n"
        "try:\n    runpy.run_path(sys.argv[0] if False else %r, run_name='__main__')\n"
        "except SystemExit:\n    pass\n"
        "heavy = {'torch', 'stable_baselines3', 'imitation', 'scipy.stats', 'sklearn'} & set(sys.modules)\n"
        "assert not heavy, heavy\n"
        "print('ok')\n"
    ) % str(ROOT / "benchmarks" / "run.py")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and result.stdout.strip().endswith("ok"), result.stderr[-2000:]


def test_registry_groups_our_ids_under_one_heading():
    text = gym.pprint_registry(disable_print=True)
    headings = [line for line in text.splitlines() if line.startswith("=====")]
    ours = [h for h in headings if "seqreach" in h]
    assert ours == ["===== seqreach ====="], headings


def test_get_layout_reads_the_layout_without_a_deprecation_warning():
    import warnings

    from wrappers import get_layout

    env = gym.make("SeqReach-panda-K2-Hint-v0")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        layout = get_layout(env)
    assert layout["subgoal_index"] == slice(2 * 7 + 3 + 6 + 3, 2 * 7 + 3 + 6 + 4)
