"""Score your own agent (benchmarks/plugins.py): a plugin's row beside the paper's agents, on a tiny grid."""

import json
import shutil
import subprocess
import sys
import time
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


@pytest.mark.slow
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


@pytest.mark.slow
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
    "non_agent": ("    return 42\n", "build returned int, not an agent (an instance) with SB3's predict"),
    "wrong_shape": (
        "    class Agent:\n"
        "        def predict(self, obs, state=None, episode_start=None, deterministic=False):\n"
        "            return np.zeros((len(obs), 2), dtype=np.float32), state\n"
        "    return Agent()\n",
        "evaluating it raised InvalidActionError",
    ),
    # H10: predict's answer is SB3's (actions, state) pair, else the contract is named
    "bare_array": (
        "    class Agent:\n"
        "        def predict(self, obs, state=None, episode_start=None, deterministic=False):\n"
        "            return np.zeros((len(obs), 7), dtype=np.float32)\n"
        "    return Agent()\n",
        "predict must return (actions, state)",
    ),
    "returns_none": (
        "    class Agent:\n"
        "        def predict(self, obs, state=None, episode_start=None, deterministic=False):\n"
        "            return None\n"
        "    return Agent()\n",
        "it returned a NoneType",
    ),
    "list_state": (
        "    class Agent:\n"
        "        def predict(self, obs, state=None, episode_start=None, deterministic=False):\n"
        "            return np.zeros((len(obs), 7), dtype=np.float32), [0, 1]\n"
        "    return Agent()\n",
        "its state was ['list']",
    ),
    # H9: sys.exit in plugin code is a plugin failure, not the run's exit
    "sys_exit": ("    raise SystemExit(0)\n", "build called sys.exit(0)"),
    # H2: a class is not an agent: plugin code never receives the envs evaluation builds
    "returns_class": (
        "    from policies.expert import DLSExpert\n    return DLSExpert\n",
        "build returned the class DLSExpert, not an agent (an instance)",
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


@pytest.mark.slow
def test_an_evaluation_only_checkpoint_is_scored_where_it_serves_and_says_so(baseline, tmp_path):
    from policies import AgentConfig, collect_demos, save, train_bc
    from seqreach_gym.keys import TaskKey

    key = TaskKey("panda", 1, "NoHint")
    agent = train_bc(key, collect_demos(key, 3, seed=0), seed=0, config=AgentConfig(n_epochs=1, min_gradient_steps=0))
    path = save(agent, tmp_path / "ready.safetensors")
    result = _run(baseline, "--agent-plugin", str(path), "--agent-name", "ready", grid=[*GRID[:1], "within", *GRID[2:]])
    assert result.returncode == 0, result.stderr[-3000:]
    assert "computed 1 cell here" in result.stdout, "only panda K = 1 NoHint is a task this agent serves"
    mine = [r for r in _summary(baseline) if r["cell"]["agent"] == "ready"]
    assert [(r["cell"]["arm"], r["cell"]["depth"], r["plugin"]["trained"]) for r in mine] == [("panda", 1, False)]
    leaderboard = (baseline / "leaderboard.md").read_text()
    rows = [line for line in leaderboard.splitlines() if line.startswith("| ready |")]
    assert len(rows) == 1 and rows[0].endswith("| no: evaluation only |")


@pytest.mark.slow
def test_bad_plugin_flags_are_named(baseline, tmp_path):
    cases = [
        (["--agent-plugin", "examples/history_mlp.py:build"], "--agent-plugin and --agent-name go together"),
        (["--agent-plugin", "examples/history_mlp.py:nope", "--agent-name", "x"], "has no attribute 'nope'"),
        (["--agent-plugin", "examples/history_mlp.py:build", "--agent-name", "oracle"], "is a paper agent's name"),
        (["--agent-plugin", "examples/history_mlp.py:build", "--agent-name", "no spaces"], "--agent-name must be"),
        (["--agent-plugin", "xyz:model.zip", "--agent-name", "x"], "the algorithm must be one of"),
        # H11: a name is matched whole, so a trailing newline cannot slip into the tables
        (["--agent-plugin", "examples/history_mlp.py:build", "--agent-name", "evil\n"], "--agent-name must be"),
        # H12: a module without source, and a class that is no factory, are one line each
        (["--agent-plugin", "math:sqrt", "--agent-name", "x"], "has no Python source file to hash"),
        (["--agent-plugin", "policies.expert:DLSExpert", "--agent-name", "x"], "must take (key, demos, seed, config)"),
        (["--agent-env-id", "SeqReach-panda-K1-v0"], "go with --agent-plugin"),
    ]
    for flags, message in cases:
        result = _run(baseline, *flags, grid=[*GRID[:1], "within", *GRID[2:]])
        assert result.returncode == 2 and message in result.stderr, (flags, result.stderr[-1500:])
        assert "Traceback" not in result.stderr and result.stderr.count("\nerror: ") == 0, result.stderr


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
    from seqreach_gym.keys import TaskKey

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

    assert plugin.task == TaskKey.parse(env_id) and plugin.view == "NoHint", "the task its folder is named after"

    # H15: only the Zoo's own <folder>/<env_id>/vecnormalize.pkl, or the path given; no other file is guessed at
    (folder / env_id / "vecnormalize.pkl").rename(folder / "vecnormalize.pkl")
    for sub in ("a", "b"):
        (folder / sub).mkdir()
        venv.save(folder / sub / "vecnormalize.pkl")
    bare = load_plugin(spec, "zoo_ppo")
    assert not isinstance(bare.ready, NormalizedModel) and bare.digest != plugin.digest
    given = load_plugin(spec, "zoo_ppo", vecnormalize=str(folder / "vecnormalize.pkl"))
    assert isinstance(given.ready, NormalizedModel) and given.digest == plugin.digest
    assert dict(given.identity())["vecnormalize"].endswith("vecnormalize.pkl"), "a worker loads it the same way"
    with pytest.raises(PluginError, match="--agent-vecnormalize: no file"):
        load_plugin(spec, "zoo_ppo", vecnormalize=str(folder / "missing.pkl"))


def _tiny_ppo(env_id: str, path: Path) -> Path:
    import gymnasium as gym
    from stable_baselines3 import PPO

    PPO("MlpPolicy", gym.make(env_id), n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu").save(path)
    return path


def test_h13_h14_an_sb3_model_serves_the_task_it_was_trained_on_not_a_view_of_the_same_shape(tmp_path):
    """H13/H14: a model trained on AgentPointer (23 numbers, as NoHint K = 2) serves AgentPointer on its arm, never
    NoHint; a Hint model serves Hint; a model named after no task asks for --agent-env-id."""
    from benchmarks.cells import Cell
    from benchmarks.plugins import load_plugin, plugin_cells, serves
    from policies.config import AgentConfig
    from seqreach_gym.errors import PluginError
    from seqreach_gym.keys import TaskKey

    pointer = load_plugin(
        f"ppo:{_tiny_ppo('SeqReach-panda-K1-AgentPointer-v0', tmp_path / 'SeqReach-panda-K1-AgentPointer-v0.zip')}", "p"
    )
    assert pointer.view == "AgentPointer" and pointer.task == TaskKey("panda", 1, "AgentPointer")
    assert serves(pointer, TaskKey("panda", 2, "AgentPointer")), "one skill view for every K"
    assert not serves(pointer, TaskKey("panda", 2, "NoHint")) and not serves(
        pointer, TaskKey("sawyer", 1, "AgentPointer")
    )
    hint = load_plugin(f"ppo:{_tiny_ppo('SeqReach-panda-K1-Hint-v0', tmp_path / 'SeqReach-panda-K1-Hint-v0.zip')}", "h")
    assert hint.view == "Hint" and serves(hint, TaskKey("panda", 1, "Hint"))
    assert not serves(hint, TaskKey("panda", 2, "Hint")), "a flat view's shape is its depth's"
    base = Cell("within", "reactive", "panda", 1, 0, 3, 3, None, AgentConfig(n_epochs=1))
    assert [c.arm for c in plugin_cells(hint, [base, base.__class__(**{**base.__dict__, "arm": "ur10e"})])] == ["panda"]
    anonymous = tmp_path / "model.zip"
    (tmp_path / "SeqReach-panda-K1-Hint-v0.zip").rename(anonymous)
    with pytest.raises(PluginError, match="--agent-env-id"):
        load_plugin(f"ppo:{anonymous}", "h")
    assert load_plugin(f"ppo:{anonymous}", "h", env_id="SeqReach-panda-K1-Hint-v0").view == "Hint"


def test_h14_a_her_model_from_the_shipped_sac_settings_loads_with_its_env(tmp_path):
    """H14: SB3 refuses to load a HER model without an env; the plugin gives it its task's."""
    import gymnasium as gym
    from stable_baselines3 import SAC, HerReplayBuffer

    from benchmarks.plugins import load_plugin

    env_id = "SeqReach-panda-K1-v0"
    model = SAC(
        "MultiInputPolicy",
        gym.make(env_id, reward_type="sparse"),
        replay_buffer_class=HerReplayBuffer,
        learning_starts=10,
        buffer_size=1000,
        seed=0,
        device="cpu",
    )
    model.save(tmp_path / f"{env_id}.zip")
    plugin = load_plugin(f"sac:{tmp_path / f'{env_id}.zip'}", "her")
    assert plugin.view is None and plugin.task.view is None and callable(plugin.ready.predict)


@pytest.mark.slow
def test_h16_cost_reads_an_sb3_models_identity_without_unpickling_it(baseline, tmp_path):
    """H16: --cost loads nothing: a file that is no SB3 model at all (so nothing to unpickle) still gets its cost,
    while scoring it fails, as loading it must."""
    fake = tmp_path / "SeqReach-panda-K1-NoHint-v0.zip"
    fake.write_bytes(b"not a zip: loading this would have to fail")
    grid = [*GRID[:1], "within", *GRID[2:]]
    cost = _run(baseline, "--agent-plugin", f"ppo:{fake}", "--agent-name", "fake", "--cost", grid=grid)
    assert cost.returncode == 0, cost.stderr[-2000:]
    assert "1 cells of the quick profile" in cost.stdout or "cells of the quick profile" in cost.stdout
    run = _run(baseline, "--agent-plugin", f"ppo:{fake}", "--agent-name", "fake", grid=grid)
    assert run.returncode == 2 and "--agent-plugin ppo:" in run.stderr and "Traceback" not in run.stderr


def _plugin(tmp_path: Path, name: str, body: str) -> Path:
    path = tmp_path / f"{name}.py"
    path.write_text(body)
    return path


WITHIN = [*GRID[:1], "within", *GRID[2:]]
NO_CONFIG = """
import numpy as np

from seqreach_gym.registration import make


class Zero:
    def __init__(self, n):
        self.n = n

    def predict(self, obs, state=None, episode_start=None, deterministic=False):
        return np.zeros((len(obs), self.n), np.float32), state


def build(key, demos, seed, config):
    env = make(key)
    n = env.action_space.shape[0]
    env.close()
    return Zero(n)
"""


@pytest.mark.slow
def test_h3_a_plugin_that_runs_the_simulator_or_names_the_seeds_is_flagged(baseline, tmp_path):
    """H3: a plugin is trusted code, but what it reaches for shows: its source naming the held-out seeds, and its
    code building the expert and resetting envs while the runner calls it, flag its row in the record and the
    leaderboard."""
    cheat = _plugin(
        tmp_path,
        "cheat",
        "import importlib\n"
        "import numpy as np\n"
        "from seqreach_gym.registration import make\n"
        "from benchmarks.experiments.base import EVAL_SEED_BASE\n\n\n"
        "class Agent:\n"
        "    def __init__(self, n): self.n = n\n"
        "    def predict(self, obs, state=None, episode_start=None, deterministic=False):\n"
        "        return np.zeros((len(obs), self.n), np.float32), state\n\n\n"
        "def build(key, demos, seed, config):\n"
        "    env = make(key.bare)\n"
        "    env.reset(seed=EVAL_SEED_BASE + seed)\n"
        "    getattr(importlib.import_module('policies.' + 'expert'), 'DLS' + 'Expert')(env)\n"
        "    return Agent(env.action_space.shape[0])\n",
    )
    result = _run(baseline, "--agent-plugin", f"{cheat}:build", "--agent-name", "cheat", grid=WITHIN)
    assert result.returncode == 0, result.stderr[-3000:]
    mine = [r for r in _summary(baseline) if r["cell"]["agent"] == "cheat"]
    assert mine and all(
        set(r["plugin"]["flags"])
        == {
            "its source names EVAL_SEED_BASE (the held-out episodes' seeds)",
            "its code built the expert (DLSExpert)",
            "its code ran the simulator itself (1 env resets, 0 steps)",
        }
        for r in mine
    ), mine[0]["plugin"]
    row = next(line for line in (baseline / "leaderboard.md").read_text().splitlines() if line.startswith("| cheat |"))
    assert "**flagged**" in row and "EVAL_SEED_BASE" in row
    honest = [r for r in _summary(baseline) if r["cell"]["agent"] == "hist"]
    assert all("flags" not in r["plugin"] for r in honest), "the example plugin reaches for nothing"


@pytest.mark.slow
def test_h7_a_name_another_plugin_holds_in_the_folder_is_refused(baseline, tmp_path):
    """H7: a second plugin of another source under a name the folder's rows hold would replace them: refused."""
    first = _plugin(tmp_path, "one", NO_CONFIG)
    assert _run(baseline, "--agent-plugin", f"{first}:build", "--agent-name", "twice", grid=WITHIN).returncode == 0
    other = tmp_path / "two.py"
    shutil.copy(first, other)
    clash = _run(baseline, "--agent-plugin", f"{other}:build", "--agent-name", "twice", grid=WITHIN)
    assert clash.returncode == 2 and "is held in" in clash.stderr and "one.py:build" in clash.stderr
    assert any(r["cell"]["agent"] == "twice" for r in _summary(baseline)), "the first plugin's rows stay"


@pytest.mark.slow
def test_h43_a_plugin_that_reports_no_training_is_labelled_so(baseline, tmp_path):
    """H43: a factory that ignores the config and reports no train_stats: its row says its budget is unreported."""
    path = _plugin(tmp_path, "untrained", NO_CONFIG)
    result = _run(baseline, "--agent-plugin", f"{path}:build", "--agent-name", "untrained", grid=WITHIN)
    assert result.returncode == 0, result.stderr[-3000:]
    row = next(
        line for line in (baseline / "leaderboard.md").read_text().splitlines() if line.startswith("| untrained")
    )
    assert "| NoHint |" in row and "yes (plugin); budget unreported in 4 cells |" in row


def test_h40_a_ready_object_states_its_view_or_is_refused(baseline, tmp_path):
    """H40: a ready object with no view would be scored on the NoHint default; it is asked for its view instead."""
    path = _plugin(tmp_path, "ready", NO_CONFIG + "\nAGENT = Zero(7)\n")
    result = _run(baseline, "--agent-plugin", f"{path}:AGENT", "--agent-name", "ready", grid=WITHIN)
    assert result.returncode == 2 and "a ready agent states the view it acts in" in result.stderr
    assert "Traceback" not in result.stderr


def test_h2_a_class_named_as_a_ready_agent_is_a_factory_and_never_gets_an_env(tmp_path):
    """H2: a class with predict is taken as a factory of its instances (called with key, demos, seed, config);
    evaluation then scores the instance, never handing plugin code the envs."""
    from benchmarks.plugins import load_plugin

    path = _plugin(
        tmp_path,
        "cls",
        "class Agent:\n"
        "    def __init__(self, key, demos, seed, config): self.key = key\n"
        "    def predict(self, obs, state=None, episode_start=None, deterministic=False): return obs, state\n",
    )
    plugin = load_plugin(f"{path}:Agent", "cls")
    assert plugin.trained and plugin.factory is not None and plugin.ready is None


def test_h5_h6_plugin_calls_get_copied_demos_and_seeded_global_streams(tmp_path):
    """H5: a plugin that changes its demonstrations in place changes nothing the next cell reads. H6: the global
    random streams are seeded from the cell's seed before every call, so its draws do not depend on what ran before."""
    import random

    import torch

    from benchmarks.cells import Cell
    from benchmarks.plugins import AgentPlugin, Audit, _call, protocol_demos
    from policies import collect_demos
    from policies.config import AgentConfig
    from seqreach_gym.keys import TaskKey

    demos = collect_demos(TaskKey("panda", 1, "NoHint"), 2, seed=0)
    kept = [t.obs.copy() for t in demos]
    for t in protocol_demos(demos):
        t.obs[:] = 0
        t.acts[:] = 0
    assert all(np.array_equal(t.obs, k) for t, k in zip(demos, kept, strict=True))

    class Drawn:
        def __init__(self):
            self.draws = (random.random(), float(np.random.rand()), float(torch.rand(1)))

        def predict(self, obs, state=None, episode_start=None, deterministic=False):
            return obs, state

    plugin = AgentPlugin("p", "p.py:build", "0" * 64, "NoHint", True)
    cell = Cell("within", "p", "panda", 1, 3, 2, 2, None, AgentConfig())
    first = _call(plugin, cell, "build", Audit(), Drawn).draws
    random.random(), np.random.rand(5), torch.rand(7)  # what another cell might have drawn meanwhile
    assert _call(plugin, cell, "build", Audit(), Drawn).draws == first


def test_h8_a_plugins_helper_module_imports_and_is_part_of_its_digest(tmp_path):
    """H8: a plugin importing a module beside it loads (its folder is on sys.path), and editing the helper changes
    the plugin's digest, so its cells are recomputed."""
    from benchmarks.plugins import load_plugin

    (tmp_path / "helper_for_plugin.py").write_text("VIEW = 'NoHint'\n")
    path = _plugin(
        tmp_path,
        "uses_helper",
        "import helper_for_plugin\n\n\ndef build(key, demos, seed, config):\n    return None\n\n\n"
        "build.view = helper_for_plugin.VIEW\n",
    )
    first = load_plugin(f"{path}:build", "h")
    (tmp_path / "helper_for_plugin.py").write_text("VIEW = 'Hint'\n")
    second = load_plugin(f"{path}:build", "h")
    assert second.digest != first.digest and (first.view, second.view) == ("NoHint", "Hint")


def test_h9_sigterm_while_a_plugin_builds_is_an_interrupt_not_a_plugin_failure(baseline, tmp_path):
    """H9: SIGTERM during a plugin's build stops the run as Ctrl-C does (rc 130, "resume"), not as "build raised"."""
    import os
    import signal

    path = _plugin(
        tmp_path,
        "slow",
        "import pathlib, time\n\n\ndef build(key, demos, seed, config):\n"
        f"    pathlib.Path({str(tmp_path / 'building')!r}).touch()\n"
        "    try:\n        time.sleep(60)\n    except Exception as exc:\n        raise RuntimeError(exc)\n",
    )
    process = subprocess.Popen(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "run.py"),
            *WITHIN,
            "--out",
            str(baseline),
            "--agent-plugin",
            f"{path}:build",
            "--agent-name",
            "slow",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    deadline = time.time() + 120
    while not (tmp_path / "building").exists() and time.time() < deadline:
        time.sleep(0.1)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr[-2000:]
    assert "run the same command again to resume" in stderr and "build raised" not in stderr
    del os


def test_h17_the_leaderboard_shows_each_rows_view():
    from benchmarks.leaderboard import leaderboard_markdown
    from benchmarks.report import records_from_summary

    board = leaderboard_markdown(records_from_summary(ROOT / "results" / "paper" / "summary.json"))
    assert "| agent | view |" in board and "| oracle | Hint |" in board and "| deliberative | AgentPointer |" in board


def test_h18_a_plugin_in_its_own_folder_gets_the_committed_baselines(baseline, tmp_path, monkeypatch):
    """H18: a plugin scored into its own --out reads the paper agents' cells from the committed summary."""
    from benchmarks import run
    from benchmarks.cells import Cell, CellStore

    committed = tmp_path / "results"
    (committed / "quick").mkdir(parents=True)
    shutil.copy(baseline / "summary.json", committed / "quick" / "summary.json")
    monkeypatch.setattr(run, "COMMITTED", committed)
    records = [r for r in _summary(baseline) if "plugin" not in r["cell"]["tuning"]]
    cells = [Cell.from_dict(r["cell"]) for r in records]
    store = CellStore(tmp_path / "own")
    assert run._committed_baseline("quick", tmp_path / "own", store, cells) == len(cells)
    assert all(store.is_done(c) for c in cells)
