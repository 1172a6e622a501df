"""Reading the bare env's Dict observation: the one place that knows its keys and shapes."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from seqreach_gym.errors import InvalidTypeError

REQUIRED_KEYS = ("observation", "achieved_goal", "desired_goal", "targets", "active_index")


@dataclass(frozen=True)
class DictObs:
    """The bare SeqReach observation space of an env, and the sizes the views derive from it.

    Attributes:
        space: The env's Dict observation space.
        n_joints: Driven joints n (``observation`` holds qpos, qvel, ee_pos: 2n + 3).
        depth: Task depth K (``targets`` holds 3K coordinates).
    """

    space: spaces.Dict
    n_joints: int
    depth: int

    @classmethod
    def of(cls, env: gym.Env) -> DictObs:
        """The env's Dict space, or TypeError if it is not a bare SeqReach observation."""
        space = env.observation_space
        if not isinstance(space, spaces.Dict) or any(k not in space.spaces for k in REQUIRED_KEYS):
            raise InvalidTypeError(
                f"SeqReach observation wrappers wrap a bare SeqReach env (Dict with keys {REQUIRED_KEYS}); "
                f"got {space}. Apply one agent wrapper per env."
            )
        return cls(space, (space["observation"].shape[0] - 3) // 2, space["targets"].shape[0] // 3)

    def proprioception_fields(self) -> list[tuple[str, int]]:
        return [("qpos", self.n_joints), ("qvel", self.n_joints), ("ee_pos", 3)]

    @property
    def offset_span(self) -> np.ndarray:
        """Bound on any target-minus-end-effector offset."""
        return self.space["desired_goal"].high - self.space["achieved_goal"].low

    def box(self, *extra: tuple[np.ndarray, np.ndarray]) -> spaces.Box:
        """float32 Box of the proprioception followed by ``extra`` (low, high) blocks."""
        blocks = [(self.space["observation"].low, self.space["observation"].high), *extra]
        low = np.concatenate([np.asarray(lo, dtype=np.float64).ravel() for lo, _ in blocks]).astype(np.float32)
        high = np.concatenate([np.asarray(hi, dtype=np.float64).ravel() for _, hi in blocks]).astype(np.float32)
        return spaces.Box(low, high, dtype=np.float32)
