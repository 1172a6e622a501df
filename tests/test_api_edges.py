"""The public API at its edges: vector envs, batches, rewards, episode settings, RL Zoo files, demos of another arm.

Each test names the defect it holds (issue 47's H numbers) in its docstring.
"""

import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from policies import AgentConfig, collect_demos, make_vec_env, train_bc
from seqreach_gym import TaskKey, compat
from seqreach_gym.errors import DemoMismatchError, InvalidArgumentError, InvalidDepthError, RegisteredDepthError

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("seed", ["0", [1, 2], -1, True, 1.5])
def test_h19_make_vec_env_checks_its_seed_as_evaluate_does(seed):
    """H19: a seed is an int >= 0 (NumPy's included), never a string, a list, a bool or a negative number."""
    with pytest.raises(InvalidArgumentError, match="seed must be an int >= 0"):
        make_vec_env("SeqReach-panda-K1-v0", 2, seed=seed)


def test_h19_a_numpy_seed_is_a_seed():
    venv = make_vec_env("SeqReach-panda-K1-v0", 2, seed=np.int64(3))
    first = venv.reset()
    again = make_vec_env("SeqReach-panda-K1-v0", 2, seed=3).reset()
    np.testing.assert_array_equal(first["observation"], again["observation"])


def test_h20_set_attr_validates_and_keeps_one_reward_for_steps_and_compute_reward():
    """H20: a bad reward type is refused; a good one reaches the batch's steps and compute_reward alike; a setting
    the rows share cannot be set on some of them, and one fixed when the envs are made cannot be set at all."""
    venv = make_vec_env("SeqReach-panda-K2-v0", 2, seed=0)
    with pytest.raises(InvalidArgumentError, match="reward_type must be one of"):
        venv.set_attr("reward_type", "bogus")
    with pytest.raises(InvalidArgumentError, match="set on all of them"):
        venv.set_attr("reward_type", "sparse", indices=[0])
    with pytest.raises(InvalidArgumentError, match="fixed when the envs are made"):
        venv.set_attr("success_threshold", 0.1)
    env = venv.venv.envs[0]  # under VecMonitor
    venv.set_attr("reward_type", "dense")
    desired = venv.reset()["desired_goal"]
    observation, reward, _, infos = venv.step(np.zeros((2, 7), np.float32))
    assert "reward_progress" in infos[0] and "reward_sparse" not in infos[0]
    with pytest.raises(InvalidArgumentError, match="cannot relabel reward_type='dense' at K = 2"):
        env.compute_reward(observation["achieved_goal"], desired, np.array(infos))
    venv.set_attr("reward_type", "sparse")
    desired = venv.reset()["desired_goal"]
    observation, reward, _, infos = venv.step(np.zeros((2, 7), np.float32))
    relabeled = env.compute_reward(observation["achieved_goal"], desired, np.array(infos))
    np.testing.assert_array_equal(reward, relabeled.astype(np.float32))
    assert set(reward.tolist()) == {-1.0}


def test_h21_a_batch_refuses_one_env_in_two_rows_and_rows_that_are_not_ints():
    from seqreach_gym.batch import SeqReachBatch
    from seqreach_gym.env import SeqReachEnv

    env = SeqReachEnv("panda", 1)
    with pytest.raises(InvalidArgumentError, match="one env per row"):
        SeqReachBatch([env, env])
    batch = SeqReachBatch([env, SeqReachEnv("panda", 1)])
    batch.reset(seeds=[0, 1])
    with pytest.raises(InvalidArgumentError, match="rows must be ints"):
        batch.step(np.zeros((1, 7)), rows=[0.7])


def test_h22_compute_reward_and_terminated_read_their_arguments_in_any_batch_shape():
    """H22: SB3 may hand infos as a 2-D object array; terminated is computed from the infos' counts, batched."""
    env = gym.make("SeqReach-panda-K2-v0").unwrapped
    goals = np.zeros((3, 3))
    info = {"subgoals_reached": 2, "subgoal_reached": 1, "previous_achieved_goal": np.zeros(3)}
    infos = np.array([info] * 3, dtype=object).reshape(3, 1)
    np.testing.assert_array_equal(env.compute_reward(goals, goals, infos), [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(env.compute_terminated(goals, goals, infos), [True, True, True])
    first = dict(info, subgoals_reached=1)
    assert env.compute_terminated(goals[0], goals[0], first) is False, "reaching the first of two ends nothing"
    with pytest.raises(InvalidArgumentError, match="info must be a dict or an array of dicts"):
        env.compute_reward(goals, goals, np.array([[1], [2], [3]]))
    with pytest.raises(InvalidArgumentError, match="lack 'subgoals_reached'"):
        env.compute_terminated(goals[0], goals[0], {})


@pytest.mark.parametrize("steps", [0, -3, "7", 2.5, True])
def test_h23_gym_make_refuses_a_time_limit_that_is_not_a_positive_int(steps):
    if compat.GYMNASIUM_1 and not isinstance(steps, bool):
        with pytest.raises((TypeError, ValueError), match="max_episode_steps"):  # 1.x's TimeLimit refuses it itself
            gym.make("SeqReach-panda-K1-Hint-v0", max_episode_steps=steps)
        return
    env = gym.make("SeqReach-panda-K1-Hint-v0", max_episode_steps=steps)
    with pytest.raises(InvalidArgumentError, match="max_episode_steps must be an int >= 1"):
        env.reset(seed=0)


def test_h23_a_positive_time_limit_still_truncates_there():
    env = gym.make("SeqReach-panda-K1-v0", max_episode_steps=3)
    env.reset(seed=0)
    truncated = [env.step(np.zeros(7, np.float32))[3] for _ in range(3)]
    assert truncated == [False, False, True]


def test_h24_depth_free_ids_take_depth_everywhere_gym_make_does():
    """H24: make_vec_env, seqreach_gym.make and collect_demos read a depth-free id with depth= as gym.make does; a
    depth-specific id with another depth is a RegisteredDepthError, not a raw TypeError."""
    import seqreach_gym

    assert make_vec_env("SeqReach-panda-NoHint-v0", 2, depth=3).observation_space.shape == (26,)
    assert seqreach_gym.make("SeqReach-panda-NoHint-v0", depth=3).unwrapped.depth == 3
    assert len(collect_demos("SeqReach-panda-NoHint-v0", 1, seed=0, depth=2)[0].obs[0]) == 23
    with pytest.raises(RegisteredDepthError, match="depth-free id SeqReach-panda-v0"):
        make_vec_env("SeqReach-panda-K1-v0", 2, depth=3)
    with pytest.raises(InvalidDepthError):
        make_vec_env("SeqReach-panda-NoHint-v0", 2)
    assert make_vec_env("SeqReach-panda-K2-v0", 2, depth=2).num_envs == 2, "the same depth is no contradiction"


@pytest.mark.parametrize(
    "content, message",
    [
        (b"\xff\xfe\x00binary", "not a readable hyperparameter file"),
        (b"default: 5\n", "an entry maps the Zoo's keys to values"),
        (b"default:\n  policy: MlpPolicy\n  n_timesteps: 10\n  env_kwargs: [1, 2]\n", "env_kwargs maps"),
        (b"default:\n  policy: no.such.Policy\n  n_timesteps: 10\n", "policy 'no.such.Policy' cannot be imported"),
        (
            b"default:\n  policy: MlpPolicy\n  n_timesteps: 10\n"
            b'  policy_kwargs: "().__class__.__base__.__subclasses__()"\n',
            "policy_kwargs: cannot read",
        ),
    ],
)
def test_h25_h26_a_bad_hyperparameter_file_is_a_hyperparams_error_and_never_runs_code(tmp_path, content, message):
    from policies.zoo import HyperparamsError, make_learner

    path = tmp_path / "bad.yml"
    path.write_bytes(content)
    with pytest.raises(HyperparamsError, match=message):
        make_learner("ppo", "SeqReach-panda-K1-Hint-v0", seed=0, path=path)


def test_h26_zoo_expressions_are_read_not_run():
    from torch import nn

    from policies.zoo import _evaluated

    assert _evaluated("dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-2)", "p") == {
        "net_arch": [64, 64],
        "activation_fn": nn.Tanh,
        "log_std_init": -2,
    }


def test_h27_the_wheel_carries_the_hyperparameter_files(tmp_path):
    """H27: the shipped RL Zoo files are package data, so an installed wheel reads them."""
    import zipfile

    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            str(ROOT),
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    (wheel,) = tmp_path.glob("*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for algo in ("ppo", "ppo_lstm", "sac", "tqc"):
        assert f"policies/hyperparams/{algo}.yml" in names
    assert (ROOT / "hyperparams" / "ppo.yml").read_bytes() == (
        ROOT / "policies" / "hyperparams" / "ppo.yml"
    ).read_bytes()


def test_h28_demos_of_another_arm_with_as_many_joints_are_refused():
    """H28: kinova_gen3's demos have panda's shapes (7 joints); their bodies differ, and train_bc says so."""
    config = AgentConfig(n_epochs=1, min_gradient_steps=0)
    demos = collect_demos(TaskKey("kinova_gen3", 1, "NoHint"), 2, seed=0)
    with pytest.raises(DemoMismatchError, match="is not of panda"):
        train_bc(TaskKey("panda", 1, "NoHint"), demos, seed=0, config=config)
    train_bc(TaskKey("kinova_gen3", 1, "NoHint"), demos, seed=0, config=config)


@pytest.mark.parametrize("arm", ["panda", "kinova_gen3", "sawyer", "kuka_iiwa_14", "ur10e", "franka_fr3", "xarm7"])
@pytest.mark.parametrize("view", ["NoHint", "AgentPointer", "Token"])
def test_h28_every_arms_own_demos_pass_the_body_check(arm, view):
    from policies.bc import check_demos_body
    from seqreach_gym.registration import make

    key = TaskKey(arm, 1, view)
    check_demos_body(key, collect_demos(key, 2, seed=1, target_sampling="workspace"), make(key))


def test_h38_the_rl_constructors_run_torch_on_one_thread_and_the_vec_env_warns_otherwise():
    """H38: env-bound RL at torch's default threads is several times slower; the constructors set one thread, and
    an SB3 learner started at more on our vector env is warned once."""
    import torch
    from stable_baselines3 import PPO

    import policies.compute as compute
    from policies import recurrent_ppo
    from policies.zoo import make_learner

    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        make_learner("ppo", "SeqReach-panda-K1-Hint-v0", seed=0)
        assert torch.get_num_threads() == 1
        torch.set_num_threads(2)
        recurrent_ppo(
            make_vec_env("SeqReach-panda-K1-NoHint-v0", 2, seed=0), n_steps=8, batch_size=8, torch_threads=None
        )
        assert torch.get_num_threads() == 2, "torch_threads=None leaves the process's setting"
        compute._warned = False
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            PPO("MlpPolicy", make_vec_env("SeqReach-panda-K1-Hint-v0", 2, seed=0), n_steps=8, batch_size=8).learn(16)
        assert any("torch runs 2 threads" in str(w.message) for w in caught)
    finally:
        torch.set_num_threads(before)
