import functools
import json

import gymnasium as gym
import numpy as np
import pytest
import torch as th

from policies import (
    AgentConfig,
    DeliberativeAgent,
    DLSExpert,
    collect_demos,
    evaluate,
    load,
    save,
    split_at_pointer_advances,
    to_ppo,
    to_recurrent_ppo,
    train_bc,
    train_recurrent_bc,
    transfer,
)
from policies.recurrent import pad_sequences
from seqreach_gym import env_id
from seqreach_gym.errors import AgentEnvMismatchError, CheckpointError, DemoMismatchError

FAST = AgentConfig(n_epochs=40, min_gradient_steps=0)
EVAL_SEED = 10_000  # never a demo seed


@functools.cache
def demos(name: str, n: int, seed: int = 0):
    return tuple(collect_demos(name, n, seed=seed))


@functools.cache
def trained(name: str, n: int = 40, seed: int = 0):
    return train_bc(name, demos(name, n), seed=seed, config=FAST)


@pytest.mark.parametrize("wrapper", ["Hint", "NoHint", "AgentPointer"])
def test_bc_reaches_clear_success_at_depth_1(wrapper):
    name = env_id("panda", 1, wrapper)
    result = evaluate(trained(name), name, n_episodes=30, seed=EVAL_SEED)
    assert result.success_rate >= 0.4, result.success_rate


def test_one_skill_serves_every_depth_without_retraining():
    skill = trained(env_id("panda", 3, "AgentPointer"))
    agent = DeliberativeAgent(skill)
    for depth in (2, 3):
        result = evaluate(agent, agent.key_for(depth), n_episodes=30, seed=EVAL_SEED)
        assert result.success_rate >= 0.3, (depth, result.success_rate)
    with pytest.raises(AgentEnvMismatchError, match="view"):
        evaluate(agent, env_id("panda", 2, "NoHint"), n_episodes=2, seed=0)


def test_flat_agent_refuses_other_depths_and_arms():
    flat = trained(env_id("panda", 1, "NoHint"))
    with pytest.raises(AgentEnvMismatchError, match="K=2"):
        flat.check_serves(env_id("panda", 2, "NoHint"))
    with pytest.raises(AgentEnvMismatchError, match="transfer"):
        flat.check_serves(env_id("sawyer", 1, "NoHint"))
    with pytest.raises(AgentEnvMismatchError, match="skill"):
        DeliberativeAgent(flat)


def test_segments_split_at_pointer_advances():
    traj = demos(env_id("panda", 3, "Token"), 1)[0]
    segments = split_at_pointer_advances(traj)
    assert len(segments) == 3
    assert sum(len(s) for s in segments) == len(traj)
    for k, segment in enumerate(segments):
        pointers = [info["agent_pointer"] for info in segment.infos]
        assert pointers[0] == k and len(segment.obs) == len(segment) + 1
    with pytest.raises(ValueError, match="agent_pointer"):
        split_at_pointer_advances(demos(env_id("panda", 2, "NoHint"), 1)[0])


def test_bad_demos_are_refused():
    with pytest.raises(DemoMismatchError, match="no demonstrations"):
        train_bc(env_id("panda", 1, "NoHint"), [], seed=0)
    with pytest.raises(DemoMismatchError, match="does not match"):
        train_bc(env_id("panda", 2, "NoHint"), demos(env_id("panda", 1, "NoHint"), 2), seed=0)
    with pytest.raises(DemoMismatchError, match="bare task"):
        train_bc(env_id("panda", 1), demos(env_id("panda", 1, "NoHint"), 2), seed=0)


def test_same_seed_same_weights_and_same_evaluation():
    name = env_id("kinova_gen3", 1, "Hint")
    config = AgentConfig(n_epochs=3, min_gradient_steps=0)
    a = train_bc(name, demos(name, 5), seed=3, config=config)
    b = train_bc(name, demos(name, 5), seed=3, config=config)
    c = train_bc(name, demos(name, 5), seed=4, config=config)
    for (key, x), y in zip(a.policy.state_dict().items(), b.policy.state_dict().values(), strict=True):
        assert th.equal(x, y), key
    assert not all(
        th.equal(x, y) for x, y in zip(a.policy.state_dict().values(), c.policy.state_dict().values(), strict=True)
    )
    r1, r2 = (evaluate(a, name, n_episodes=8, seed=EVAL_SEED) for _ in range(2))
    np.testing.assert_array_equal(r1.lengths, r2.lengths)
    np.testing.assert_array_equal(r1.subgoals_reached, r2.subgoals_reached)


def test_evaluate_runs_the_expert_and_reports_per_episode():
    result = evaluate(DLSExpert, env_id("sawyer", 2, "NoHint"), n_episodes=6, seed=EVAL_SEED)
    assert result.success_rate == 1.0 and result.n_episodes == 6
    assert np.all(result.subgoals_reached == 2) and np.all(result.lengths < 180)


def test_transfer_freezes_the_trunk_bit_identically():
    source = trained(env_id("panda", 1, "AgentPointer"))
    before = {k: v.clone() for k, v in source.policy.trunk.state_dict().items()}
    target_id = env_id("ur10e", 1, "AgentPointer")
    adapted = transfer(source, target_id, demos(target_id, 5), seed=1)
    for key, value in adapted.policy.trunk.state_dict().items():
        assert th.equal(value, before[key]), key
        assert th.equal(source.policy.trunk.state_dict()[key], before[key])
    assert adapted.arm == "ur10e" and adapted.policy.action_space.shape == (6,)
    adapted.check_serves(target_id)
    # the encoder and head did train
    fresh = train_bc(target_id, demos(target_id, 5), seed=1, config=AgentConfig(n_epochs=0, min_gradient_steps=0))
    assert not th.equal(adapted.policy.action_net.weight, fresh.policy.action_net.weight)


def test_recurrent_loss_equals_step_by_step_unroll_and_resets():
    name = env_id("panda", 2, "NoHint")
    batch = list(demos(name, 3))
    obs, acts, mask = pad_sequences(batch)
    for cell in ("gru", "lstm"):
        agent = train_recurrent_bc(name, batch, cell=cell, hidden_size=16, epochs=1, seed=0)
        with th.no_grad():
            sequence_ll = agent.module.sequence_log_prob(obs, acts, mask).item()
        # the same quantity, one step at a time through predict's own returned state
        total, count = 0.0, 0
        for traj in batch:
            state, start = None, np.array([True])
            means = []
            for t in range(len(traj)):
                action, state = agent.predict(traj.obs[t][None], state, start, deterministic=True)
                start = np.array([False])
                mean = _mean_action(agent, traj.obs[: t + 1])
                # predict's action is the clipped mean after the whole prefix: it carried its memory
                np.testing.assert_allclose(action[0], np.clip(mean, -1, 1), atol=1e-5)
                means.append(mean)
            means = th.as_tensor(np.array(means))
            dist = th.distributions.Normal(means, agent.module.log_std.detach().exp())
            total += dist.log_prob(th.as_tensor(traj.acts)).sum().item()
            count += len(traj)
        assert sequence_ll == pytest.approx(total / count, rel=1e-4)
        # a memoryless step (no state fed back) gives another action after the first step
        first, warm = agent.predict(batch[0].obs[0][None], None, np.array([True]), deterministic=True)
        second, _ = agent.predict(batch[0].obs[1][None], warm, np.array([False]), deterministic=True)
        forgetful, _ = agent.predict(batch[0].obs[1][None], None, np.array([True]), deterministic=True)
        assert not np.allclose(second, forgetful)
        # a reset: the first step after episode_start=True ignores the old state
        _, warm = agent.predict(batch[1].obs[:1], None, np.array([True]), deterministic=True)
        after, _ = agent.predict(batch[0].obs[0][None], warm, np.array([True]), deterministic=True)
        np.testing.assert_allclose(first, after, rtol=1e-6)


def _mean_action(agent, observations):
    """The unclipped mean action after feeding ``observations`` from a fresh state."""
    obs = th.as_tensor(np.asarray(observations, dtype=np.float32))[None]
    with th.no_grad():
        if agent.cell == "gru":
            means, _ = agent.module.forward_sequence(obs, th.zeros(1, 1, agent.hidden_size))
            return means[0, -1].numpy()
        policy = agent.module
        features = policy.extract_features(obs[0], policy.pi_features_extractor)
        zeros = th.zeros(policy.lstm_actor.num_layers, 1, policy.lstm_actor.hidden_size)
        latent, _ = policy._process_sequence(features, (zeros, zeros.clone()), th.zeros(len(obs[0])), policy.lstm_actor)
        latent = policy.mlp_extractor.forward_actor(latent)
        return policy.action_net(latent)[-1].numpy()


def test_lstm_loads_into_recurrent_ppo_and_learns():
    name = env_id("panda", 1, "NoHint")
    agent = train_recurrent_bc(name, list(demos(name, 3)), cell="lstm", hidden_size=16, epochs=1, seed=0)
    model = to_recurrent_ppo(agent, name, n_steps=32, batch_size=16, n_epochs=1, seed=0)
    for key, value in agent.module.state_dict().items():
        assert th.equal(model.policy.state_dict()[key], value)
    model.learn(64)


def test_lstm_pass_in_one_call_equals_sb3_contribs_step_loop(monkeypatch):
    """The one-call LSTM pass computes sb3-contrib's stepped pass, and RecurrentPPO's batches take it."""
    from sb3_contrib import RecurrentPPO
    from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy

    from policies.recurrent import LSTMSequencePolicy, lstm_policy_kwargs

    th.manual_seed(0)
    lstm = th.nn.LSTM(5, 8)
    n_seq, length = 6, 7
    features = th.randn(n_seq * length, 5)
    states = (th.randn(1, n_seq, 8), th.randn(1, n_seq, 8))
    starts = th.zeros(n_seq, length)
    starts[::2, 0] = 1.0  # half the sequences open an episode
    for episode_starts in (starts, th.zeros(n_seq, length)):
        fast = LSTMSequencePolicy._process_sequence(features, states, episode_starts.flatten(), lstm)
        loop = RecurrentActorCriticPolicy._process_sequence(features, states, episode_starts.flatten(), lstm)
        for a, b in zip((fast[0], *fast[1]), (loop[0], *loop[1]), strict=True):
            assert th.allclose(a, b, atol=1e-6)
    starts[1, 3] = 1.0  # a start inside a sequence: sb3-contrib's own loop, exactly
    fast = LSTMSequencePolicy._process_sequence(features, states, starts.flatten(), lstm)
    loop = RecurrentActorCriticPolicy._process_sequence(features, states, starts.flatten(), lstm)
    assert th.equal(fast[0], loop[0])

    fallbacks = []
    original = RecurrentActorCriticPolicy._process_sequence

    def counted(features, lstm_states, episode_starts, lstm):
        fallbacks.append(len(episode_starts) // lstm_states[0].shape[1])
        return original(features, lstm_states, episode_starts, lstm)

    monkeypatch.setattr(RecurrentActorCriticPolicy, "_process_sequence", staticmethod(counted))
    model = RecurrentPPO(
        LSTMSequencePolicy,
        gym.make(env_id("panda", 1, "NoHint")),
        policy_kwargs=lstm_policy_kwargs(16),
        n_steps=128,
        batch_size=64,
        n_epochs=1,
        seed=0,
    )
    model.learn(256)  # several episodes end inside the rollout
    assert not fallbacks, "a training batch had an episode start inside a sequence"


def test_feedforward_agent_continues_with_ppo():
    name = env_id("panda", 1, "Hint")
    model = to_ppo(trained(name), name, n_steps=32, batch_size=16, n_epochs=1, seed=0)
    model.learn(64)


def test_save_load_gives_identical_actions_and_refuses_bad_files(tmp_path):
    name = env_id("panda", 3, "AgentPointer")
    obs = np.asarray(demos(name, 40)[0].obs[:10])
    agents = {
        "skill": trained(name),
        "deliberative": DeliberativeAgent(trained(name)),
        "flat": trained(env_id("panda", 1, "NoHint")),
        "recurrent": train_recurrent_bc(
            env_id("panda", 1, "NoHint"), list(demos(env_id("panda", 1, "NoHint"), 3)), hidden_size=16, epochs=1, seed=0
        ),
    }
    for kind, agent in agents.items():
        path = save(agent, tmp_path / f"{kind}.safetensors")
        loaded = load(path, kind=kind)
        o = obs if kind in ("skill", "deliberative") else np.asarray(demos(env_id("panda", 1, "NoHint"), 3)[0].obs[:10])
        np.testing.assert_array_equal(agent.predict(o, deterministic=True)[0], loaded.predict(o, deterministic=True)[0])
    assert not list(tmp_path.glob("*.tmp"))
    with pytest.raises(CheckpointError, match="not 'flat'"):
        load(tmp_path / "skill.safetensors", kind="flat")
    with pytest.raises(CheckpointError, match="arm"):
        load(tmp_path / "skill.safetensors", arm="sawyer")
    truncated = tmp_path / "truncated.safetensors"
    truncated.write_bytes((tmp_path / "flat.safetensors").read_bytes()[:200])
    with pytest.raises(CheckpointError):
        load(truncated)
    crafted = tmp_path / "crafted.safetensors"
    th.save({"policy": agents["flat"].policy.state_dict(), "evil": print}, crafted)  # a pickle
    with pytest.raises(CheckpointError):
        load(crafted)


def _unmasked_outcomes(agent, key, n_episodes, seed):
    """The evaluation loop as it was: a DummyVecEnv stepping every env until the longest episode ends."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from seqreach_gym import make

    venv = DummyVecEnv([lambda: make(key) for _ in range(n_episodes)])
    venv.seed(seed)
    obs = venv.reset()
    finished = np.zeros(n_episodes, bool)
    success, reached, lengths = (
        np.zeros(n_episodes, bool),
        np.zeros(n_episodes, np.int64),
        np.zeros(n_episodes, np.int64),
    )
    state, start = None, np.ones(n_episodes, bool)
    while not finished.all():
        actions, state = agent.predict(obs, state=state, episode_start=start, deterministic=True)
        obs, _, dones, infos = venv.step(actions)
        lengths += ~finished
        for i in np.flatnonzero(dones & ~finished):
            success[i], reached[i] = infos[i]["is_success"], infos[i]["subgoals_reached"]
        finished |= dones
        start = dones
    venv.close()
    return success, reached, lengths


def test_masked_evaluation_matches_the_unmasked_vector_loop():
    """Finished episodes are no longer stepped; the outcomes of every episode are unchanged."""
    skill = trained(env_id("panda", 3, "AgentPointer"))
    cases = [
        (DeliberativeAgent(skill), env_id("panda", 2, "AgentPointer")),
        (DeliberativeAgent(skill), env_id("panda", 3, "AgentPointer")),
        (trained(env_id("panda", 1, "Hint")), env_id("panda", 1, "Hint")),
        (
            train_recurrent_bc(
                env_id("panda", 1, "NoHint"),
                list(demos(env_id("panda", 1, "NoHint"), 3)),
                hidden_size=16,
                epochs=2,
                seed=0,
            ),
            env_id("panda", 1, "NoHint"),
        ),
    ]
    for agent, key in cases:
        masked = evaluate(agent, key, n_episodes=12, seed=EVAL_SEED)
        success, reached, lengths = _unmasked_outcomes(agent, key, 12, EVAL_SEED)
        np.testing.assert_array_equal(masked.success, success)
        np.testing.assert_array_equal(masked.subgoals_reached, reached)
        np.testing.assert_array_equal(masked.lengths, lengths)
        assert 0 < masked.success_rate or "NoHint" in key


@pytest.mark.parametrize("ent_weight, l2_weight", [(1e-3, 0.0), (1e-2, 1e-4)])
def test_lean_bc_loss_equals_imitations_loss_and_gradients(ent_weight, l2_weight):
    from imitation.algorithms.bc import BehaviorCloningLossCalculator

    from policies.bc import bc_loss
    from policies.network import build_policy

    name = env_id("panda", 2, "Hint")
    batch = demos(name, 4)
    obs = th.as_tensor(np.concatenate([t.obs[:-1] for t in batch]))[:256]
    acts = th.as_tensor(np.concatenate([t.acts for t in batch]))[:256]
    env = gym.make(name)
    policy = build_policy(env.observation_space, env.action_space, AgentConfig(), seed=3)
    policy.encoder.fit_normalization(obs.numpy())

    reference = BehaviorCloningLossCalculator(ent_weight, l2_weight)(policy, obs, acts).loss
    reference.backward()
    expected = {n: p.grad.clone() for n, p in policy.named_parameters() if p.grad is not None}
    policy.zero_grad()
    ours = bc_loss(policy, obs, acts, ent_weight, l2_weight)
    ours.backward()
    assert ours.item() == pytest.approx(reference.item(), rel=1e-6, abs=1e-7)
    for name_, grad in expected.items():
        if "value_net" in name_ or "critic" in name_:
            continue  # the critic gets no gradient from the BC loss (only L2 when it is on)
        got = dict(policy.named_parameters())[name_].grad
        th.testing.assert_close(got, grad, rtol=1e-5, atol=1e-7)


def test_foreach_adam_trains_bit_identical_weights(monkeypatch):
    """The multi-tensor Adam the trainers use gives exactly the per-tensor loop's weights (BC and GRU)."""
    import policies.bc

    flat, nohint = env_id("panda", 2, "Hint"), env_id("panda", 2, "NoHint")
    runs = {}
    for foreach in (False, True):
        monkeypatch.setattr(policies.bc, "ADAM_FOREACH", foreach)
        bc_agent = train_bc(flat, demos(flat, 6), seed=3, config=AgentConfig(n_epochs=3, min_gradient_steps=30))
        gru = train_recurrent_bc(nohint, list(demos(nohint, 6)), hidden_size=32, epochs=4, seed=3)
        runs[foreach] = [bc_agent.policy.state_dict(), gru.module.state_dict()]
    for before, after in zip(runs[False], runs[True], strict=True):
        assert before.keys() == after.keys()
        for name_ in before:
            assert th.equal(before[name_], after[name_]), name_


def test_both_bc_engines_train_the_same_count_and_reach_similar_loss():
    name = env_id("kinova_gen3", 1, "NoHint")
    data = demos(name, 40)
    config = AgentConfig(n_epochs=20, min_gradient_steps=0)
    lean = train_bc(name, data, seed=0, config=config, engine="lean")
    reference = train_bc(name, data, seed=0, config=config, engine="imitation")
    assert lean.train_stats == reference.train_stats
    assert lean.train_stats.n_samples > 512
    assert lean.train_stats.n_gradient_steps == 20 * (lean.train_stats.n_samples // 256)
    from policies.bc import bc_loss

    obs = th.as_tensor(np.concatenate([t.obs[:-1] for t in data]))
    acts = th.as_tensor(np.concatenate([t.acts for t in data]))
    with th.no_grad():
        losses = [bc_loss(a.policy, obs, acts, 1e-3, 0.0).item() for a in (lean, reference)]
    assert abs(losses[0] - losses[1]) < 0.1 * abs(losses[1]) + 0.05, losses


def test_imitations_engine_leaves_nothing_in_the_temporary_directory(tmp_path, monkeypatch):
    # imitation's logger.configure() makes an empty imitation-<time> folder there on every call, formats or none
    import tempfile

    name = env_id("panda", 1, "NoHint")
    data = demos(name, 4)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    train_bc(name, data, seed=0, config=AgentConfig(n_epochs=1, min_gradient_steps=0), engine="imitation")
    assert not [path.name for path in tmp_path.iterdir() if path.name.startswith("imitation-")]  # torch may cache there


def test_gradient_step_floor_gives_small_datasets_more_epochs():
    from policies.bc import epochs_for

    config = AgentConfig(n_epochs=10, min_gradient_steps=500)
    assert epochs_for(100 * 256, config) == 10  # 100 steps a pass: the epoch budget binds
    assert epochs_for(10 * 256, config) == 50  # 10 steps a pass: the floor binds
    assert epochs_for(50, config) == 500  # smaller than a batch: one step a pass


def test_lean_deterministic_predict_equals_sb3s_predict():
    agent = trained(env_id("panda", 3, "AgentPointer"))
    obs = np.asarray(demos(env_id("panda", 3, "AgentPointer"), 40)[0].obs[:25])
    ours, _ = agent.predict(obs, deterministic=True)
    reference, _ = agent.policy.predict(obs, deterministic=True)
    np.testing.assert_array_equal(ours, reference)
    # one observation alone goes through BLAS as a batch of one, which may round differently from a row of a batch
    np.testing.assert_array_equal(
        agent.predict(obs[0], deterministic=True)[0], agent.policy.predict(obs[0], deterministic=True)[0]
    )


def test_reused_evaluation_envs_give_the_same_episodes():
    from policies.evaluation import ENV_POOL

    agent = trained(env_id("panda", 1, "Hint"))
    first = evaluate(agent, env_id("panda", 1, "Hint"), n_episodes=6, seed=77)
    evaluate(agent, env_id("panda", 1, "Hint"), n_episodes=4, seed=5)  # the pooled envs play other episodes
    again = evaluate(agent, env_id("panda", 1, "Hint"), n_episodes=6, seed=77)
    np.testing.assert_array_equal(first.lengths, again.lengths)
    np.testing.assert_array_equal(first.success, again.success)
    assert ENV_POOL._free, "envs are kept for reuse"


@pytest.mark.parametrize("lengths", [(7, 6, 6, 3, 1), (2, 5, 5, 7, 1), (4, 4, 4, 4, 4)])
def test_gru_unroll_equals_nn_gru_and_its_gradients(lengths):
    """The hand-written backward gives autograd's gradients through ``nn.GRU`` (float64), rows in any order."""
    from policies.gru_unroll import gru_unroll

    th.manual_seed(0)
    gru = th.nn.GRU(6, 8, batch_first=True).double()
    steps = max(lengths)
    inputs = th.randn(len(lengths), steps, 6, dtype=th.double, requires_grad=True)
    mask = (th.arange(steps)[None, :] < th.tensor(lengths)[:, None]).double()
    weights = th.randn(len(lengths), steps, 8, dtype=th.double)

    def gradients(out):
        ((out * weights).sum(-1) * mask).sum().backward()
        grads = [p.grad.clone() for p in gru.parameters()] + [inputs.grad.clone()]
        gru.zero_grad()
        inputs.grad = None
        return grads

    reference, _ = gru(inputs, th.zeros(1, len(lengths), 8, dtype=th.double))
    expected = gradients(reference)
    out = gru_unroll(gru, inputs, th.tensor(lengths))
    th.testing.assert_close(out, reference * mask[..., None], rtol=1e-12, atol=1e-12)  # 0 past each row's end
    for got, want in zip(gradients(out), expected, strict=True):
        th.testing.assert_close(got, want, rtol=1e-10, atol=1e-12)


def test_gru_sequence_loss_refuses_a_mask_with_gaps():
    name = env_id("panda", 1, "NoHint")
    batch = list(demos(name, 2))
    agent = train_recurrent_bc(name, batch, hidden_size=8, epochs=1, seed=0)
    obs, acts, mask = pad_sequences(batch)
    mask[0, 0] = 0.0
    with pytest.raises(ValueError, match="first steps"):
        agent.module.sequence_log_prob(obs, acts, mask)


def test_gru_training_loss_equals_the_nn_gru_reference_and_its_gradients():
    name = env_id("panda", 2, "NoHint")
    batch = list(demos(name, 4))
    module = train_recurrent_bc(name, batch, hidden_size=16, epochs=1, seed=0).module
    obs, acts, mask = pad_sequences(batch)
    assert mask.sum() < mask.numel()  # the batch has padded steps

    def loss_and_grads(loss):
        module.zero_grad()
        loss.backward()
        return loss.item(), [p.grad.clone() for p in module.parameters()]

    fast, fast_grads = loss_and_grads(module.sequence_log_prob(obs, acts, mask))
    slow, slow_grads = loss_and_grads(module.sequence_log_prob_reference(obs, acts, mask))
    assert fast == pytest.approx(slow, rel=1e-6)
    for got, want in zip(fast_grads, slow_grads, strict=True):
        th.testing.assert_close(got, want, rtol=1e-4, atol=1e-6)


class _Killed(Exception):
    pass


def _trainers(tmp_path):
    """A lean-BC run, a cross-body transfer and a GRU run on small data, each taking ``resume``."""
    flat, nohint = env_id("panda", 2, "Hint"), env_id("panda", 2, "NoHint")
    config = AgentConfig(n_epochs=6, min_gradient_steps=0)
    source = train_bc(env_id("ur10e", 2, "Hint"), demos(env_id("ur10e", 2, "Hint"), 4), seed=1, config=config)
    return {
        "bc": lambda **kw: train_bc(flat, demos(flat, 6), seed=3, config=config, **kw).policy,
        "transfer": lambda **kw: transfer(source, flat, demos(flat, 6), seed=3, **kw).policy,
        "gru": lambda **kw: (
            train_recurrent_bc(nohint, list(demos(nohint, 6)), hidden_size=32, epochs=5, seed=3, **kw).module
        ),
    }


def test_a_killed_training_resumes_after_its_last_saved_epoch_with_bit_identical_weights(tmp_path, monkeypatch):
    import policies.resume

    monkeypatch.setattr(policies.resume, "DEFAULT_EVERY_S", 0.0)  # save after every epoch
    save_point = policies.resume.ResumePoint.save
    for name, train in _trainers(tmp_path).items():
        through = train().state_dict()
        saved = []

        def save_then_die(self, next_epoch, *args, saved=saved):
            save_point(self, next_epoch, *args)
            saved.append(next_epoch)
            if len(saved) == 3:
                raise _Killed

        path = tmp_path / f"{name}.pt"
        monkeypatch.setattr(policies.resume.ResumePoint, "save", save_then_die)
        with pytest.raises(_Killed):
            train(resume=path)
        assert path.is_file() and saved == [1, 2, 3]
        resumed = train(resume=path).state_dict()
        assert saved[3] == 4, f"{name}: the second run goes on from epoch 4, it does not start over"
        assert not path.is_file(), "a finished training deletes its resume point"
        for key in through:
            assert th.equal(through[key], resumed[key]), (name, key)
        monkeypatch.setattr(policies.resume.ResumePoint, "save", save_point)


def test_a_resume_point_of_another_training_is_not_resumed(tmp_path, monkeypatch):
    import policies.resume
    from seqreach_gym.errors import InvalidArgumentError

    monkeypatch.setattr(policies.resume, "DEFAULT_EVERY_S", 0.0)
    flat = env_id("panda", 2, "Hint")
    config = AgentConfig(n_epochs=3, min_gradient_steps=0)
    path = tmp_path / "point.pt"
    point = policies.resume.ResumePoint(path, {"trainer": "bc-lean", "seed": 99})
    policy = train_bc(flat, demos(flat, 6), seed=4, config=config).policy
    point.save(2, policy, th.optim.Adam(policy.parameters()), th.Generator().get_state())
    fresh = train_bc(flat, demos(flat, 6), seed=3, config=config).policy.state_dict()
    over = train_bc(flat, demos(flat, 6), seed=3, config=config, resume=path).policy.state_dict()
    assert all(th.equal(fresh[k], over[k]) for k in fresh) and not path.is_file()
    path.write_bytes(b"not a checkpoint")  # unreadable: trained from the start, then replaced and deleted
    again = train_bc(flat, demos(flat, 6), seed=3, config=config, resume=path).policy.state_dict()
    assert all(th.equal(fresh[k], again[k]) for k in fresh)
    with pytest.raises(InvalidArgumentError, match="lean engine and no on_epoch"):
        train_bc(flat, demos(flat, 6), seed=3, config=config, engine="imitation", resume=path)


def test_a_killed_gru_tuning_skips_the_configurations_it_finished_and_chooses_the_same(tmp_path, monkeypatch):
    import policies.recurrent
    from policies.recurrent import tune_recurrent_bc
    from policies.resume import take_carried_cpu

    nohint = env_id("panda", 1, "NoHint")
    grid = {"hidden_sizes": (16, 32), "lrs": (1e-3, 3e-4), "epochs": 4, "select_every": 2, "n_val_episodes": 3}
    through, chosen = tune_recurrent_bc(nohint, list(demos(nohint, 4)), val_seed=77, seed=0, **grid)
    trained = []
    train = policies.recurrent.train_recurrent_bc

    def train_then_die(*args, **kwargs):
        if len(trained) == 2:
            raise _Killed
        trained.append((kwargs["hidden_size"], kwargs["lr"]))
        return train(*args, **kwargs)

    monkeypatch.setattr(policies.recurrent, "train_recurrent_bc", train_then_die)
    folder = tmp_path / "search"
    with pytest.raises(_Killed):
        tune_recurrent_bc(nohint, list(demos(nohint, 4)), val_seed=77, seed=0, resume=folder, **grid)
    assert (folder / "search.json").is_file() and trained == [(16, 1e-3), (16, 3e-4)]
    spent = json.loads((folder / "search.json").read_text())["cpu_seconds"]
    assert spent > 0  # what the killed search had spent, for the cell that goes on with it
    take_carried_cpu()
    monkeypatch.setattr(
        policies.recurrent, "train_recurrent_bc", lambda *a, **kw: trained.append(kw["hidden_size"]) or train(*a, **kw)
    )
    resumed, again = tune_recurrent_bc(nohint, list(demos(nohint, 4)), val_seed=77, seed=0, resume=folder, **grid)
    assert again == chosen and not folder.exists()
    assert take_carried_cpu() >= spent
    assert trained[2:] == ([32, 32] if chosen.val_success < 1.0 else []), (
        "the finished configurations are not trained again"
    )
    a, b = through.module.state_dict(), resumed.module.state_dict()
    assert all(th.equal(a[k], b[k]) for k in a) and through.train_stats == resumed.train_stats


def test_a_bad_resume_interval_is_a_typed_error_naming_the_variable(tmp_path, monkeypatch):
    from policies.resume import ResumePoint
    from seqreach_gym.errors import InvalidArgumentError

    for bad in ("soon", "-1", "nan"):
        monkeypatch.setenv("SEQREACH_RESUME_EVERY_S", bad)
        with pytest.raises(
            InvalidArgumentError,
            match=f"SEQREACH_RESUME_EVERY_S in the environment\\) must be a number of seconds >= 0, got '{bad}'",
        ):
            ResumePoint(tmp_path / "p.pt", {})
    monkeypatch.setenv("SEQREACH_RESUME_EVERY_S", "2.5")
    assert ResumePoint(tmp_path / "p.pt", {}).every_s == 2.5


def test_the_checkpoint_registry_names_classes_that_exist_and_the_recurrent_cells_it_checks():
    """The registry is entry points (no agent import in checkpoints); each resolves, and the cell names checked in a
    header are the sequence policies' own."""
    from policies.checkpoints import AGENT_KINDS, agent_class
    from policies.config import RECURRENT_CELL_NAMES
    from policies.recurrent import RECURRENT_CELLS

    assert all(callable(getattr(agent_class(kind), "from_checkpoint", None)) for kind in AGENT_KINDS)
    assert tuple(RECURRENT_CELLS) == RECURRENT_CELL_NAMES
