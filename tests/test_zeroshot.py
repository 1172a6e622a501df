"""Body-general skills on unseen arms (paper §4.6), and the zero line."""

import functools
import json
from pathlib import Path

import numpy as np
import pytest
from runs import SMALL, run_benchmark

from policies import AgentConfig, BCAgent, collect_demos, evaluate, load, save, train_bc
from policies.bodygeneral import AnalyticReachSkill, BodyGeneralAgent, train_graph_skill
from seqreach_gym import ARMS, SOURCE_ARMS, TaskKey
from seqreach_gym.arms import UNSEEN_ARMS
from seqreach_gym.errors import MorphologyMismatchError

ROOT = Path(__file__).resolve().parents[1]


@functools.cache
def small_graph_skill():
    demos = {arm: collect_demos(TaskKey(arm, 2, "AgentPointer"), 3, seed=0) for arm in ("panda", "ur10e")}
    return train_graph_skill(demos, seed=0, config=AgentConfig(n_epochs=2, min_gradient_steps=0), hidden=16, rounds=2)


@pytest.mark.parametrize("arm", list(ARMS))
def test_both_body_general_skills_run_an_episode_on_every_arm(arm):
    key = TaskKey(arm, 1, "AgentPointer")
    for skill in (AnalyticReachSkill(), small_graph_skill()):
        result = evaluate(BodyGeneralAgent(skill, key), key, n_episodes=1, seed=0)
        assert result.lengths[0] >= 1


def test_the_analytic_skill_reaches_unseen_arms_zero_shot():
    for arm in ("ur5e", "xarm7", "dynamixel_2r"):
        key = TaskKey(arm, 2, "AgentPointer")
        assert evaluate(BodyGeneralAgent(AnalyticReachSkill(), key), key, n_episodes=6, seed=0).success_rate >= 0.8


def test_one_learned_checkpoint_acts_on_arms_with_different_joint_counts(tmp_path):
    path = save(small_graph_skill(), tmp_path / "graph.safetensors")
    skill = load(path, kind="graph_skill")
    actions = {}
    for arm in ("dynamixel_2r", "so101", "z1", "xarm7"):  # 2, 5, 6 and 7 joints
        agent = BodyGeneralAgent(skill, TaskKey(arm, 1, "AgentPointer"))
        n = agent.n_joints
        obs = np.zeros(2 * n + 9, np.float32)
        obs[2 * n + 6 : 2 * n + 9] = (0.05, 0.0, 0.02)
        actions[arm] = agent.predict(obs)[0]
        assert actions[arm].shape == (n,) and np.all(np.abs(actions[arm]) <= 1)
    original = BodyGeneralAgent(small_graph_skill(), TaskKey("z1", 1, "AgentPointer"))
    np.testing.assert_array_equal(
        original.predict(np.zeros(21, np.float32))[0],
        BodyGeneralAgent(skill, TaskKey("z1", 1, "AgentPointer")).predict(np.zeros(21, np.float32))[0],
    )


def test_the_learned_skills_training_data_holds_no_unseen_arm(tmp_path):
    from benchmarks.cells import CellStore
    from benchmarks.experiments.base import make_cell
    from benchmarks.experiments.zeroshot import learned
    from benchmarks.profiles import Profile
    from benchmarks.runner import CellRunner

    asked = []

    class Spy(CellRunner):
        def demos(self, key, n, seed, regime="near_home"):
            asked.append(key.arm)
            return super().demos(key, n, seed, regime)

    config = AgentConfig(n_epochs=1, min_gradient_steps=0)
    profile = Profile(("zeroshot",), ("ur5e",), (1,), (0,), n_episodes=1, n_demos=2, config=config)
    built = learned(Spy(CellStore(tmp_path)), make_cell(profile, "zeroshot", "learned", "ur5e", 1, 0, 2), config)
    assert set(asked) == set(SOURCE_ARMS) and not set(asked) & set(UNSEEN_ARMS)
    assert set(built.agent.skill.source_arms) == set(SOURCE_ARMS)


def test_a_per_morphology_agent_on_an_unseen_arm_is_the_zero_line():
    name = TaskKey("panda", 1, "AgentPointer")
    agent = train_bc(name, collect_demos(name, 2, seed=0), seed=0, config=AgentConfig(n_epochs=1, min_gradient_steps=0))
    assert isinstance(agent, BCAgent)
    with pytest.raises(
        MorphologyMismatchError, match=r"'panda'.*dimensionally inapplicable to arm 'ur5e' \(7 joints against 6\)"
    ):
        evaluate(agent, TaskKey("ur5e", 1, "AgentPointer"), n_episodes=1, seed=0)
    with pytest.raises(MorphologyMismatchError, match="same joint count"):
        agent.check_serves(TaskKey("xarm7", 1, "AgentPointer"))


@pytest.mark.slow
def test_tiny_zeroshot_run_writes_its_table_and_figure(tmp_path):
    out = tmp_path / "zs"
    result = run_benchmark(
        out,
        *SMALL,  # its depths, seed, episodes, demos and budget; later flags win
        *("--experiments", "zeroshot", "--arms", "ur5e,z1"),
        timeout=900,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    tables = (out / "tables.md").read_text()
    assert "Zero-shot on unseen arms" in tables and "0.454" in tables and "| ur5e | 6 |" in tables
    assert "fig3a.png" in json.loads((out / "summary.json").read_text())["figures"]
