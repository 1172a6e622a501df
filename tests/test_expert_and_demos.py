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
