import gymnasium as gym
import mujoco
import numpy as np
import pytest

from seqreach_gym import SeqReachEnv, SeqReachGoalEnv, env_id
from seqreach_gym.env import REWARD_TYPES
from seqreach_gym.errors import InvalidActionError, InvalidDepthError, ModelNotFoundError, UnknownArmError


def _episode(env: gym.Env, seed: int, n_steps: int = 40) -> list[bytes]:
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    frames = [b"".join(v.tobytes() for v in obs.values())]
    for _ in range(n_steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        frames.append(b"".join(v.tobytes() for v in obs.values()) + np.float64(reward).tobytes())
        if terminated or truncated:
            break
    return frames


def test_same_seed_gives_byte_identical_episodes():
    a, b = gym.make(env_id("sawyer", 3)), gym.make(env_id("sawyer", 3))
    first = _episode(a, seed=7)
    assert first == _episode(b, seed=7)
    _episode(a, seed=8)
    assert first == _episode(a, seed=7), "reseeding one instance replays the episode"
    assert first != _episode(a, seed=9)


def test_reset_restores_full_physics_state():
    env = SeqReachEnv("panda", 2)
    fresh = SeqReachEnv("panda", 2)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS

    def state(e):
        out = np.empty(mujoco.mj_stateSize(e.model, spec))
        mujoco.mj_getState(e.model, e.data, out, spec)
        return out

    env.reset(seed=3)
    for _ in range(30):
        env.step(np.ones(7, dtype=np.float32))
    env.reset(seed=5)
    fresh.reset(seed=5)
    np.testing.assert_array_equal(state(env), state(fresh))
    np.testing.assert_array_equal(env.data.ctrl, fresh.data.ctrl)
    np.testing.assert_array_equal(env.targets, fresh.targets)


def test_observation_layout_and_subgoal_advance():
    env = SeqReachGoalEnv("kinova_gen3", 3)
    obs, info = env.reset(seed=0)
    n = env.arm_model.n_joints
    np.testing.assert_array_equal(obs["observation"][2 * n :], obs["achieved_goal"])
    np.testing.assert_array_equal(obs["targets"].reshape(3, 3)[0], obs["desired_goal"])
    # Teleport the end effector onto the active target by solving for it with the expert.
    from policies.expert import DLSExpert

    expert = DLSExpert(env)
    for _ in range(200):
        obs, reward, terminated, truncated, info = env.step(expert.predict(obs)[0])
        if info["subgoal_reached"]:
            break
    assert info["subgoals_reached"] == 1 and info["active_index"] == 1
    assert obs["active_index"][0] == 1
    np.testing.assert_array_equal(obs["desired_goal"], env.targets[1])
    assert info["reward_subgoal"] == env.subgoal_bonus
    assert reward == info["reward_progress"] + info["reward_subgoal"]
    assert reward == env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
    assert not terminated


@pytest.mark.parametrize("reward_type", REWARD_TYPES)
def test_compute_reward_matches_step_reward_and_batches(reward_type):
    """For the step's own goals compute_reward is the step reward, bit for bit, advances and the last reach included;
    a batch of infos gives each one's reward."""
    from policies.expert import DLSExpert

    assert isinstance(gym.make(env_id("panda", 1)).unwrapped, SeqReachGoalEnv)
    rng = np.random.default_rng(0)
    for depth in (1, 2):
        env, seen = SeqReachGoalEnv("panda", depth, reward_type=reward_type), []
        obs, _ = env.reset(seed=depth)
        expert, done = DLSExpert(env), False
        while not done:
            action = np.clip(expert.predict(obs)[0] + rng.normal(0, 0.2, 7), -1, 1).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            assert reward == env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
            seen.append((obs["achieved_goal"], obs["desired_goal"], info, reward))
            done = terminated or truncated
        assert terminated, "the noisy expert finishes"
        achieved, desired, infos, rewards = (np.array(column) for column in zip(*seen, strict=True))
        np.testing.assert_array_equal(env.compute_reward(achieved, desired, infos), rewards)
    if reward_type == "cumulative":
        batch = env.compute_reward(
            np.zeros((5, 3)), np.zeros((5, 3)), np.array([{"subgoals_reached": k} for k in range(5)])
        )
        np.testing.assert_array_equal(batch, np.arange(5.0))


def test_truncates_at_90_steps_per_subgoal():
    env = SeqReachEnv("ur10e", 2)
    env.reset(seed=0)
    for step in range(1, 181):
        _, _, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
        assert not terminated
        assert truncated == (step == 180)
    assert not info["is_success"]


def test_rgb_array_render_draws_targets():
    env = gym.make(env_id("panda", 3), render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 480, 3) and frame.dtype == np.uint8
    # the active target is drawn red: some pixels are strongly red
    red = (frame[..., 0] > 150) & (frame[..., 1] < 80) & (frame[..., 2] < 80)
    assert red.sum() > 20
    env.close()


@pytest.mark.parametrize("depth", [0, -1, 2.0, "3", True, None])
def test_bad_depth(depth):
    with pytest.raises(InvalidDepthError, match="int >= 1"):
        SeqReachEnv("panda", depth)


def test_any_depth_kwarg():
    env = gym.make("SeqReach-panda-v0", depth=6)
    obs, _ = env.reset(seed=0)
    assert obs["targets"].shape == (18,) and env.unwrapped.max_episode_steps == 540


def test_unknown_arm():
    with pytest.raises(UnknownArmError, match="known arms: .*ur10e"):
        SeqReachEnv("ur11", 1)


@pytest.mark.parametrize(
    "action, message",
    [
        (np.zeros(6, dtype=np.float32), "shape"),
        (np.zeros((1, 7), dtype=np.float32), "shape"),
        (np.array(["a"] * 7), "dtype"),
        (np.array([np.nan] + [0.0] * 6, dtype=np.float32), "finite"),
        (np.array([np.inf] + [0.0] * 6), "finite"),
    ],
)
def test_bad_actions(action, message):
    env = SeqReachEnv("panda", 1)
    env.reset(seed=0)
    before = env.data.qpos.copy()
    with pytest.raises(InvalidActionError, match=message):
        env.step(action)
    np.testing.assert_array_equal(env.data.qpos, before)


def test_missing_model_says_how_to_get_it(monkeypatch, tmp_path):
    from seqreach_gym import models

    monkeypatch.setenv("MENAGERIE_ROOT", str(tmp_path))
    models.load_arm_model.cache_clear()
    try:
        with pytest.raises(ModelNotFoundError, match="MENAGERIE_ROOT"):
            models.load_arm_model("panda")
    finally:
        models.load_arm_model.cache_clear()


@pytest.mark.parametrize("reward_type, copy_info_dict", [("sparse", False), ("dense", True), ("dense", False)])
def test_sb3_her_learns_on_the_goal_env(reward_type, copy_info_dict):
    """HER relabels with compute_reward: the sparse reward from the goals alone, the dense one from the kept infos;
    the dense one without infos says what to pass."""
    from stable_baselines3 import SAC, HerReplayBuffer

    from seqreach_gym.errors import InvalidArgumentError

    env = gym.make(env_id("panda", 1), reward_type=reward_type)
    model = SAC(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={
            "n_sampled_goal": 4,
            "goal_selection_strategy": "future",
            "copy_info_dict": copy_info_dict,
        },
        learning_starts=100,  # HER samples only from finished episodes (at most 90 steps at K=1)
        batch_size=32,
        policy_kwargs={"net_arch": [32, 32]},
        seed=0,
    )
    if reward_type == "dense" and not copy_info_dict:
        with pytest.raises(InvalidArgumentError, match="copy_info_dict"):
            model.learn(200)
        return
    model.learn(200)
    assert model.replay_buffer.size() == 200
