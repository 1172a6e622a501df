"""Rendering: copies and pickles of a rendered env, headless defaults, and a closed viewer's resources.

Each test keeps the number of the defect it pins in its docstring (round one: 1-12, round two: D1-D27)."""

import copy
import os
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from runs import ROOT

from seqreach_gym import SeqReachEnv


def test_rendered_env_deepcopies_and_pickles_without_noise(capfd):
    """Round one, 11: a rendered env copies and pickles."""
    env = SeqReachEnv("panda", 2, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    for clone in (copy.deepcopy(env), pickle.loads(pickle.dumps(env))):
        np.testing.assert_array_equal(clone.data.qpos, env.data.qpos)
        np.testing.assert_array_equal(clone.render(), frame)
        clone.close()
    env.close()
    assert "Traceback" not in capfd.readouterr().err


def test_human_render_without_a_display_fails_politely_and_check_env_passes():
    """Issue 18: a clear error, and the env checker passes."""
    code = (
        "import gymnasium as gym\n"
        "from gymnasium.utils.env_checker import check_env\n"
        "from seqreach_gym.errors import RenderUnavailableError\n"
        "try:\n"
        "    gym.make('SeqReach-panda-K1-v0', render_mode='human')\n"
        "except RenderUnavailableError as e:\n"
        "    assert 'rgb_array' in str(e)\n"
        "else:\n"
        "    raise SystemExit('no error')\n"
        "env = gym.make('SeqReach-panda-K1-v0')\n"
        "assert env.metadata['render_modes'] == ['rgb_array']\n"
        "check_env(env.unwrapped)\n"
        "print('ok')\n"
    )
    environ = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environ, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip().endswith("ok")


def test_d11_a_closed_rendered_env_frees_its_viewer_without_a_garbage_collection():
    """Round two, D11."""
    import gc
    import weakref

    env = gym.make("SeqReach-panda-K1-v0", render_mode="rgb_array")
    env.reset(seed=0)
    assert env.render().shape[-1] == 3
    viewer = weakref.ref(env.unwrapped._renderer._get_viewer("rgb_array"))
    gc.disable()
    try:
        env.close()
        del env
        assert viewer() is None, "the viewer is kept alive by a reference cycle"
    finally:
        gc.enable()


@pytest.mark.parametrize("gl, expected", [(None, "(480, 480, 3)"), ("glfw", "RenderUnavailableError")])
def test_d26_headless_rendering_defaults_to_egl_or_says_what_to_set(gl, expected):
    """Round two, D26."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    if gl:
        env["MUJOCO_GL"] = gl
    code = (
        "import gymnasium as gym\nfrom seqreach_gym.errors import RenderUnavailableError\n"
        "env = gym.make('SeqReach-panda-K1-v0', render_mode='rgb_array'); env.reset(seed=0)\n"
        "try:\n    print(env.render().shape)\nexcept RenderUnavailableError as exc:\n    "
        "print('RenderUnavailableError', exc)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120, cwd=ROOT
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert expected in result.stdout, result.stdout
    if gl:
        assert "set MUJOCO_GL=egl" in result.stdout
