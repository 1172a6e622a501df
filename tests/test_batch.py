"""The batched step path: the same episodes, bit for bit, as ``gym.make`` envs stepped one by one."""

import numpy as np
import pytest

import policies.demos as demos_module
import policies.evaluation as evaluation
import wrappers.batch
from policies import AgentConfig, DeliberativeAgent, DLSExpert, evaluate, train_bc
from policies.demos import view_demos
from policies.evaluation import EpisodeBatch
from seqreach_gym import TaskKey, make
from seqreach_gym.batch import SeqReachBatch
from seqreach_gym.env import SeqReachEnv
from seqreach_gym.errors import InvalidActionError, InvalidArgumentError, ResetNeededError
from seqreach_gym.keys import ARM_VIEWS, TARGET_SAMPLINGS
from wrappers.batch import ViewBatch, batchable

VIEWS = (None, *ARM_VIEWS)


def _row(observation, i):
    return {k: v[i] for k, v in observation.items()} if isinstance(observation, dict) else observation[i]


def _assert_same_observation(expected, got):
    if isinstance(expected, dict):
        assert expected.keys() == got.keys()
        for name in expected:
            _assert_same_observation(expected[name], got[name])
        return
    assert got.dtype == expected.dtype and got.shape == expected.shape
    np.testing.assert_array_equal(got, expected)


def _assert_same_info(expected: dict, got: dict) -> None:
    assert expected.keys() == got.keys()
    for name, value in expected.items():
        assert type(got[name]) is type(value), name
        if isinstance(value, np.ndarray):
            _assert_same_observation(value, got[name])
        else:
            assert got[name] == value, name


def _play_both(key: TaskKey, n: int, steps: int, seed: int, **kwargs) -> dict:
    """Step ``n`` gym.make envs and one ViewBatch with the same (noisy expert) actions through resets; count events."""
    envs = [make(key, **kwargs) for _ in range(n)]
    batch = ViewBatch(key, n, **kwargs)
    seeds = [seed + i for i in range(n)]
    expected = [env.reset(seed=s) for env, s in zip(envs, seeds, strict=True)]
    observation, infos = batch.reset(seeds=seeds)
    for i in range(n):
        _assert_same_observation(expected[i][0], _row(observation, i))
        _assert_same_info(expected[i][1], infos[i])
    expert, rng = DLSExpert(EpisodeBatch(envs)), np.random.default_rng(seed)
    counts = {"advances": 0, "ends": 0}
    for _ in range(steps):
        actions, _ = expert.predict(None)
        actions = (actions + rng.normal(0, 0.3, actions.shape)).astype(np.float32)
        out = batch.step(actions)
        infos = out.info_dicts()
        for i, env in enumerate(envs):
            observation_i, reward, terminated, truncated, info = env.step(actions[i])
            _assert_same_observation(observation_i, _row(out.observation, i))
            assert (reward, terminated, truncated) == (out.reward[i], out.terminated[i], out.truncated[i])
            _assert_same_info(info, infos[i])
            counts["advances"] += info["subgoal_reached"]
            if terminated or truncated:
                counts["ends"] += 1
                fresh, fresh_info = env.reset()
                again, again_infos = batch.reset([i])
                _assert_same_observation(fresh, _row(again, 0))
                _assert_same_info(fresh_info, again_infos[0])
    return counts


@pytest.mark.parametrize("regime", TARGET_SAMPLINGS)
@pytest.mark.parametrize("view", VIEWS)
def test_batched_episodes_equal_gym_make_envs_bit_for_bit(view, regime):
    """Every view, both regimes, K = 1..3: observations, rewards, flags and infos, through subgoal advances
    and resets."""
    totals = {"advances": 0, "ends": 0}
    for depth in (1, 2, 3):
        counts = _play_both(TaskKey("panda", depth, view), 3, 160, seed=11 * depth, target_sampling=regime)
        totals = {k: totals[k] + counts[k] for k in totals}
    assert totals["advances"] > 0 and totals["ends"] > 0, totals


@pytest.mark.parametrize(
    "key, kwargs",
    [
        (TaskKey("kinova_gen3", 2, "AgentPointer"), {"pointer": "env"}),
        (TaskKey("ur10e", 2, "Token"), {"magnitude_edges": (0.05, 0.2)}),
        (TaskKey("sawyer", 2, "Latent"), {"temperature": 0.01}),
        (TaskKey("ur5e", 2, "Hint"), {"success_threshold": 0.08, "max_joint_delta": 0.03, "control_dt": 0.02}),
        (TaskKey("panda", 2), {"reward_type": "sparse"}),
        (TaskKey("panda", 3, "NoHint"), {"reward_type": "cumulative", "subgoal_bonus": 0.5}),
    ],
)
def test_batched_episodes_follow_the_view_and_env_arguments(key, kwargs):
    counts = _play_both(key, 2, 120, seed=3, **kwargs)
    assert counts["advances"] > 0


def test_evaluation_and_demos_give_the_per_env_paths_results(monkeypatch):
    """evaluate() and the demo stream on a ViewBatch give what their one loop gives on the same task's gym.make envs
    stepped one by one (EnvRows, each env a batch of one under its TimeLimit): outcomes and trajectories."""
    key = TaskKey("panda", 1, "AgentPointer")
    bare = demos_module.collect_demos(key.bare, 6, seed=0)
    agent = DeliberativeAgent(
        train_bc(key, view_demos(bare, key), seed=0, config=AgentConfig(n_epochs=5, min_gradient_steps=0))
    )
    cases = [
        (agent, key.with_depth(2), {}),
        (agent, key.with_depth(1), {"target_sampling": "workspace"}),
        (DLSExpert, TaskKey("ur10e", 2, "NoHint"), {}),
    ]
    for who, where, env_kwargs in cases:
        batched = evaluate(who, where, n_episodes=9, seed=500, env_kwargs=env_kwargs)
        with monkeypatch.context() as patch:
            patch.setattr(wrappers.batch, "batchable", lambda *_: False)
            assert isinstance(wrappers.batch.make_batch(where, 1, **env_kwargs), wrappers.batch.EnvRows)
            evaluation.ENV_POOL._free.clear()
            per_env = evaluate(who, where, n_episodes=9, seed=500, env_kwargs=env_kwargs)
            evaluation.ENV_POOL._free.clear()
        for field in ("success", "subgoals_reached", "lengths"):
            np.testing.assert_array_equal(getattr(batched, field), getattr(per_env, field))
    for where, env_kwargs in (
        (TaskKey("panda", 2), {}),
        (TaskKey("kinova_gen3", 2, "Hint"), {"target_sampling": "workspace"}),
    ):
        batched = demos_module.expert_episodes(where, 4, range(7), batch=3, **env_kwargs)
        with monkeypatch.context() as patch:
            patch.setattr(wrappers.batch, "batchable", lambda *_: False)
            per_env = demos_module.expert_episodes(where, 4, range(7), batch=3, **env_kwargs)
        for (a, success_a), (b, success_b) in zip(batched, per_env, strict=True):
            assert success_a == success_b and a.terminal == b.terminal and list(a.infos) == list(b.infos)
            np.testing.assert_array_equal(a.acts, b.acts)
            for name in a.obs.keys() if hasattr(a.obs, "keys") else [None]:
                got, want = (a.obs, b.obs) if name is None else (a.obs.get(name), b.obs.get(name))
                assert got.dtype == want.dtype
                np.testing.assert_array_equal(got, want)


def test_only_seqreach_tasks_and_gym_make_free_keywords_batch():
    assert batchable(TaskKey("panda", 2, "Hint")) and batchable(TaskKey("panda", 2), {"target_sampling": "workspace"})
    assert not batchable(TaskKey("go2", 2, "BaseFrame", "Goto"))
    assert not batchable(TaskKey("panda", 2, "Hint"), {"max_episode_steps": 50})
    with pytest.raises(InvalidArgumentError, match="cannot be stepped as a batch"):
        ViewBatch(TaskKey("go2", 2, "Hint", "Goto"), 2)
    with pytest.raises(InvalidArgumentError, match="n must be an int >= 1"):
        ViewBatch(TaskKey("panda", 1), 0)


def test_bad_steps_are_typed_errors_naming_the_problem():
    batch = SeqReachBatch([SeqReachEnv("panda", 1) for _ in range(3)])
    zeros = np.zeros((3, 7), np.float32)
    with pytest.raises(ResetNeededError, match="row 0 before the first reset"):
        batch.step(zeros)
    batch.reset(seeds=[0, 1, 2])
    with pytest.raises(InvalidActionError, match=r"shape \(3, 7\)"):
        batch.step(np.zeros((3, 6), np.float32))
    with pytest.raises(InvalidActionError, match="dtype"):
        batch.step(zeros.astype(str))
    bad = zeros.copy()
    bad[1, 2] = np.nan
    with pytest.raises(InvalidActionError, match=r"rows \[1\]"):
        batch.step(bad)
    with pytest.raises(InvalidArgumentError, match="distinct"):
        batch.step(zeros[:2], rows=[1, 1])
    with pytest.raises(InvalidArgumentError, match="in 0..2"):
        batch.step(zeros[:1], rows=[3])
    with pytest.raises(InvalidArgumentError, match="share one task"):
        SeqReachBatch([SeqReachEnv("panda", 1), SeqReachEnv("panda", 2)])
    batch.step(zeros * 0 + 5.0, rows=None)  # out-of-range actions are clipped, as env.step clips them
    env = batch.envs[0]
    for _ in range(env.max_episode_steps - 1):
        if env._episode_over:
            break
        batch.step(zeros[:1], rows=[0])
    assert env._episode_over and env.elapsed_steps == env.max_episode_steps
    with pytest.raises(ResetNeededError, match="row 0 after the episode ended"):
        batch.step(zeros[:1], rows=[0])


def test_a_copied_or_unpickled_env_steps_its_own_data_after_stepping():
    """An env's step keeps views into its MjData (and a batch of itself); a copy must step its own data, never the
    original's through views that came along, and give the same step."""
    import copy
    import pickle

    env = SeqReachEnv("panda", 2)
    env.reset(seed=3)
    action = np.full(7, 0.3, np.float32)
    env.step(action)
    copies = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    before = env.data.qpos.copy()
    stepped = [c.step(action)[0] for c in copies]
    np.testing.assert_array_equal(env.data.qpos, before)
    own = env.step(action)[0]
    for obs in stepped:
        for name in own:
            np.testing.assert_array_equal(obs[name], own[name])
