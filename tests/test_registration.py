import os
import subprocess
import sys
import warnings

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import seqreach_gym
from seqreach_gym import ARMS, REGISTERED_DEPTHS, base_env_ids, env_id


def test_registered_ids_are_arms_times_depths():
    registered = {i for i in gym.registry if i.startswith("SeqReach-") and i.count("-") == 3}
    expected = {f"SeqReach-{arm}-K{k}-v0" for arm in ARMS for k in (1, 2, 3, 4)}
    assert registered == expected == set(base_env_ids())
    assert REGISTERED_DEPTHS == (1, 2, 3, 4)


def test_register_again_is_silent():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        seqreach_gym.register_envs()


@pytest.mark.parametrize("name", base_env_ids())
def test_env_checkers_pass(name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(name)
        gym_check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)
        env.close()


def test_plain_gymnasium_import_finds_ids():
    code = (
        "import warnings; warnings.simplefilter('error');"
        "import gymnasium as gym;"
        f"env = gym.make({env_id('panda', 3)!r}); obs, info = env.reset(seed=0);"
        "assert env.unwrapped.depth == 3; print('ok')"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=os.environ, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().endswith("ok")
