"""The shipped RL Zoo hyperparameter files: read as the Zoo reads them, and they train (the Zoo's own CLI included)."""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3.common.vec_env import VecNormalize

from policies import evaluate
from policies.recurrent import LSTMSequencePolicy
from policies.zoo import HYPERPARAMS, HyperparamsError, make_learner, read_entry

ROOT = Path(__file__).resolve().parents[1]


def test_every_shipped_file_has_an_entry_for_the_tasks_it_serves():
    for algo, key, name in (
        ("ppo", "SeqReach-ur10e-K3-Hint-v0", "ppo"),
        ("ppo", "SeqReach-panda-K2-NoHint-v0", "ppo_framestack"),
        ("ppo_lstm", "SeqReach-panda-K2-NoHint-v0", "ppo_lstm"),
        ("tqc", "SeqReach-kinova_gen3-K2-v0", "tqc"),
        ("sac", "SeqReach-panda-K2-v0", "sac"),
    ):
        entry = read_entry(algo, key, HYPERPARAMS / f"{name}.yml")
        assert entry.n_timesteps > 0 and entry.env_kwargs["reward_type"] in ("dense", "sparse"), entry
        assert entry.source == f"hyperparams/{name}.yml [default]"
    assert read_entry("ppo", "SeqReach-panda-K2-NoHint-v0", HYPERPARAMS / "ppo_framestack.yml").frame_stack == 4
    assert sorted(p.stem for p in HYPERPARAMS.glob("*.yml")) == ["ppo", "ppo_framestack", "ppo_lstm", "sac", "tqc"]


def test_bad_files_and_names_are_typed_errors(tmp_path):
    with pytest.raises(HyperparamsError, match="algo must be one of"):
        read_entry("dqn", "SeqReach-panda-K1-v0")
    with pytest.raises(HyperparamsError, match="not a readable"):
        read_entry("ppo", "SeqReach-panda-K1-v0", tmp_path / "missing.yml")
    listed = tmp_path / "listed.yml"
    listed.write_text("SeqReach-ur10e-K1-v0:\n  policy: MlpPolicy\n  n_timesteps: 10\n")
    with pytest.raises(HyperparamsError, match="no entry for SeqReach-panda-K1-v0 and no 'default'"):
        read_entry("ppo", "SeqReach-panda-K1-v0", listed)
    wrapped = tmp_path / "wrapped.yml"
    wrapped.write_text("default:\n  policy: MlpPolicy\n  n_timesteps: 10\n  env_wrapper: x.Y\n")
    with pytest.raises(HyperparamsError, match="env_wrapper"):
        read_entry("ppo", "SeqReach-panda-K1-v0", wrapped)


@pytest.mark.slow
def test_shipped_learners_build_as_the_zoo_would_and_train():
    ppo = make_learner("ppo", "SeqReach-panda-K1-Hint-v0", seed=0)
    assert isinstance(ppo.venv, VecNormalize) and ppo.venv.num_envs == 16 and ppo.model.n_steps == 128
    assert ppo.venv.venv.get_attr("reward_type") == ["dense"] * 16
    ppo.model.learn(2048)
    assert 0 <= evaluate(ppo, "SeqReach-panda-K1-Hint-v0", n_episodes=3, seed=7).success_rate <= 1
    recurrent = make_learner("ppo_lstm", "SeqReach-panda-K1-NoHint-v0", seed=0, n_steps=64, batch_size=64)
    assert isinstance(recurrent.model.policy, LSTMSequencePolicy) and recurrent.model.policy.hidden_size == 64
    recurrent.model.learn(256)
    tqc = make_learner("tqc", "SeqReach-panda-K1-v0", seed=0, learning_starts=100)
    assert tqc.model.replay_buffer_class.__name__ == "HerReplayBuffer" and tqc.model.gamma == 0.95
    tqc.model.learn(200)
    assert evaluate(tqc, "SeqReach-panda-K1-v0", n_episodes=2, seed=7, env_kwargs=tqc.entry.env_kwargs).n_episodes == 2


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("rl_zoo3") is None, reason="rl_zoo3 is installed --no-deps by .ci/run")
@pytest.mark.parametrize("algo", ["sac", "tqc"])
def test_the_rl_zoo_cli_trains_and_saves_with_the_shipped_file_at_k2(tmp_path, algo):
    """The shipped HER files through RL Zoo's CLI at K = 2: past learning_starts, so HER relabels (on the bare id's
    sparse reward, from the goals alone) and the learner updates."""
    command = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        algo,
        "--env",
        "SeqReach-panda-K2-v0",
        "--gym-packages",
        "seqreach_gym",
        "-conf",
        str(HYPERPARAMS / f"{algo}.yml"),
        "-n",
        "1200",
        "-f",
        str(tmp_path),
        "--seed",
        "0",
        "--eval-freq",
        "-1",
        "--num-threads",
        "1",
    ]
    result = subprocess.run(
        command, capture_output=True, text=True, cwd=ROOT, timeout=600, env={**os.environ, "PYTHONPATH": str(ROOT)}
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert list(tmp_path.glob(f"{algo}/SeqReach-panda-K2-v0_1/SeqReach-panda-K2-v0.zip"))


def test_a_learner_leaves_no_empty_sb3_folder_in_the_temporary_directory(tmp_path, monkeypatch):
    import tempfile

    from policies.zoo import make_learner

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)  # conftest points it into pytest's tmp; SB3 would use it
    learner = make_learner("ppo", "SeqReach-panda-K1-Hint-v0", seed=0, n_envs=2)
    learner.model.learn(64)
    assert not list(tmp_path.glob("SB3-*"))


def test_a_frame_stacked_learner_predicts_on_the_stack_it_trained_on():
    """frame_stack (the Zoo's VecFrameStack, after VecNormalize): predict keeps the last observations as its state,
    zeroed at an episode's start, so evaluate's policy sees what the training envs gave the model."""
    from stable_baselines3.common.vec_env import VecFrameStack

    from policies.zoo import make_learner

    learner = make_learner(
        "ppo",
        "SeqReach-panda-K2-NoHint-v0",
        seed=0,
        n_envs=2,
        frame_stack=4,
        normalize=False,
        n_steps=64,
        batch_size=64,
    )
    assert isinstance(learner.venv, VecFrameStack) and learner.normalizer is None
    stacked, state = learner.venv.reset(), None
    dim = stacked.shape[1] // 4
    starts, ends = np.ones(2, dtype=bool), 0
    rng = np.random.default_rng(0)
    for _ in range(200):  # through episode ends: the envs truncate at 180 steps
        _, state = learner.predict(stacked[:, -dim:], state=state, episode_start=starts)
        np.testing.assert_array_equal(state[0], stacked)
        stacked, _, dones, _ = learner.venv.step(rng.uniform(-1, 1, (2, 7)).astype(np.float32))
        starts, ends = dones, ends + int(dones.sum())
    assert ends == 2, "both envs crossed an episode end"
    with pytest.raises(HyperparamsError, match="frame_stack stacks flat observations"):
        make_learner("sac", "SeqReach-panda-K1-v0", seed=0, frame_stack=4)
    with pytest.raises(HyperparamsError, match="frame_stack must be an int >= 1"):
        make_learner("ppo", "SeqReach-panda-K1-NoHint-v0", seed=0, frame_stack=0)
