import gymnasium as gym
import numpy as np
import pytest

from policies.demos import collect_demos, load_demos, save_demos
from policies.evaluation import evaluate
from policies.expert import DLSExpert
from seqreach_gym import SOURCE_ARMS, TaskKey, env_id
from seqreach_gym.errors import DemoFormatError


@pytest.mark.parametrize("depth", [1, 2])
@pytest.mark.parametrize("arm", SOURCE_ARMS)
def test_expert_solves_source_arms(arm, depth):
    assert evaluate(DLSExpert, env_id(arm, depth), n_episodes=10, seed=0).success_rate >= 0.9


def test_the_channel_readers_steer_on_what_each_coding_carries():
    import functools

    from policies.expert import CodedChannelExpert
    from seqreach_gym.errors import InvalidArgumentError

    key = TaskKey("panda", 2)
    exact = evaluate(DLSExpert, key, n_episodes=6, seed=3)
    structured = evaluate(functools.partial(CodedChannelExpert, coding="AgentPointer"), key, n_episodes=6, seed=3)
    assert exact.to_dict() == structured.to_dict(), "the structured channel is the exact offset"
    token = evaluate(functools.partial(CodedChannelExpert, coding="Token"), key, n_episodes=6, seed=3)
    assert token.success_rate == 1.0 and token.lengths.sum() > exact.lengths.sum(), "snapped directions take longer"
    env = gym.make(env_id("panda", 2))
    env.reset(seed=0)
    reader = CodedChannelExpert(env, "Latent")
    offset = np.array([0.01, -0.02, 0.03])
    np.testing.assert_allclose(reader.channel(offset), reader.codebook.decode(reader.codebook.encode(offset)))
    assert not np.allclose(reader.channel(offset), offset), "eight centroids lose the small offset"
    with pytest.raises(InvalidArgumentError, match="AgentPointer, Token, Latent.*'Hint'"):
        CodedChannelExpert(env, "Hint")


def test_demos_are_successful_deterministic_and_round_trip(tmp_path):
    demos = collect_demos(env_id("panda", 2), 4, seed=11)
    assert len(demos) == 4
    for traj in demos:
        assert traj.terminal and len(traj) < 180
        assert traj.obs.get("active_index")[-2, 0] == 1  # the last step is on the second subgoal
    again = collect_demos(env_id("panda", 2), 4, seed=11)
    assert all(a == b for a, b in zip(demos, again, strict=True))
    path = save_demos(demos, tmp_path / "demos.npz", key=env_id("panda", 2))
    loaded, key = load_demos(path)
    assert key == TaskKey("panda", 2)
    assert all(a == b for a, b in zip(demos, loaded, strict=True))
    assert not list(tmp_path.glob("*.tmp")), "no temp file is left behind"


def test_corrupt_and_pickled_demo_files_are_refused(tmp_path):
    truncated = tmp_path / "truncated.npz"
    save_demos(collect_demos(env_id("panda", 1), 1, seed=0), truncated, key=TaskKey("panda", 1))
    truncated.write_bytes(truncated.read_bytes()[:100])
    with pytest.raises(DemoFormatError):
        load_demos(truncated)
    pickled = tmp_path / "pickled.npz"
    np.savez(pickled, meta=np.array([{"evil": object()}], dtype=object))
    with pytest.raises(DemoFormatError):
        load_demos(pickled)


@pytest.mark.parametrize("view", ["Hint", "NoHint", "AgentPointer", "Token", "Latent", "HintNoTargets"])
def test_views_derived_from_bare_demos_equal_recording_through_the_wrapper(view):
    from policies.demos import view_demos

    bare = collect_demos(TaskKey("kinova_gen3", 3), 3, seed=4)
    derived = view_demos(bare, TaskKey("kinova_gen3", 3, view))
    recorded = collect_demos(TaskKey("kinova_gen3", 3, view), 3, seed=4)
    for a, b in zip(derived, recorded, strict=True):
        np.testing.assert_array_equal(a.obs, b.obs)
        np.testing.assert_array_equal(a.acts, b.acts)
        assert [dict(i) for i in a.infos] == [dict(i) for i in b.infos]


def test_an_expert_that_rarely_succeeds_is_a_typed_error(monkeypatch):
    from policies import demos as demos_module
    from seqreach_gym.errors import ExpertFailureError

    monkeypatch.setattr(demos_module, "MAX_ATTEMPTS_PER_DEMO", 0)
    with pytest.raises(ExpertFailureError, match="too few to collect"):
        collect_demos(TaskKey("ur10e", 4), 50, seed=0, target_sampling="workspace")


def test_demos_do_not_depend_on_batch_size_and_fewer_are_a_prefix_of_more():
    few = collect_demos(TaskKey("sawyer", 2, "NoHint"), 5, seed=9, batch=1)
    many = collect_demos(TaskKey("sawyer", 2, "NoHint"), 12, seed=9, batch=16)
    for a, b in zip(few, many[:5], strict=True):
        np.testing.assert_array_equal(a.obs, b.obs)
        np.testing.assert_array_equal(a.acts, b.acts)
    other = collect_demos(TaskKey("sawyer", 2, "NoHint"), 5, seed=10)
    assert not np.array_equal(other[0].acts, few[0].acts)
