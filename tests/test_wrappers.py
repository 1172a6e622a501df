import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from sweep import sweep

from policies.demos import collect_demos
from policies.expert import DLSExpert
from seqreach_gym import ARMS, REGISTERED_DEPTHS, SOURCE_ARMS, SeqReachEnv, TaskKey, env_id, wrapped_env_ids
from seqreach_gym.errors import CodebookError, PlanMismatchError, UnknownWrapperError
from seqreach_gym.keys import ARM_VIEWS
from wrappers import PLAN_VIEWS, WRAPPER_SPECS, WRAPPERS, PlanObservation, get_wrapper_class, make_wrapped_env
from wrappers.coding import TOKEN_DIRECTIONS, decode_token, encode_token, token_index
from wrappers.plan import ReachPlan
from wrappers.skill import AgentPointerObservation, LatentObservation, TokenObservation


def test_wrapped_ids_are_arms_times_depths_times_wrappers():
    expected = {f"SeqReach-{a}-K{k}-{w}-v0" for a in ARMS for k in REGISTERED_DEPTHS for w in ARM_VIEWS}
    registered = {i for i in gym.registry if i.startswith("SeqReach-") and i.count("-") == 4}
    registered = {i for i in registered if TaskKey.parse(i).depth in REGISTERED_DEPTHS}  # not ids made on demand
    assert registered == expected == set(wrapped_env_ids())
    assert set(ARM_VIEWS) == {"Hint", "NoHint", "AgentPointer", "Token", "Latent", "HintNoTargets", "NoHintOffsets"}
    assert set(WRAPPERS) == set(ARM_VIEWS) | {"BaseFrame", "Composed", "Monolith"}


@pytest.mark.parametrize("name", sweep(wrapped_env_ids()))
def test_wrapped_env_checkers_pass(name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # The two warnings Gymnasium 0.29's checker gives any wrapper for being one: that it
        # is not the unwrapped env, and its own probe of a deprecated ``env.seed`` attribute.
        warnings.filterwarnings("ignore", message=".*is different from the unwrapped version")
        warnings.filterwarnings("ignore", message=".*env.seed to get variables from other wrappers")
        key = TaskKey.parse(name)
        env = make_wrapped_env(key.arm, key.depth, key.view)  # the agent wrapper itself, on the bare env
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True)


def _agent_wrapper(env: gym.Env) -> gym.Wrapper:
    """The agent-view wrapper inside a ``gym.make`` stack (below TimeLimit, OrderEnforcing, the checker)."""
    classes = tuple(spec.wrapper_class for spec in WRAPPER_SPECS.values())
    while not isinstance(env, classes):
        env = env.env
    return env


def _layout_and_obs(name: str, seed: int = 0):
    env = gym.make(name)
    obs, info = env.reset(seed=seed)
    return env, env.get_wrapper_attr("layout"), obs, info


@pytest.mark.parametrize("depth", [1, 3])
def test_layouts_match_documented_slices(depth):
    n = 7
    sizes = {
        "Hint": 2 * n + 3 + 3 * depth + 4,
        "NoHint": 2 * n + 3 + 3 * depth,
        "AgentPointer": 2 * n + 9,
        "Token": 2 * n + 3 + 78,
        "Latent": 2 * n + 3 + 8,
        "HintNoTargets": 2 * n + 3 + 4,
    }
    bare = SeqReachEnv("panda", depth)
    raw, _ = bare.reset(seed=4)
    for wrapper, size in sizes.items():
        env, layout, obs, _ = _layout_and_obs(env_id("panda", depth, wrapper), seed=4)
        assert obs.shape == (size,) == env.observation_space.shape and layout.size == size
        assert obs.dtype == np.float32
        np.testing.assert_allclose(obs[layout["qpos"]], raw["observation"][:n], rtol=1e-6)
        np.testing.assert_allclose(obs[layout["ee_pos"]], raw["achieved_goal"], rtol=1e-6)
        if "targets" in layout.names:
            np.testing.assert_allclose(obs[layout["targets"]], raw["targets"], rtol=1e-6)
        if "active_error" in layout.names:
            np.testing.assert_allclose(
                obs[layout["active_error"]], raw["desired_goal"] - raw["achieved_goal"], rtol=1e-5
            )
        if "subgoal_index" in layout.names:
            assert obs[layout["subgoal_index"]][0] == 0.0


def test_nohint_aliases_states_that_differ_only_in_progress():
    env = gym.make(env_id("kinova_gen3", 3, "NoHint"))
    hint = gym.make(env_id("kinova_gen3", 3, "Hint"))
    for e in (env, hint):
        e.reset(seed=2)
    views = []
    for e in (env, hint):
        wrapper = _agent_wrapper(e)
        raw = e.unwrapped._get_obs()
        advanced = dict(raw, active_index=np.array([1]), desired_goal=e.unwrapped.targets[1].copy())
        views.append((wrapper.observation(raw), wrapper.observation(advanced)))
    np.testing.assert_array_equal(views[0][0], views[0][1])
    assert not np.array_equal(views[1][0], views[1][1]), "the Hint view does reveal progress"


@pytest.mark.parametrize("depth", [1, 3])
def test_nohint_offsets_are_each_target_minus_the_end_effector_on_every_step_and_read_no_progress(depth):
    env = gym.make(env_id("panda", depth, "NoHintOffsets"))
    tampered = gym.make(env_id("panda", depth, "NoHintOffsets"))
    layout = env.get_wrapper_attr("layout")
    obs, _ = env.reset(seed=3)
    other, _ = tampered.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(60):
        targets, ee = obs[layout["targets"]].reshape(depth, 3), obs[layout["ee_pos"]]
        np.testing.assert_allclose(obs[layout["target_offsets"]].reshape(depth, 3), targets - ee, atol=1e-6)
        np.testing.assert_array_equal(obs, other)  # the env's progress state never reaches the view
        np.testing.assert_array_equal(obs[: layout["target_offsets"].start], _nohint(env))
        tampered.unwrapped.active_index = depth - 1  # the env now claims the last subgoal is active
        action = rng.uniform(-1, 1, 7).astype(np.float32)
        obs, _, terminated, truncated, _ = env.step(action)
        other, *_ = tampered.step(action)
        if terminated or truncated:
            break


def _nohint(env):
    """The NoHint view of ``env``'s state: NoHintOffsets is it, then the offsets."""
    view = _agent_wrapper(gym.make(env.spec.id.replace("NoHintOffsets", "NoHint")))
    return view.observation(env.unwrapped._get_obs())


@pytest.mark.parametrize("view", [v for v in PLAN_VIEWS if v in ARM_VIEWS])
def test_plan_pointer_ignores_the_envs_progress_state(view):
    """Tampering with the env's active index and desired goal moves neither the agent's pointer nor its view."""
    honest, tampered = gym.make(env_id("panda", 3, view)), gym.make(env_id("panda", 3, view))
    obs_a, info_a = honest.reset(seed=5)
    obs_b, info_b = tampered.reset(seed=5)
    bare = tampered.unwrapped
    rng = np.random.default_rng(0)
    for _ in range(40):
        # The env now claims two subgoals reached, so the last is active (its step derives the active index from the
        # count, and desired_goal follows it).
        bare.subgoals_reached, bare.active_index = 2, 2
        action = rng.uniform(-1, 1, 7).astype(np.float32)
        obs_a, _, _, _, info_a = honest.step(action)
        obs_b, _, _, _, info_b = tampered.step(action)
        assert info_b["active_index"] == 2 != info_a["active_index"]
        assert info_b["agent_pointer"] == info_a["agent_pointer"] == honest.unwrapped.active_index
        np.testing.assert_array_equal(obs_a, obs_b)


def test_plan_driven_is_read_off_the_wrapper_class():
    assert PLAN_VIEWS == ("AgentPointer", "Token", "Latent", "BaseFrame")
    for spec in WRAPPER_SPECS.values():
        assert spec.plan_driven == issubclass(spec.wrapper_class, PlanObservation)


def test_token_rows_are_one_hots_with_the_offsets_direction():
    rng = np.random.default_rng(0)
    for offset in rng.normal(size=(200, 3)) * 0.2:
        one_hot = encode_token(offset)
        assert one_hot.shape == (78,) and one_hot.sum() == 1.0 and set(np.unique(one_hot)) == {0.0, 1.0}
        direction, magnitude = decode_token(int(np.argmax(one_hot)))
        cosines = TOKEN_DIRECTIONS @ (offset / np.linalg.norm(offset))
        assert direction @ (offset / np.linalg.norm(offset)) == pytest.approx(cosines.max())
        assert magnitude == int(np.linalg.norm(offset) >= 0.1) + int(np.linalg.norm(offset) >= 0.25)
    assert token_index(np.array([0.0, 0.0, 0.05])) == token_index(np.array([0.0, 0.0, 0.09]))


def test_tokens_decode_to_their_direction_times_their_bins_length():
    from wrappers.coding import decode_token_offset, token_lengths

    assert token_lengths() == pytest.approx((0.05, 0.175, 0.25))  # midpoints of [0, .1), [.1, .25); the top bin's edge
    for offset, length in (
        (np.array([0.0, 0.0, 0.03]), 0.05),
        (np.array([0.2, 0.0, 0.0]), 0.175),
        (np.array([-0.4, -0.4, 0.0]), 0.25),
    ):
        decoded = decode_token_offset(token_index(offset))
        assert np.linalg.norm(decoded) == pytest.approx(length)
        assert decoded @ offset / np.linalg.norm(decoded) / np.linalg.norm(offset) == pytest.approx(1.0)


def test_latent_codes_decode_to_their_centroid_mean():
    from wrappers.coding import LatentCodebook

    centroids = np.arange(24.0).reshape(8, 3) / 100
    codebook = LatentCodebook(centroids, 1e-4)
    np.testing.assert_allclose(codebook.decode(np.eye(8)), centroids)
    np.testing.assert_allclose(codebook.decode(codebook.encode(centroids[3])), centroids[3], atol=1e-9)
    np.testing.assert_allclose(codebook.decode(np.full(8, 1 / 8)), centroids.mean(axis=0))


def test_latent_codes_are_deterministic_probability_vectors():
    env, layout, obs, _ = _layout_and_obs(env_id("sawyer", 2, "Latent"), seed=1)
    again = gym.make(env_id("sawyer", 2, "Latent")).reset(seed=1)[0]
    code = obs[layout["latent"]]
    assert code.shape == (8,) and np.all(code >= 0) and code.sum() == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_array_equal(obs, again)


def test_latent_takes_centroids_and_checks_their_shape():
    centroids = np.eye(8, 3) * 0.1
    env = gym.make(env_id("panda", 1, "Latent"), centroids=centroids, temperature=0.01)
    np.testing.assert_array_equal(env.get_wrapper_attr("codebook").centroids, centroids)
    with pytest.raises(CodebookError, match=r"\(8, 3\)"):
        gym.make(env_id("panda", 1, "Latent"), centroids=np.zeros((4, 3)))


def test_token_checks_magnitude_edges():
    with pytest.raises(CodebookError, match="increasing"):
        TokenObservation(SeqReachEnv("panda", 1), magnitude_edges=(0.3, 0.1))


def test_unknown_wrapper_lists_the_known_ones():
    with pytest.raises(UnknownWrapperError, match="known wrappers: Hint, NoHint, AgentPointer, Token, Latent"):
        make_wrapped_env("panda", 1, "Pointer")
    assert get_wrapper_class("Token") is TokenObservation


def test_plan_built_for_another_depth_is_refused():
    with pytest.raises(PlanMismatchError, match="K=2"):
        gym.make(env_id("panda", 3, "Token"), plan_depth=2)
    with pytest.raises(PlanMismatchError):
        LatentObservation(SeqReachEnv("panda", 3), plan_depth=4)
    with pytest.raises(PlanMismatchError):
        ReachPlan.from_targets(np.zeros(9), 0.05, depth=2)


def test_wrapping_twice_is_refused():
    with pytest.raises(TypeError, match="bare SeqReach env"):
        AgentPointerObservation(gym.make(env_id("panda", 2, "NoHint")))


def test_plan_steps_without_any_env():
    plan = ReachPlan.from_targets(np.array([[0.0, 0.0, 0.5], [0.3, 0.0, 0.5]]), threshold=0.05)
    assert plan.active_index == 0 and not plan.done
    assert not plan.update(np.array([0.0, 0.0, 0.3]))
    assert plan.update(np.array([0.0, 0.01, 0.5]))
    assert plan.active_index == 1
    assert not plan.update(np.array([0.0, 0.0, 0.5])), "an already reached subgoal does not count again"
    assert plan.update(np.array([0.29, 0.0, 0.5])) and plan.done and plan.active_index == 1


@pytest.mark.parametrize("arm", SOURCE_ARMS)
def test_agent_pointer_equals_env_index_on_expert_rollouts(arm):
    """The paper's 72 cells: 6 arms x K = 1..4 x 3 seeds, every step."""
    for depth in REGISTERED_DEPTHS:
        env = gym.make(env_id(arm, depth, "AgentPointer"))
        expert = DLSExpert(env)
        for seed in range(3):
            obs, info = env.reset(seed=seed)
            assert info["agent_pointer"] == env.unwrapped.active_index
            done = False
            while not done:
                obs, _, terminated, truncated, info = env.step(expert.predict(obs)[0])
                assert info["agent_pointer"] == info["active_index"]
                done = terminated or truncated
            assert info["is_success"]


def test_demos_record_the_wrapped_observations():
    name = env_id("ur10e", 2, "Token")
    demos = collect_demos(name, 2, seed=0)
    space = gym.make(name).observation_space
    for traj in demos:
        obs = np.asarray(traj.obs)
        assert obs.shape == (len(traj) + 1, *space.shape) and obs.dtype == np.float32
        assert all(o in space for o in obs)


def test_point_distance_is_bit_identical_to_the_batch_distance():
    from seqreach_gym.distance import goal_distance, point_distance

    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(1000, 3)), rng.normal(size=(1000, 3))
    batch = goal_distance(a, b)
    assert all(point_distance(x, y) == d for x, y, d in zip(a, b, batch, strict=True))


def test_env_side_pointer_reads_the_envs_active_subgoal():
    """The env-side variant sees the env's active target; on an honest env it equals the agent-side view."""
    agent_side, env_side = (
        gym.make(env_id("sawyer", 3, "AgentPointer")),
        gym.make(env_id("sawyer", 3, "AgentPointer"), pointer="env"),
    )
    expert = DLSExpert(agent_side)
    obs_a, _ = agent_side.reset(seed=1)
    obs_e, _ = env_side.reset(seed=1)
    done = False
    while not done:
        action = expert.predict(obs_a)[0]
        obs_a, _, terminated, truncated, _ = agent_side.step(action)
        obs_e, _, _, _, _ = env_side.step(action)
        np.testing.assert_array_equal(obs_a, obs_e)
        done = terminated or truncated
    env_side.unwrapped.active_index = 0  # a lying env moves the env-side view only
    layout = env_side.get_wrapper_attr("layout")
    bare = env_side.unwrapped._get_obs()
    moved = _agent_wrapper(env_side)._observe(bare)
    np.testing.assert_array_equal(moved[layout["active_target"]], np.float32(env_side.unwrapped.targets[0]))
    with pytest.raises(PlanMismatchError, match="pointer must be one of"):
        gym.make(env_id("sawyer", 3, "Token"), pointer="oracle")
