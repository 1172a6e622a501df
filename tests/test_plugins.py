"""Score your own agent (benchmarks/plugins.py): a plugin's row beside the paper's agents, on a tiny grid."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
GRID = [
    "--experiments",
    "within,cross,budget",
    "--arms",
    "panda,ur10e",
    "--depths",
    "1,2",
    "--seeds",
    "0",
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
    "--workers",
    "1",
]
PLUGIN_CELLS = 2 * 2 + 2 * 2 + 2 * 2  # within and cross: 2 arms x 2 depths; budget: 2 arms x 2 budgets


def _run(out: Path, *extra: str, grid=GRID) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), *grid, "--out", str(out), *extra],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )


def _baseline_mtimes(out: Path) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in (out / "cells").glob("*.json") if "-hist-" not in p.name}


def _summary(out: Path) -> list[dict]:
    return json.loads((out / "summary.json").read_text())["cells"]


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    out = tmp_path_factory.mktemp("plugin-grid")
    result = _run(out)
    assert result.returncode == 0, result.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def plugin_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("plugin") / "hist.py"
    shutil.copy(ROOT / "examples" / "history_mlp.py", path)
    return path


def test_a_plugin_row_joins_the_tables_and_leaderboard_and_no_baseline_cell_is_recomputed(
    baseline, plugin_file, tmp_path
):
    before, n_before = _baseline_mtimes(baseline), len(_summary(baseline))
    result = _run(baseline, "--agent-plugin", f"{plugin_file}:build", "--agent-name", "hist")
    assert result.returncode == 0, result.stderr[-3000:]
    assert f"computed {PLUGIN_CELLS} cells here" in result.stdout
    assert _baseline_mtimes(baseline) == before, "a paper agent's cell was written again"
    records = _summary(baseline)
    mine = [r for r in records if r["cell"]["agent"] == "hist"]
    assert len(records) == n_before + PLUGIN_CELLS and len(mine) == PLUGIN_CELLS
    assert {r["cell"]["experiment"] for r in mine} == {"within", "cross", "budget"}
    assert all(r["plugin"]["trained"] and r["n_episodes"] == 3 for r in mine)
    assert {r["cross"] for r in mine if r["cell"]["experiment"] == "cross"} == {"adapted from the source arm"}
    tables = (baseline / "tables.md").read_text()
    assert "## Your agent: hist" in tables
    assert "| K | hist | Δ vs deliberative | Δ vs oracle | Δ vs reactive |" in tables
    leaderboard = (baseline / "leaderboard.md").read_text()
    assert any(line.startswith("| hist |") and line.endswith("| yes (plugin) |") for line in leaderboard.splitlines())
    assert any(line.startswith("| deliberative |") for line in leaderboard.splitlines())
    # a later run of the paper's agents alone keeps the plugin's row in the summary
    again = _run(baseline, "--report-only")
    assert again.returncode == 0, again.stderr[-3000:]
    assert len([r for r in _summary(baseline) if r["cell"]["agent"] == "hist"]) == PLUGIN_CELLS
    assert "cells are done" not in again.stdout, "every cell of the run is done"
    # the count of done cells is the run's own, not inflated by the plugin rows the summary keeps
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    summary = json.loads((baseline / "summary.json").read_text())
    n_baseline = len(summary["cells"]) - PLUGIN_CELLS
    summary["cells"] = [r for r in summary["cells"] if r["cell"]["agent"] != "deliberative"]
    (fresh / "summary.json").write_text(json.dumps(summary))
    partial = _run(fresh, "--report-only")
    assert partial.returncode == 0, partial.stderr[-3000:]
    n_left = len(summary["cells"]) - PLUGIN_CELLS
    assert f"note: {n_left} of this run's {n_baseline} cells are done" in partial.stdout


def test_editing_the_plugin_invalidates_its_cells_and_only_its_cells(baseline, plugin_file):
    first = _run(baseline, "--agent-plugin", f"{plugin_file}:build", "--agent-name", "hist")
    assert first.returncode == 0 and "computed 0 cells here" in first.stdout, "an unchanged plugin is not recomputed"
    old = {r["key"] for r in _summary(baseline) if r["cell"]["agent"] == "hist"}
    before = _baseline_mtimes(baseline)
    plugin_file.write_text(plugin_file.read_text() + "\n# edited: a new version of the plugin\n")
    within = [*GRID[:1], "within", *GRID[2:]]
    result = _run(baseline, "--agent-plugin", f"{plugin_file}:build", "--agent-name", "hist", grid=within)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "computed 4 cells here" in result.stdout, "the new version's within cells (2 arms x 2 depths)"
    assert _baseline_mtimes(baseline) == before
    new = {r["key"] for r in _summary(baseline) if r["cell"]["agent"] == "hist"}
    assert len(new) == 4 and not new & old, "the summary holds the new version's cells only"


BAD = {
    "raises": ("    raise RuntimeError('boom')\n", "build raised RuntimeError: boom"),
    "non_agent": ("    return 42\n", "build returned int, not an agent with SB3's predict"),
    "wrong_shape": (
        "    class Agent:\n"
        "        def predict(self, obs, state=None, episode_start=None, deterministic=False):\n"
        "            return np.zeros((len(obs), 2), dtype=np.float32), state\n"
        "    return Agent()\n",
        "evaluating it raised InvalidActionError",
    ),
    # The env's own progress is stripped from the demonstrations a plugin receives: reaching for it fails.
    "reads_active_index": (
        "    demos[0].infos[0]['active_index']\n    return None\n",
        "build raised KeyError: 'active_index'",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_failing_plugin_gets_a_typed_error_naming_it_and_the_cell_and_finished_cells_stay(baseline, tmp_path, case):
    body, message = BAD[case]
    path = tmp_path / f"{case}.py"
    path.write_text(f"import numpy as np\n\n\ndef build(key, demos, seed, config):\n{body}")
    cells_before, summary_before = sorted((baseline / "cells").glob("*.json")), (baseline / "summary.json").read_text()
    grid = [*GRID[:1], "within", *GRID[2:]]
    result = _run(baseline, "--agent-plugin", f"{path}:build", "--agent-name", "bad", grid=grid)
    assert result.returncode == 2, result.stdout[-2000:] + result.stderr[-2000:]
    assert f"error: agent plugin 'bad' ({path}:build)" in result.stderr
    assert message in result.stderr and "(cell within-bad-" in result.stderr
    assert "cells are saved in" in result.stderr and "Traceback" not in result.stderr
    assert sorted((baseline / "cells").glob("*.json")) == cells_before
    assert (baseline / "summary.json").read_text() == summary_before


def test_an_evaluation_only_checkpoint_is_scored_where_it_serves_and_says_so(baseline, tmp_path):
    from policies import AgentConfig, collect_demos, save, train_bc
    from seqreach_gym.keys import TaskKey

    key = TaskKey("panda", 1, "NoHint")
    agent = train_bc(key, collect_demos(key, 3, seed=0), seed=0, config=AgentConfig(n_epochs=1, min_gradient_steps=0))
    path = save(agent, tmp_path / "ready.safetensors")
    result = _run(baseline, "--agent-plugin", str(path), "--agent-name", "ready", grid=[*GRID[:1], "within", *GRID[2:]])
    assert result.returncode == 0, result.stderr[-3000:]
    assert "computed 1 cells here" in result.stdout, "only panda K = 1 NoHint is a task this agent serves"
    mine = [r for r in _summary(baseline) if r["cell"]["agent"] == "ready"]
    assert [(r["cell"]["arm"], r["cell"]["depth"], r["plugin"]["trained"]) for r in mine] == [("panda", 1, False)]
    leaderboard = (baseline / "leaderboard.md").read_text()
    rows = [line for line in leaderboard.splitlines() if line.startswith("| ready |")]
    assert len(rows) == 1 and rows[0].endswith("| no: evaluation only |")


def test_bad_plugin_flags_are_named(baseline, tmp_path):
    cases = [
        (["--agent-plugin", "examples/history_mlp.py:build"], "--agent-plugin and --agent-name go together"),
        (["--agent-plugin", "examples/history_mlp.py:nope", "--agent-name", "x"], "has no attribute 'nope'"),
        (["--agent-plugin", "examples/history_mlp.py:build", "--agent-name", "oracle"], "is a paper agent's name"),
        (["--agent-plugin", "examples/history_mlp.py:build", "--agent-name", "no spaces"], "--agent-name must be"),
        (["--agent-plugin", "xyz:model.zip", "--agent-name", "x"], "the algorithm must be one of"),
    ]
    for flags, message in cases:
        result = _run(baseline, *flags, grid=[*GRID[:1], "within", *GRID[2:]])
        assert result.returncode == 2 and message in result.stderr, (flags, result.stderr[-1500:])


def test_protocol_demos_drop_the_envs_progress_and_keep_the_rest():
    from benchmarks.plugins import protocol_demos
    from policies import collect_demos
    from policies.demos import view_demos
    from seqreach_gym.keys import TaskKey

    demos = view_demos(collect_demos(TaskKey("panda", 2), 2, seed=0), TaskKey("panda", 2, "AgentPointer"))
    assert all("active_index" in info for t in demos for info in t.infos)
    seen = protocol_demos(demos)
    assert all("active_index" not in info and "agent_pointer" in info for t in seen for info in t.infos)
    for a, b in zip(demos, seen, strict=True):
        assert np.array_equal(a.obs, b.obs) and np.array_equal(a.acts, b.acts)


def test_the_history_agent_keeps_each_episodes_window_in_its_state():
    sys.path.insert(0, str(ROOT / "examples"))
    try:
        from history_mlp import N_FRAMES, stacked
    finally:
        sys.path.pop(0)
    obs = np.arange(5 * 2, dtype=np.float32).reshape(5, 2)
    windows = stacked(obs, 3)
    np.testing.assert_array_equal(windows[0], [0, 1, 0, 1, 0, 1])
    np.testing.assert_array_equal(windows[4], [4, 5, 6, 7, 8, 9])
    assert N_FRAMES == 4


def test_the_committed_leaderboard_is_generated_from_the_committed_paper_summary():
    from benchmarks.leaderboard import leaderboard_markdown
    from benchmarks.report import records_from_summary

    committed = (ROOT / "results" / "leaderboard.md").read_text()
    assert committed == leaderboard_markdown(records_from_summary(ROOT / "results" / "paper" / "summary.json")), (
        "regenerate it: python -m benchmarks.leaderboard"
    )
    assert "| deliberative |" in committed and "| reactive |" in committed


def test_an_sb3_zip_is_scored_with_its_vecnormalize_statistics_where_the_zoo_saves_them(tmp_path):
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from benchmarks.plugins import NormalizedModel, load_plugin
    from seqreach_gym.errors import PluginError

    env_id = "SeqReach-panda-K1-NoHint-v0"
    venv = VecNormalize(DummyVecEnv([lambda: gym.make(env_id)]))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(32)  # the running statistics move off their initial zeros and ones
    folder = tmp_path / "ppo" / f"{env_id}_1"  # the RL Zoo's layout: <folder>/<env_id>.zip, <folder>/<env_id>/
    (folder / env_id).mkdir(parents=True)
    model.save(folder / f"{env_id}.zip")
    venv.save(folder / env_id / "vecnormalize.pkl")
    spec = f"ppo:{folder / f'{env_id}.zip'}"

    plugin = load_plugin(spec, "zoo_ppo")
    assert isinstance(plugin.ready, NormalizedModel) and not plugin.trained
    obs = np.stack([gym.make(env_id).reset(seed=s)[0] for s in range(4)])
    expected, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
    np.testing.assert_array_equal(plugin.ready.predict(obs, deterministic=True)[0], expected)
    assert plugin.ready.observation_space == model.observation_space  # what decides the tasks it serves

    (folder / env_id / "vecnormalize.pkl").rename(folder / "vecnormalize.pkl")  # beside the model: read too
    assert load_plugin(spec, "zoo_ppo").digest == plugin.digest
    (folder / "vecnormalize.pkl").unlink()  # no statistics: the raw model, and another identity
    bare = load_plugin(spec, "zoo_ppo")
    assert not isinstance(bare.ready, NormalizedModel) and bare.digest != plugin.digest

    for sub in ("a", "b"):
        (folder / sub).mkdir()
        venv.save(folder / sub / "vecnormalize.pkl")
    with pytest.raises(PluginError, match="2 candidate VecNormalize statistics"):
        load_plugin(spec, "zoo_ppo")
