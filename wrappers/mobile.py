"""The views of the mobile-body tasks: a body-invariant base view (Goto), and the composite task's two."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from seqreach_gym._spec import SettableSpec
from seqreach_gym.goto import rotate_to_body
from wrappers.layout import ObservationLayout
from wrappers.plan import ReachPlan
from wrappers.skill import PlanObservation

VELOCITY_BOUND = 10.0
POSITION_BOUND = 20.0


def base_features(x: float, y: float, yaw: float, velocity: np.ndarray, waypoint: np.ndarray) -> np.ndarray:
    """The active waypoint's error in the base frame, its length, and the base-frame velocity."""
    error = rotate_to_body(yaw, np.asarray(waypoint[:2]) - (x, y))
    return np.concatenate((error, [np.linalg.norm(error)], velocity))


BASE_LAYOUT = [("waypoint_error", 2), ("waypoint_distance", 1), ("base_velocity", 3)]
BASE_BOX = (
    np.array([-POSITION_BOUND] * 2 + [0] + [-VELOCITY_BOUND] * 3),
    np.array([POSITION_BOUND] * 3 + [VELOCITY_BOUND] * 3),
)


class BaseFrameObservation(PlanObservation):
    """The locomotion skill's view of a ``Goto`` task: nothing a body owns, so one skill serves every base.

    Layout (float32, length 6 for every body and K; also ``self.layout``):
    ``waypoint_error`` (2, the plan's active waypoint minus the base, in the
    base frame), ``waypoint_distance`` (1), ``base_velocity`` (3, forward, left,
    turn). The plan advances its own pointer on the base's floor point and the
    public threshold, as every plan view does.
    """

    body_invariant = True
    observes_batches = False  # its own _observe, for a task the batch does not step

    def __init__(self, env: gym.Env, plan_depth: int | None = None, pointer: str = "agent"):
        super().__init__(env, plan_depth, pointer)
        self.layout = ObservationLayout.of(BASE_LAYOUT)
        self.observation_space = spaces.Box(
            BASE_BOX[0].astype(np.float32), BASE_BOX[1].astype(np.float32), dtype=np.float32
        )

    def _channel_space(self, dict_obs):
        return [], []

    def _observe(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        target = self.skill_target(observation)
        state = observation["observation"]
        return base_features(state[0], state[1], state[2], state[3:6], target).astype(np.float32)


class ComposedObservation(SettableSpec, gym.Wrapper):
    """The composed agent's view of ``WalkReach``: the plan ``goto`` then ``reach`` picks which skill acts.

    Layout (float32, length ``6 + (2n + 9) + 1``; also ``self.layout``): the
    locomotion skill's ``BaseFrame`` features (6) of the waypoint, the
    manipulation skill's ``AgentPointer`` features of the reach target in the
    body frame (``qpos``, ``qvel``, ``ee_pos``, ``active_target``,
    ``active_error``: exactly what the fixed-base arm task's view holds), and
    ``phase`` (the plan's own pointer: 0 goto, 1 reach). The plan advances on the
    agent's own observation (the base's floor point, then the hand) and the
    task's public thresholds; it never reads the env's phase.
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        n = (env.observation_space["arm"].shape[0] - 3) // 2
        self.n_joints = n
        self.thresholds = np.asarray(env.unwrapped.thresholds, dtype=np.float64)
        self.layout = ObservationLayout.of(
            [
                *BASE_LAYOUT,
                ("qpos", n),
                ("qvel", n),
                ("ee_pos", 3),
                ("active_target", 3),
                ("active_error", 3),
                ("phase", 1),
            ]
        )
        size = self.layout.size
        self.observation_space = spaces.Box(-1e3, 1e3, (size,), dtype=np.float32)
        self.plan: ReachPlan | None = None

    def _point(self, observation) -> np.ndarray:
        if self.plan.active_index == 0:
            x, y = observation["base"][:2]
            return np.array([x, y, 0.0])
        return observation["arm"][-3:]

    def _observe(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        x, y, yaw = observation["base"][:3]
        base = base_features(x, y, yaw, observation["base"][3:6], self.plan.subgoals[0].target)
        arm = observation["arm"]
        ee, target = arm[-3:], self.plan.subgoals[1].target
        return np.concatenate((base, arm, target, target - ee, [self.plan.active_index]), dtype=np.float32)

    def reset(self, **kwargs) -> tuple[np.ndarray, dict[str, Any]]:
        observation, info = self.env.reset(**kwargs)
        self.plan = ReachPlan.from_targets(observation["targets"], self.thresholds, depth=2)
        info["agent_pointer"] = self.plan.active_index
        return self._observe(observation), info

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        self.plan.update(self._point(observation))
        info["agent_pointer"] = self.plan.active_index
        return self._observe(observation), reward, terminated, truncated, info


class MonolithObservation(SettableSpec, gym.ObservationWrapper):
    """A monolithic policy's view of ``WalkReach``: everything flat, with the env's phase (oracle-fed).

    Layout (float32, length ``6 + 2n + 3 + 3 + 3 + 3 + 1``; also ``self.layout``):
    ``base`` (x, y, yaw, vx, vy, wz), ``qpos``, ``qvel``, ``ee_pos`` (body frame),
    ``waypoint`` (3), ``reach_target`` (3, body frame), ``active_error`` (3, the
    active phase's goal minus its point) and ``phase`` (the env's, 0 or 0.5).
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        n = (env.observation_space["arm"].shape[0] - 3) // 2
        self.layout = ObservationLayout.of(
            [
                ("base", 6),
                ("qpos", n),
                ("qvel", n),
                ("ee_pos", 3),
                ("waypoint", 3),
                ("reach_target", 3),
                ("active_error", 3),
                ("phase", 1),
            ]
        )
        self.observation_space = spaces.Box(-1e3, 1e3, (self.layout.size,), dtype=np.float32)

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        error = observation["desired_goal"] - observation["achieved_goal"]
        return np.concatenate(
            (
                observation["base"],
                observation["arm"],
                observation["waypoint"],
                observation["reach_target"],
                error,
                observation["active_index"] / 2,
            ),
            dtype=np.float32,
        )
