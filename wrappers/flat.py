"""The flat agents' observations: the full depth-K observation, with or without the hint."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from wrappers._dict_obs import as_float32_box, check_seqreach_space, proprioception_fields
from wrappers.layout import ObservationLayout


class NoHintObservation(gym.ObservationWrapper):
    """The reactive agent's view: configuration and all K targets, no progress state.

    Layout (float32, length ``2n + 3 + 3K``; also ``self.layout``):
    ``qpos`` (n), ``qvel`` (n), ``ee_pos`` (3), ``targets`` (3K, in order).

    Nothing here says which subgoal is active: two states that differ only in
    the active subgoal give identical observations (the perceptual aliasing of
    the paper for K >= 2).

    Example:
        >>> env = gym.make("SeqReach-panda-K3-NoHint-v0")
        >>> obs, _ = env.reset(seed=0)
        >>> obs[env.get_wrapper_attr("layout")["targets"]].shape
        (9,)
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        space = check_seqreach_space(env)
        n_joints = (space["observation"].shape[0] - 3) // 2
        depth = space["targets"].shape[0] // 3
        self.layout = ObservationLayout.of([*proprioception_fields(n_joints), *self._extra_fields(depth)])
        lows, highs = [space["observation"].low, space["targets"].low], [space["observation"].high, space["targets"].high]
        extra_low, extra_high = self._extra_bounds(space)
        self.observation_space = as_float32_box(lows + extra_low, highs + extra_high)
        self._depth = depth

    def _extra_fields(self, depth: int) -> list[tuple[str, int]]:
        return [("targets", 3 * depth)]

    def _extra_bounds(self, space) -> tuple[list[np.ndarray], list[np.ndarray]]:
        return [], []

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate((observation["observation"], observation["targets"]), dtype=np.float32)


class HintObservation(NoHintObservation):
    """The oracle-flat agent's view: NoHint plus the progress state the env hands over.

    Layout (float32, length ``2n + 3 + 3K + 4``; also ``self.layout``):
    ``qpos`` (n), ``qvel`` (n), ``ee_pos`` (3), ``targets`` (3K),
    ``active_error`` (3, active target minus end effector), ``subgoal_index``
    (1, the env's active index divided by K).
    """

    def _extra_fields(self, depth: int) -> list[tuple[str, int]]:
        return [("targets", 3 * depth), ("active_error", 3), ("subgoal_index", 1)]

    def _extra_bounds(self, space) -> tuple[list[np.ndarray], list[np.ndarray]]:
        span = space["desired_goal"].high - space["achieved_goal"].low
        return [-span, np.zeros(1)], [span, np.ones(1)]

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        error = observation["desired_goal"] - observation["achieved_goal"]
        index = observation["active_index"] / self._depth
        return np.concatenate((observation["observation"], observation["targets"], error, index), dtype=np.float32)
