"""Reading the bare env's Dict observation: the one place that knows its keys."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

REQUIRED_KEYS = ("observation", "achieved_goal", "desired_goal", "targets", "active_index")


def check_seqreach_space(env: gym.Env) -> spaces.Dict:
    """The env's Dict observation space, or TypeError if it is not a bare SeqReach observation."""
    space = env.observation_space
    if not isinstance(space, spaces.Dict) or any(k not in space.spaces for k in REQUIRED_KEYS):
        raise TypeError(
            f"SeqReach observation wrappers wrap a bare SeqReach env (Dict with keys {REQUIRED_KEYS}); "
            f"got {space}. Apply one agent wrapper per env."
        )
    return space


def proprioception_bounds(space: spaces.Dict) -> tuple[np.ndarray, np.ndarray]:
    box = space["observation"]
    return box.low, box.high


def as_float32_box(lows: list[np.ndarray], highs: list[np.ndarray]) -> spaces.Box:
    low = np.concatenate([np.asarray(x, dtype=np.float64).ravel() for x in lows]).astype(np.float32)
    high = np.concatenate([np.asarray(x, dtype=np.float64).ravel() for x in highs]).astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def proprioception_fields(n_joints: int) -> list[tuple[str, int]]:
    return [("qpos", n_joints), ("qvel", n_joints), ("ee_pos", 3)]
