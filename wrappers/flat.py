"""The flat agents' observations: the full depth-K observation, with or without the hint."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from seqreach_gym._spec import SettableSpec
from wrappers._dict_obs import DictObs
from wrappers.layout import ObservationLayout


class NoHintObservation(SettableSpec, gym.ObservationWrapper):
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

    observes_batches = True  # ``observation`` takes a batch too (wrappers.batch steps many envs through it)

    def __init__(self, env: gym.Env):
        super().__init__(env)
        dict_obs = DictObs.of(env)
        self._depth = dict_obs.depth
        targets = dict_obs.space["targets"]
        fields, bounds = self._extra(dict_obs)
        self.layout = ObservationLayout.of(
            [*dict_obs.proprioception_fields(), ("targets", 3 * dict_obs.depth), *fields]
        )
        self.observation_space = dict_obs.box((targets.low, targets.high), *bounds)

    def _extra(self, dict_obs: DictObs) -> tuple[list[tuple[str, int]], list[tuple[np.ndarray, np.ndarray]]]:
        """Fields and (low, high) bounds after the targets: none for the reactive view."""
        return [], []

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The view of one bare observation, or of a batch of them (every entry with a leading axis)."""
        return np.concatenate((observation["observation"], observation["targets"]), axis=-1, dtype=np.float32)


class HintObservation(NoHintObservation):
    """The oracle-flat agent's view: NoHint plus the progress state the env hands over.

    Layout (float32, length ``2n + 3 + 3K + 4``; also ``self.layout``):
    ``qpos`` (n), ``qvel`` (n), ``ee_pos`` (3), ``targets`` (3K),
    ``active_error`` (3, active target minus end effector), ``subgoal_index``
    (1, the env's active index divided by K).
    """

    def _extra(self, dict_obs):
        span = dict_obs.offset_span
        return [("active_error", 3), ("subgoal_index", 1)], [(-span, span), (np.zeros(1), np.ones(1))]

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        error = observation["desired_goal"] - observation["achieved_goal"]
        index = observation["active_index"] / self._depth
        return np.concatenate(
            (observation["observation"], observation["targets"], error, index), axis=-1, dtype=np.float32
        )


class NoHintOffsetsObservation(NoHintObservation):
    """A diagnostic view, not an agent of the paper: the reactive view plus every target's offset from the end effector.

    Layout (float32, length ``2n + 3 + 6K``; also ``self.layout``):
    ``qpos`` (n), ``qvel`` (n), ``ee_pos`` (3), ``targets`` (3K, in order),
    ``target_offsets`` (3K: target k minus the end effector, in the targets' order).

    It carries no progress state (nothing says which subgoal is active, so the
    aliasing of NoHint stays), and at K = 1 it holds the deliberative skill's
    features: the reactive view plus the active target's offset. It tests whether
    the depth-1 control's gap comes from the offset's feature form rather than
    from information the reactive agent lacks.
    """

    def _extra(self, dict_obs):
        span = np.tile(dict_obs.offset_span, dict_obs.depth)
        return [("target_offsets", 3 * dict_obs.depth)], [(-span, span)]

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        targets = observation["targets"]
        by_target = targets.reshape(*targets.shape[:-1], self._depth, 3)
        offsets = (by_target - observation["achieved_goal"][..., None, :]).reshape(targets.shape)
        return np.concatenate((observation["observation"], targets, offsets), axis=-1, dtype=np.float32)


class HintNoTargetsObservation(NoHintObservation):
    """A diagnostic view, not an agent of the paper: the oracle's progress state without the target block.

    Layout (float32, length ``2n + 3 + 4``; also ``self.layout``):
    ``qpos`` (n), ``qvel`` (n), ``ee_pos`` (3), ``active_error`` (3),
    ``subgoal_index`` (1). It tests whether the oracle-flat agent's deficit
    comes from the 3K per-episode-constant target coordinates it also sees.
    """

    def __init__(self, env: gym.Env):
        gym.ObservationWrapper.__init__(self, env)
        dict_obs = DictObs.of(env)
        self._depth = dict_obs.depth
        span = dict_obs.offset_span
        self.layout = ObservationLayout.of(
            [*dict_obs.proprioception_fields(), ("active_error", 3), ("subgoal_index", 1)]
        )
        self.observation_space = dict_obs.box((-span, span), (np.zeros(1), np.ones(1)))

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        error = observation["desired_goal"] - observation["achieved_goal"]
        index = observation["active_index"] / self._depth
        return np.concatenate((observation["observation"], error, index), axis=-1, dtype=np.float32)
