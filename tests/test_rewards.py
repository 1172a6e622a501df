"""The task's rewards: finishing pays most under the default, and nothing the BC experiments compute reads them."""

import numpy as np
import pytest

from policies import DLSExpert, collect_demos, evaluate
from seqreach_gym import TaskKey, make
from seqreach_gym.env import REWARD_TYPES, SeqReachEnv
from seqreach_gym.errors import InvalidArgumentError

GAMMA = 0.99  # SB3's default discount


def _expert_actions(depth: int, seed: int) -> list[np.ndarray]:
    env = SeqReachEnv("panda", depth)
    env.reset(seed=seed)
    expert, actions, done = DLSExpert(env), [], False
    while not done:
        actions.append(expert.predict(None)[0])
        _, _, terminated, truncated, _ = env.step(actions[-1])
        done = terminated or truncated
    assert terminated, "the expert finishes"
    return actions


def _play(key: TaskKey, seed: int, actions: list[np.ndarray], reward_type: str) -> tuple[float, int]:
    """Discounted return and subgoals reached of ``actions`` from a seeded reset, then held still until the
    episode ends."""
    env = make(key, reward_type=reward_type)
    env.reset(seed=seed)
    still = np.zeros(env.action_space.shape, dtype=np.float32)
    total, discount, t, done = 0.0, 1.0, 0, False
    while not done:
        _, reward, terminated, truncated, info = env.step(actions[t] if t < len(actions) else still)
        total, discount, t, done = total + discount * reward, discount * GAMMA, t + 1, terminated or truncated
    return total, info["subgoals_reached"]


def _stalled(key: TaskKey, seed: int, actions: list[np.ndarray]) -> list[np.ndarray]:
    """The expert's actions cut just before its last reach, so that holding still never reaches the last target."""
    for cut in range(1, len(actions)):
        prefix = actions[:-cut]
        if _play(key, seed, prefix, "dense")[1] == key.depth - 1:
            return prefix
    raise AssertionError("no cut of the expert's episode stalls before the last target")


@pytest.mark.parametrize("view", [None, "Hint", "NoHint", "AgentPointer"])
def test_finishing_pays_more_than_stalling_just_short_of_the_last_target(view):
    """For K = 1..8 (the bare task; K = 2 and 5 through the views) an expert episode's discounted return exceeds the
    same episode stalled just short of its last target, under the dense and the sparse reward; under the cumulative
    reward of the first releases the stall pays more from K = 2 on, which is why it is not the default."""
    depths = range(1, 9) if view is None else (2, 5)
    for depth in depths:
        key, seed = TaskKey("panda", depth, view), 100 + depth
        actions = _expert_actions(depth, seed)
        stalled = _stalled(key, seed, actions)
        for reward_type in REWARD_TYPES:
            (finished, reached), (stall, stall_reached) = (
                _play(key, seed, actions, reward_type),
                _play(key, seed, stalled, reward_type),
            )
            assert reached == depth and stall_reached == depth - 1
            if reward_type == "cumulative" and depth >= 2:
                assert stall > finished, (depth, reward_type, finished, stall)
            else:
                assert finished > stall, (depth, reward_type, finished, stall)


def test_the_dense_return_is_the_bonus_per_reach_plus_the_distance_closed():
    env = SeqReachEnv("panda", 3)
    obs, _ = env.reset(seed=7)
    start, expert, total, done = obs["achieved_goal"].copy(), DLSExpert(env), 0.0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(expert.predict(None)[0])
        total += reward
        done = terminated or truncated
    assert terminated and info["reward_subgoal"] == env.subgoal_bonus
    assert (
        total > 3 * env.subgoal_bonus + np.linalg.norm(env.targets[0] - start) * 0.5
    )  # progress telescopes within subgoals


def test_bc_demos_and_evaluations_do_not_read_the_reward():
    """The BC experiments' inputs and outcomes are the same under every reward type (the committed numbers stand)."""
    key = TaskKey("kinova_gen3", 2)
    runs = {t: collect_demos(key, 4, seed=3, reward_type=t) for t in REWARD_TYPES}
    for other in REWARD_TYPES[1:]:
        for a, b in zip(runs[REWARD_TYPES[0]], runs[other], strict=True):
            assert all(np.array_equal(a.obs.get(k), b.obs.get(k)) for k in a.obs.keys())
            np.testing.assert_array_equal(a.acts, b.acts)
    outcomes = {
        t: evaluate(DLSExpert, key.with_view("NoHint"), n_episodes=6, seed=9, env_kwargs={"reward_type": t})
        for t in REWARD_TYPES
    }
    for other in REWARD_TYPES[1:]:
        np.testing.assert_array_equal(outcomes[REWARD_TYPES[0]].lengths, outcomes[other].lengths)


def test_an_unknown_reward_type_names_the_accepted_ones():
    with pytest.raises(InvalidArgumentError, match="'dense', 'sparse', 'cumulative'"):
        SeqReachEnv("panda", 1, reward_type="shaped")
