"""Arguments of envs, views, configs and evaluate(): each bad one is a typed error naming it and what is accepted.

Each test keeps the number of the defect it pins in its docstring (round one: 1-12, round two: D1-D27)."""

import gymnasium as gym
import numpy as np
import pytest

from policies import AgentConfig, collect_demos, evaluate, train_bc, train_recurrent_bc
from policies import evaluation as evaluation_module
from policies.morphology_transfer import transfer
from seqreach_gym import SeqReachEnv, env_id
from seqreach_gym.errors import (
    AgentEnvMismatchError,
    InvalidActionError,
    InvalidArgumentError,
    InvalidDepthError,
    ResetNeededError,
)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"success_threshold": float("nan")}, "success_threshold must be a finite number > 0"),
        ({"max_joint_delta": -1}, "max_joint_delta must be a finite number > 0"),
        ({"control_dt": 0}, "control_dt must be a finite number > 0"),
        ({"reset_noise_scale": float("inf")}, "reset_noise_scale"),
        ({"min_separation": -0.1}, "min_separation"),
    ],
)
def test_bad_env_arguments_are_refused(kwargs, message):
    """Round one, 9: env arguments and the episode lifecycle."""
    with pytest.raises(InvalidArgumentError, match=message):
        SeqReachEnv("panda", 1, **kwargs)


def test_depth_is_bounded_and_options_must_be_a_dict():
    """Round one, 9: env arguments and the episode lifecycle."""
    with pytest.raises(InvalidDepthError, match="<= 64"):
        SeqReachEnv("panda", 10**6)
    with pytest.raises(InvalidDepthError):
        SeqReachEnv("panda", 10**12)
    env = SeqReachEnv("panda", 1)
    with pytest.raises(InvalidArgumentError, match="options must be a dict"):
        env.reset(seed=0, options=[1])


def test_stepping_before_reset_or_past_the_end_raises():
    """Round one, 9: env arguments and the episode lifecycle."""
    env = gym.make(env_id("panda", 1))
    with pytest.raises(ResetNeededError, match="before the first reset"):
        env.unwrapped.step(np.zeros(7, np.float32))
    from policies import DLSExpert

    obs, _ = env.reset(seed=0)
    expert = DLSExpert(env)
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(expert.predict(obs)[0])
    assert terminated and info["is_success"]
    with pytest.raises(ResetNeededError, match="after the episode ended"):
        env.unwrapped.step(np.zeros(7, np.float32))
    env.reset(seed=1)
    env.step(np.zeros(7, np.float32))  # a reset starts a new episode


@pytest.mark.parametrize(
    "env_id, depth",
    [
        ("SeqReach-panda-v0", 0),
        ("SeqReach-panda-v0", False),
        ("SeqReach-panda-NoHint-v0", 0),
        ("SeqReach-panda-K3-NoHint-v0", 0),
    ],
)
def test_d10_a_depth_of_zero_or_false_is_an_error_naming_it(env_id, depth):
    """Round two, D10."""
    with pytest.raises(InvalidDepthError, match=f"got {depth!r}"):
        gym.make(env_id, depth=depth)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"max_joint_delta": 1e6}, r"max_joint_delta must be a finite number > 0 and <= 0.5"),
        ({"control_dt": 200}, r"control_dt must be a finite number > 0 and <= 1.0"),
        ({"control_dt": 1e-9}, r"control_dt must be at least the model's physics timestep \(0.002 s"),
    ],
)
def test_d15_control_parameters_are_bounded(kwargs, message):
    """Round two, D15."""
    with pytest.raises(InvalidArgumentError, match=message):
        gym.make("SeqReach-panda-K1-v0", **kwargs)


@pytest.mark.parametrize(
    "env_id, kwargs, error, message",
    [
        ("SeqReach-panda-K2-AgentPointer-v0", {"plan_depth": "2"}, "PlanMismatchError", "plan_depth must be an int"),
        (
            "SeqReach-panda-K2-Token-v0",
            {"magnitude_edges": "abc"},
            "CodebookError",
            "magnitude_edges must be two increasing",
        ),
    ],
)
def test_d18_view_arguments_of_the_wrong_type_name_themselves(env_id, kwargs, error, message):
    """Round two, D18."""
    from seqreach_gym import errors

    with pytest.raises(getattr(errors, error), match=message):
        gym.make(env_id, **kwargs)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"trunk_sizes": ()}, "trunk_sizes must hold at least one layer"),
        ({"trunk_sizes": (8,) * 17}, "18 layers together; at most 16"),
        ({"encoder_dim": 9000}, r"encoder_dim must be an int in 1..8192, got 9000"),
        ({"batch_size": 0}, "batch_size must be an int >= 1, got 0"),
        ({"batch_size": -1}, "batch_size must be an int >= 1, got -1"),
        ({"n_epochs": -5}, "n_epochs must be an int >= 0, got -5"),
        ({"learning_rate": float("nan")}, "learning_rate must be a finite number > 0"),
    ],
)
def test_d8_d9_agent_config_refuses_what_training_or_load_cannot_use(kwargs, message):
    """Round two, D8, D9."""
    with pytest.raises(InvalidArgumentError, match=message):
        AgentConfig(**kwargs)


@pytest.mark.parametrize(
    "call, message",
    [
        (
            lambda: evaluate(object(), "SeqReach-panda-K1-NoHint-v0", seed=0, n_episodes=1),
            "agent must answer SB3's predict",
        ),
        (lambda: evaluate(None, "SeqReach-panda-K1-NoHint-v0", seed=0, n_episodes=1), "got NoneType"),
        (
            lambda: evaluate(_OneAction(), "SeqReach-panda-K1-NoHint-v0", seed=None, n_episodes=1),
            "seed must be an int >= 0, got None",
        ),
        (
            lambda: evaluate(_OneAction(), "SeqReach-panda-K1-NoHint-v0", seed="0", n_episodes=1),
            "seed must be an int >= 0, got '0'",
        ),
        (lambda: train_bc("SeqReach-panda-K1-NoHint-v0", [], seed=None), "seed must be an int >= 0, got None"),
        (
            lambda: train_bc("SeqReach-panda-K1-NoHint-v0", [], seed=0, config={}),
            "config must be a policies.AgentConfig",
        ),
        (lambda: train_bc("SeqReach-panda-K1-NoHint-v0", None, seed=0), "demos must be a list of imitation Trajectory"),
        (
            lambda: train_recurrent_bc("SeqReach-panda-K1-NoHint-v0", [], seed=None),
            "seed must be an int >= 0, got None",
        ),
        (
            lambda: transfer(None, "SeqReach-panda-K1-NoHint-v0", [], seed=0),
            "transfer needs a BCAgent or DeliberativeAgent",
        ),
        (lambda: collect_demos("SeqReach-panda-K1-NoHint-v0", 1, seed=None), "seed must be an int >= 0, got None"),
    ],
    ids=[
        "evaluate-object",
        "evaluate-None",
        "evaluate-seed-None",
        "evaluate-seed-str",
        "train_bc-seed",
        "train_bc-config",
        "train_bc-demos",
        "recurrent-seed",
        "transfer-None",
        "collect-seed",
    ],
)
def test_d17_d25_bad_arguments_are_typed_errors_naming_them(call, message):
    """Round two, D17, D25."""
    with pytest.raises(InvalidArgumentError, match=message):
        call()


class _OneAction:
    """A policy that answers a batch with a single unbatched action."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(7, dtype=np.float32), None


def test_d24_an_unbatched_action_is_taken_for_one_episode_and_explained_for_more():
    """Round two, D24."""
    assert evaluate(_OneAction(), "SeqReach-panda-K1-NoHint-v0", seed=0, n_episodes=1).n_episodes == 1
    with pytest.raises(
        InvalidActionError, match=r"predict got a batch of 2 observations and must return 2 actions of shape \(7,\)"
    ):
        evaluate(_OneAction(), "SeqReach-panda-K1-NoHint-v0", seed=0, n_episodes=2)


def test_evaluate_checks_the_agent_before_building_envs(monkeypatch):
    """Round one, 12: evaluate() checks fit before building envs, and caps the side-by-side batch."""
    name = env_id("panda", 1, "NoHint")
    agent = train_bc(name, collect_demos(name, 2, seed=0), seed=0, config=AgentConfig(n_epochs=1, min_gradient_steps=0))
    built = []
    real_take = evaluation_module.ENV_POOL.take_batch
    monkeypatch.setattr(
        evaluation_module.ENV_POOL, "take_batch", lambda key, kwargs, n: built.append(key) or real_take(key, kwargs, n)
    )
    with pytest.raises(AgentEnvMismatchError):
        evaluate(agent, env_id("panda", 2, "NoHint"), n_episodes=500, seed=0)
    assert built == []


def test_an_expert_instance_is_refused_by_evaluate_with_the_way_that_works():
    """Round one, 12: evaluate() checks fit before building envs, and caps the side-by-side batch."""
    import gymnasium as gym

    from policies.expert import DLSExpert

    bound = DLSExpert(gym.make(env_id("panda", 1)))
    with pytest.raises(AgentEnvMismatchError, match=r"pass the class, evaluate\(DLSExpert, key"):
        evaluate(bound, env_id("panda", 1), n_episodes=2, seed=0)
    assert evaluate(DLSExpert, env_id("panda", 1), n_episodes=2, seed=0).success_rate == 1.0


def test_evaluate_runs_large_counts_in_capped_batches_with_the_same_seeds(monkeypatch):
    """Round one, 12: evaluate() checks fit before building envs, and caps the side-by-side batch."""
    name = env_id("kinova_gen3", 1, "Hint")
    agent = train_bc(name, collect_demos(name, 3, seed=0), seed=0, config=AgentConfig(n_epochs=2, min_gradient_steps=0))
    whole = evaluate(agent, name, n_episodes=10, seed=50)
    monkeypatch.setattr(evaluation_module, "MAX_SIDE_BY_SIDE", 3)
    taken = []
    real_take = evaluation_module.ENV_POOL.take_batch
    monkeypatch.setattr(
        evaluation_module.ENV_POOL, "take_batch", lambda key, kwargs, n: taken.append(n) or real_take(key, kwargs, n)
    )
    batched = evaluate(agent, name, n_episodes=10, seed=50)
    assert taken == [3, 3, 3, 1]
    np.testing.assert_array_equal(whole.lengths, batched.lengths)
    np.testing.assert_array_equal(whole.success, batched.success)
