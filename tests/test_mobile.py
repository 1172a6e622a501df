"""The mobile-body tasks: quadruped and humanoid base navigation (Goto), walk-then-reach (WalkReach), the G1 arm."""

import json
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from runs import run_benchmark
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from sweep import sweep

from policies import evaluate
from policies.expert import EXPERTS
from seqreach_gym import TaskKey
from seqreach_gym.registration import base_env_ids, wrapped_env_ids
from wrappers import make_wrapped_env

ROOT = Path(__file__).resolve().parents[1]
MOBILE_IDS = [
    *base_env_ids("Goto"),
    *wrapped_env_ids("Goto"),
    *base_env_ids("WalkReach"),
    *wrapped_env_ids("WalkReach"),
]


@pytest.mark.parametrize("name", sweep(MOBILE_IDS))
def test_mobile_ids_pass_both_env_checkers(name):
    key = TaskKey.parse(name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*is different from the unwrapped version")
        warnings.filterwarnings("ignore", message=".*env.seed to get variables from other wrappers")
        env = (
            gym.make(name).unwrapped
            if key.view is None
            else make_wrapped_env(key.arm, key.depth, key.view, task=key.task)
        )
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True)


@pytest.mark.parametrize(
    "name",
    [
        "Goto-go2-K3-v0",
        "Goto-anymal_c-K2-BaseFrame-v0",
        "WalkReach-g1-v0",
        "WalkReach-g1-Composed-v0",
        "SeqReach-g1_right_arm-K2-v0",
    ],
)
def test_mobile_tasks_are_deterministic_under_a_seed(name):
    def episode(seed):
        env = gym.make(name)
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        frames = [np.concatenate([np.ravel(v) for v in (obs.values() if isinstance(obs, dict) else [obs])]).tobytes()]
        for _ in range(30):
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            frames.append(
                np.concatenate([np.ravel(v) for v in (obs.values() if isinstance(obs, dict) else [obs])]).tobytes()
            )
            if terminated or truncated:
                break
        return frames

    assert episode(4) == episode(4) and episode(4) != episode(5)


@pytest.mark.parametrize(
    "name", ["Goto-go2-K3-v0", "Goto-anymal_c-K2-v0", "Goto-g1-K4-v0", "WalkReach-g1-v0", "SeqReach-g1_right_arm-K2-v0"]
)
def test_experts_succeed_on_their_tasks(name):
    key = TaskKey.parse(name)
    assert evaluate(EXPERTS[key.task], key, n_episodes=10, seed=0).success_rate >= 0.9


def test_the_base_mover_integrates_the_commanded_body_frame_velocity():
    env = gym.make("Goto-go2-K1-v0").unwrapped
    env.reset(seed=0)
    x0, y0, yaw0 = env.mover.pose(env.data)
    for _ in range(25):  # one second forward at full speed
        env.step(np.array([1.0, 0.0, 0.0], np.float32))
    x1, y1, yaw1 = env.mover.pose(env.data)
    np.testing.assert_allclose([x1 - x0, y1 - y0], [0.5 * np.cos(yaw0), 0.5 * np.sin(yaw0)], atol=1e-9)
    assert yaw1 == pytest.approx(yaw0)
    legs = env.data.qpos[7:].copy()
    env.step(np.array([0.0, 0.0, 1.0], np.float32))
    np.testing.assert_array_equal(env.data.qpos[7:], legs)  # the legs hold their standing pose


def test_walkreach_body_frame_is_the_arm_tasks_frame():
    """The same arm joints give the same hand position in WalkReach's body frame and in the fixed-base arm task."""
    walk = gym.make("WalkReach-g1-v0").unwrapped
    walk.reset(seed=3)
    for _ in range(30):
        walk.step(np.array([1, 0.3, 0.5] + [0] * 7, np.float32))  # move and turn the base
    arm = gym.make("SeqReach-g1_right_arm-K1-v0").unwrapped
    arm.reset(seed=0)
    arm.data.qpos[arm.arm_model.qpos_adr] = walk.data.qpos[walk.arm_index.qpos_adr]
    import mujoco

    mujoco.mj_kinematics(arm.model, arm.data)
    np.testing.assert_allclose(walk.ee_body, arm.ee_pos, atol=1e-9)


def test_composed_agent_takes_no_composite_demonstration():
    """The code path of the composed agent's builder asks for no WalkReach demos at all."""
    from benchmarks.cells import CellStore
    from benchmarks.experiments.base import make_cell
    from benchmarks.experiments.composition import composed
    from benchmarks.profiles import Profile
    from benchmarks.runner import CellRunner
    from policies import AgentConfig

    asked = []

    class Spy(CellRunner):
        def demos(self, key, n, seed, regime="near_home"):
            asked.append(key)
            return super().demos(key, n, seed, regime)

    import tempfile

    profile = Profile(
        ("composition",),
        ("panda",),
        (1,),
        (0,),
        n_episodes=2,
        n_demos=2,
        config=AgentConfig(n_epochs=1, min_gradient_steps=0),
    )
    cell = make_cell(profile, "composition", "composed", "g1", 2, 0, 2)
    with tempfile.TemporaryDirectory() as folder:
        built = composed(Spy(CellStore(Path(folder))), cell, AgentConfig(n_epochs=1, min_gradient_steps=0))
    assert asked and all(key.task != "WalkReach" for key in asked), asked
    assert {key.task for key in asked} == {"Goto", "SeqReach"}
    assert built.extra["composite_demos"] == 0


@pytest.mark.slow
def test_tiny_composition_run_writes_its_table_and_figure(tmp_path):
    out = tmp_path / "comp"
    result = run_benchmark(
        out,
        "--experiments",
        "composition",
        "--seeds",
        "0",
        "--episodes",
        "2",
        "--demos",
        "2",
        "--epochs",
        "1",
        "--min-steps",
        "0",
        timeout=900,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    tables = (out / "tables.md").read_text()
    assert "Walk-then-reach on the Unitree G1" in tables and "0.983" in tables
    assert "fig3b.png" in json.loads((out / "summary.json").read_text())["figures"]
