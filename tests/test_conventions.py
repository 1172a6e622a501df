"""Conventions a Gymnasium user relies on: the vector constructors accept every kind of id the suite registers."""

import gymnasium as gym
import numpy as np
import pytest


def _kind(env_id: str) -> tuple[str, str | None, bool]:
    """(family, view or None, depth-free) of a registered id such as ``SeqReach-panda-K2-NoHint-v0``."""
    family, _body, *middle, _version = env_id.split("-")
    depth_free = not (middle and middle[0][:1] == "K" and middle[0][1:].isdigit())
    view = middle if depth_free else middle[1:]
    return family, (view[0] if view else None), depth_free


KINDS = {}
for _id in sorted(gym.registry):
    if _id.split("-")[0] in ("SeqReach", "Goto", "WalkReach"):
        KINDS.setdefault(_kind(_id), _id)
IDS = sorted(KINDS.values())


def test_the_sample_holds_one_id_of_every_kind():
    assert _kind("SeqReach-panda-K2-NoHint-v0") == ("SeqReach", "NoHint", False)
    assert _kind("SeqReach-panda-NoHint-v0") == ("SeqReach", "NoHint", True)
    assert _kind("WalkReach-g1-v0") == ("WalkReach", None, True)
    views = {view for family, view, _ in KINDS if family == "SeqReach"}
    assert {None, "Hint", "NoHint", "AgentPointer", "Token", "Latent"} <= views
    assert {depth_free for family, _, depth_free in KINDS if family == "SeqReach"} == {True, False}


@pytest.mark.parametrize("mode", ["sync", "async"])
@pytest.mark.parametrize("env_id", IDS)
def test_make_vec_builds_resets_and_steps_every_kind_of_id(env_id, mode):
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode=mode)
    try:
        observations, _ = envs.reset(seed=0)
        single = gym.make(env_id)
        first, _ = single.reset(seed=0)
        single.close()
        if isinstance(first, dict):
            assert all(np.allclose(observations[k][0], first[k]) for k in first)
        else:
            assert np.allclose(observations[0], first)
        envs.step(envs.action_space.sample())
    finally:
        envs.close()


def test_the_console_script_answers_help_and_the_package_ships_its_typing_marker():
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    script = shutil.which("seqreach-bench") or str(Path(sys.executable).with_name("seqreach-bench"))
    result = subprocess.run([script, "--help"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and "usage: seqreach-bench" in result.stdout and "--profile" in result.stdout
    root = Path(__file__).resolve().parents[1]
    assert all(
        (root / package / "py.typed").is_file() for package in ("seqreach_gym", "policies", "wrappers", "benchmarks")
    )
    assert (
        "Apache License" in (root / "LICENSE").read_text()
        and "preferred-citation" in (root / "CITATION.cff").read_text()
    )


def test_the_standard_render_arguments_are_taken_and_checked():
    from seqreach_gym.errors import InvalidArgumentError

    small = gym.make("SeqReach-panda-K1-NoHint-v0", render_mode="rgb_array", width=64, height=48)
    small.reset(seed=0)
    assert small.render().shape == (48, 64, 3)
    default = gym.make("SeqReach-panda-K1-v0", render_mode="rgb_array")  # the shared model keeps its own size
    default.reset(seed=0)
    assert default.render().shape == (480, 480, 3)
    for kwargs, message in (
        ({"camera_name": "nope"}, "not a camera of this model"),
        ({"width": 0}, "width must be an int"),
        ({"camera_id": 0, "camera_name": "x"}, "not both"),
    ):
        with pytest.raises(InvalidArgumentError, match=message):
            gym.make("SeqReach-panda-K1-v0", render_mode="rgb_array", **kwargs)


def _steps_to_truncation(env, limit: int = 1000) -> int:
    env.reset(seed=0)
    still = np.zeros(env.action_space.shape, dtype=np.float32)  # never reaches a target: the episode can only truncate
    for step in range(1, limit + 1):
        _, _, terminated, truncated, _ = env.step(still)
        assert not terminated
        if truncated:
            return step
    return limit + 1


@pytest.mark.parametrize("steps", [20, 150])
@pytest.mark.parametrize("env_id", ["SeqReach-panda-K1-v0", "SeqReach-panda-K1-NoHint-v0"])
def test_max_episode_steps_of_gym_make_sets_when_an_episode_truncates(env_id, steps):
    env = gym.make(env_id, max_episode_steps=steps)
    assert env.spec.max_episode_steps == steps and env.unwrapped.truncates_itself is False
    assert _steps_to_truncation(env) == steps  # 150 > the registered 90: the env does not cut it short


@pytest.mark.parametrize("env_id", ["SeqReach-panda-v0", "SeqReach-panda-NoHint-v0"])
def test_a_depth_free_id_reports_and_applies_its_depths_limit(env_id):
    env = gym.make(env_id, depth=3)
    assert env.spec.max_episode_steps == 270 and _steps_to_truncation(env) == 270
    assert gym.make(env_id, depth=1, max_episode_steps=40).spec.max_episode_steps == 40
    assert _steps_to_truncation(gym.make(env_id, depth=1, max_episode_steps=40)) == 40
    envs = gym.make_vec(env_id, num_envs=2, depth=2)
    try:
        envs.reset(seed=0)
        ends = [envs.step(np.zeros(envs.action_space.shape, dtype=np.float32))[3] for _ in range(180)]
        assert [bool(t.all()) for t in ends].index(True) == 179
    finally:
        envs.close()
