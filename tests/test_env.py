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
    env = SeqReachGoalEnv("kinova_gen3", 3, reward_type="dense")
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
    assert not terminated


def _her_transitions(reward_type: str, depth: int, seed: int) -> tuple:
    """A noisy expert's finished episode on the goal env as HER stores it: per step the achieved goal after it, the
    desired goal of the observation the action was taken from, the step's info and its reward."""
    from policies.expert import DLSExpert

    env = SeqReachGoalEnv("panda", depth, reward_type=reward_type)
    obs, _ = env.reset(seed=seed)
    expert, rng, seen, done = DLSExpert(env), np.random.default_rng(seed), [], False
    while not done:
        action = np.clip(expert.predict(obs)[0] + rng.normal(0, 0.2, 7), -1, 1).astype(np.float32)
        desired = obs["desired_goal"]
        obs, reward, terminated, truncated, info = env.step(action)
        seen.append((obs["achieved_goal"], desired, info, reward))
        done = terminated or truncated
    assert terminated, "the noisy expert finishes"
    return env, *(np.array(column) for column in zip(*seen, strict=True))


# What each reward type's compute_reward gives on HER's inputs: "exact" (the step reward) or "raises".
HER_READS = {
    ("sparse", False): "exact",
    ("sparse", True): "exact",
    ("cumulative", False): "exact",
    ("cumulative", True): "exact",
    ("dense", True): "exact",
    ("dense", False): "raises",
}


@pytest.mark.parametrize("depth", [1, 2, 3, 4])
@pytest.mark.parametrize("reward_type", REWARD_TYPES)
def test_compute_reward_on_her_inputs_is_the_step_reward_or_raises(reward_type, depth):
    """On the inputs SB3's HerReplayBuffer hands it (the achieved goal after each step, the goal the action was
    taken toward, batched; the step's infos with copy_info_dict, empty dicts without), compute_reward is the step
    reward bit for bit, or raises a typed error: never a silent default. From K = 2 only "sparse" relabels."""
    from seqreach_gym.errors import InvalidArgumentError

    env, achieved, desired, infos, rewards = _her_transitions(reward_type, depth, seed=depth)
    for copy_info_dict in (True, False):
        given = infos if copy_info_dict else np.array([{} for _ in infos])
        expected = HER_READS[reward_type, copy_info_dict] if depth == 1 or reward_type == "sparse" else "raises"
        if expected == "raises":
            with pytest.raises(InvalidArgumentError, match="reward_type='sparse'"):
                env.compute_reward(achieved, desired, given)
            continue
        np.testing.assert_array_equal(env.compute_reward(achieved, desired, given), rewards)
        for i in range(len(rewards)):  # one goal at a time (a dict), as a user calls it
            assert env.compute_reward(achieved[i], desired[i], given[i]) == rewards[i]


@pytest.mark.parametrize("depth", [2, 3])
def test_relabeled_sparse_rewards_follow_the_relabeled_goal(depth):
    """HER's 'future' goals (points the episode later reached) get 0 exactly where the achieved goal lies within
    the success radius of them: not a constant -1 (the defect of the completion-only sparse reward from K = 2)."""
    env, achieved, _, _, _ = _her_transitions("sparse", depth, seed=10 + depth)
    rng = np.random.default_rng(depth)
    picks = rng.integers(0, len(achieved), 2000)
    future = np.array([rng.integers(i, len(achieved)) for i in picks])
    relabeled = env.compute_reward(achieved[picks], achieved[future], [{} for _ in picks])
    within = np.linalg.norm(achieved[picks] - achieved[future], axis=-1) < env.success_threshold
    np.testing.assert_array_equal(relabeled, np.where(within, 0.0, -1.0))
    assert 0 < within.sum() < len(picks)


def test_sparse_pays_each_subgoal_and_is_the_bare_ids_default():
    """The bare ids' default reward is "sparse": 0 on the K steps that reach a subgoal, -1 on every other."""
    assert gym.make(env_id("panda", 3)).unwrapped.reward_type == "sparse"
    assert SeqReachEnv("panda", 3).reward_type == "dense", "the views' plain env keeps the dense default"
    _, _, _, infos, rewards = _her_transitions("sparse", 3, seed=0)
    reached = np.array([info["subgoal_reached"] for info in infos])
    assert reached.sum() == 3
    np.testing.assert_array_equal(rewards, np.where(reached, 0.0, -1.0))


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


def test_sb3_documented_her_recipe_runs_on_a_bare_id_and_relabels_per_goal():
    """SB3's HER recipe, as its documentation writes it, on a bare id's default reward at K = 2: it trains, and a
    sampled batch's relabeled rewards are 0 exactly where the achieved goal lies within reach of the relabeled one."""
    import torch as th
    from stable_baselines3 import SAC, HerReplayBuffer

    th.manual_seed(0)
    env = gym.make("SeqReach-panda-K2-v0")
    model = SAC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer, learning_starts=200, seed=0)
    model.learn(400)
    batch = model.replay_buffer.sample(2000)
    achieved = batch.next_observations["achieved_goal"].numpy()
    goal = batch.observations["desired_goal"].numpy()
    within = np.linalg.norm(achieved - goal, axis=-1) < env.unwrapped.success_threshold
    np.testing.assert_array_equal(batch.rewards.numpy().ravel(), np.where(within, 0.0, -1.0))
    assert within.any(), "HER's future goals include reachable ones"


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
