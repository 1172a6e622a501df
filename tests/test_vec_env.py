"""The SB3 vector env on the batched path: DummyVecEnv's transitions, and the RL algorithms on top of it."""

import warnings

import numpy as np
import pytest
import torch as th
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

from policies import AgentConfig, DLSExpert, make_vec_env, recurrent_ppo
from policies.network import SeqReachPolicy, policy_kwargs
from policies.recurrent import LSTMSequencePolicy
from policies.vec_env import SeqReachVecEnv
from seqreach_gym import TaskKey, make


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    return type(a) is type(b) and a == b


@pytest.mark.parametrize(
    "key, kwargs",
    [
        (TaskKey("panda", 1, "Hint"), {}),
        (TaskKey("panda", 2, "NoHint"), {}),
        (TaskKey("kinova_gen3", 1, "AgentPointer"), {"target_sampling": "workspace"}),
        (TaskKey("ur10e", 1), {}),
    ],
)
def test_transitions_equal_dummy_vec_env(key, kwargs):
    """Observations, rewards, dones, infos (terminal_observation, TimeLimit.truncated) and reset infos,
    through auto-resets."""
    reference = DummyVecEnv([lambda: make(key, **kwargs) for _ in range(3)])
    ours = SeqReachVecEnv(key, 3, **kwargs)
    reference.seed(5)
    ours.seed(5)
    assert _same(reference.reset(), ours.reset())
    expert, rng, ends = DLSExpert(reference), np.random.default_rng(1), 0
    for _ in range(220):
        actions, _ = expert.predict(None)
        actions = (actions + rng.normal(0, 0.5, actions.shape)).astype(np.float32)
        (obs_a, rew_a, done_a, infos_a), (obs_b, rew_b, done_b, infos_b) = reference.step(actions), ours.step(actions)
        assert _same(obs_a, obs_b) and _same(rew_a, rew_b) and _same(done_a, done_b)
        assert len(infos_a) == len(infos_b) and all(_same(a, b) for a, b in zip(infos_a, infos_b, strict=True))
        assert all(_same(a, b) for a, b in zip(reference.reset_infos, ours.reset_infos, strict=True))
        ends += int(done_a.sum())
    assert ends >= 3


def test_vec_env_api_and_wrappers_on_top():
    venv = make_vec_env("SeqReach-panda-K2-AgentPointer-v0", 2, seed=0)
    assert isinstance(venv, VecMonitor) and isinstance(venv.venv, SeqReachVecEnv)
    assert venv.get_attr("layout")[0]["active_error"] == slice(20, 23)
    assert venv.get_attr("depth") == [2, 2] and venv.env_is_wrapped(VecMonitor) == [False, False]
    assert venv.env_method("_body_name", indices=[1]) == ["panda"]
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        venv.get_attr("nope")
    normalized = VecNormalize(venv)
    normalized.reset()
    obs, rewards, dones, _ = normalized.step(np.zeros((2, 7), np.float32))
    assert obs.shape == (2, 23) and rewards.dtype == np.float32 and dones.dtype == bool
    goto = make_vec_env(TaskKey("go2", 1, "BaseFrame", "Goto"), 2, monitor=False)
    assert isinstance(goto, DummyVecEnv)  # the families the batch does not step stay on gym.make envs


class _SB3Gaussian(SeqReachPolicy):
    """The policy as SB3 builds its distribution (validated), for the reference run."""

    _get_action_dist_from_latent = ActorCriticPolicy._get_action_dist_from_latent


def test_ppo_on_the_batched_env_learns_the_reference_weights_bit_for_bit(monkeypatch):
    """PPO on SeqReachVecEnv with the fast optimizer and Gaussian = PPO on a DummyVecEnv as SB3 builds it
    (its own optimizer defaults, Adam's eps of 1e-5 among them)."""
    import policies.network

    key = TaskKey("panda", 1, "Hint")
    config = policy_kwargs(AgentConfig(encoder_dim=32, trunk_sizes=(32, 32), critic_sizes=(32,)))
    runs, optimizers = [], []
    for policy, venv, reference in (
        (_SB3Gaussian, DummyVecEnv([lambda: make(key) for _ in range(2)]), True),
        (SeqReachPolicy, SeqReachVecEnv(key, 2), False),
    ):
        with monkeypatch.context() as patch:
            if reference:
                patch.setattr(policies.network, "with_foreach_optimizer", lambda kwargs: kwargs)
            model = PPO(
                policy, venv, policy_kwargs=config, n_steps=128, batch_size=64, n_epochs=2, seed=0, device="cpu"
            )
        model.learn(512)
        runs.append(th.cat([p.detach().flatten() for p in model.policy.parameters()]))
        optimizers.append(model.policy.optimizer.defaults)
    assert not optimizers[0]["foreach"] and optimizers[1]["foreach"]
    assert optimizers[0]["eps"] == optimizers[1]["eps"] == 1e-5
    assert th.equal(*runs)


def test_recurrent_ppo_learns_and_the_stock_lstm_policy_is_warned_about():
    venv = make_vec_env("SeqReach-panda-K1-NoHint-v0", 2, seed=0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fast = recurrent_ppo(
            venv, n_steps=32, batch_size=32, n_epochs=1, seed=0, policy_kwargs={"lstm_hidden_size": 16}
        )
        fast.learn(64)
        stock = RecurrentPPO(
            "MlpLstmPolicy",
            make_vec_env("SeqReach-panda-K1-NoHint-v0", 2, seed=0),
            n_steps=32,
            batch_size=32,
            n_epochs=1,
            seed=0,
            policy_kwargs={"lstm_hidden_size": 16},
        )
        stock.learn(64)
    assert isinstance(fast.policy, LSTMSequencePolicy) and fast.num_timesteps == 64
    messages = [str(w.message) for w in caught if "LSTMSequencePolicy" in str(w.message)]
    assert len(messages) == 1 and "stock RecurrentActorCriticPolicy" in messages[0]


def test_one_step_lstm_cell_pass_equals_the_lstm_module():
    """A rollout's one-step pass (the LSTM cell) computes what the module's sequence pass does."""
    th.manual_seed(0)
    lstm = th.nn.LSTM(6, 8)
    features, states = th.randn(4, 6), (th.randn(1, 4, 8), th.randn(1, 4, 8))
    starts = th.tensor([1.0, 0.0, 0.0, 1.0])
    with th.no_grad():
        out, (h, c) = LSTMSequencePolicy._process_sequence(features, states, starts, lstm)
        keep = (1 - starts).view(1, 4, 1)
        expected, (h_ref, c_ref) = lstm(features[None], (keep * states[0], keep * states[1]))
    for a, b in ((out, expected[0]), (h, h_ref), (c, c_ref)):
        assert a.shape == b.shape and th.allclose(a, b, atol=1e-6)
