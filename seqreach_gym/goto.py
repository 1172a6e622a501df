"""Depth-K base navigation: a legged body's base visits K planar waypoints in order (paper §4.7)."""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from seqreach_gym.keys import validate_depth
from seqreach_gym.models import BaseModel, load_base_model
from seqreach_gym.registration import max_episode_steps
from seqreach_gym.subgoal_env import SubgoalEnv, check_render_mode, check_reward_type, checked_float

POSITION_BOUND = 10.0
VELOCITY_BOUND = 10.0


def yaw_of(quaternion: np.ndarray) -> float:
    w, x, y, z = quaternion
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def rotate_to_body(yaw: float, vector_xy: np.ndarray) -> np.ndarray:
    """A world-frame planar vector in the base frame."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * vector_xy[0] + s * vector_xy[1], -s * vector_xy[0] + c * vector_xy[1]])


class KinematicBaseMover:
    """Moves a body's free joint with a commanded planar velocity in the base frame, integrated by MuJoCo.

    Each control step sets the free joint's velocity (linear in the world frame,
    angular about the base's own z) from the command and integrates the pose
    with ``mujoco.mj_integratePos`` over ``dt``; the base stays level at its
    standing height, the legs at their standing pose. Nothing walks: the paper's
    navigation phase is the same kind of kinematic base mover.
    """

    def __init__(self, base: BaseModel, max_speed: float, max_turn_rate: float):
        self.base, self.max_speed, self.max_turn_rate = base, max_speed, max_turn_rate
        self._qvel = np.zeros(base.model.nv)
        self.velocity = np.zeros(3)  # (vx, vy, wz) in the base frame, as last commanded

    def pose(self, data: mujoco.MjData) -> tuple[float, float, float]:
        a = self.base.free_qpos_adr
        return float(data.qpos[a]), float(data.qpos[a + 1]), yaw_of(data.qpos[a + 3 : a + 7])

    def move(self, data: mujoco.MjData, command: np.ndarray, dt: float) -> None:
        """``command`` is (vx, vy, wz) normalized to [-1, 1]."""
        vx, vy = command[0] * self.max_speed, command[1] * self.max_speed
        wz = command[2] * self.max_turn_rate
        _, _, yaw = self.pose(data)
        c, s = math.cos(yaw), math.sin(yaw)
        d = self.base.free_dof_adr
        self._qvel[:] = 0.0
        self._qvel[d : d + 3] = (c * vx - s * vy, s * vx + c * vy, 0.0)
        self._qvel[d + 5] = wz
        mujoco.mj_integratePos(self.base.model, data.qpos, self._qvel, dt)
        self.velocity = np.array([vx, vy, wz])


class GotoEnv(SubgoalEnv):
    """Visit K planar waypoints in order with a legged body's base (kinematic base mover).

    ## Description
    An episode samples K waypoints on the floor (each 0.5 to 2 m from the one
    before, inside a 3 m arena); the active subgoal advances when the base is
    within ``success_threshold`` (0.15 m) of it, and the episode succeeds when all
    K are visited in order. The legs hold their standing pose: the base is moved
    kinematically (:class:`KinematicBaseMover`).

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: the commanded base velocity in the base frame,
    (forward, left, turn), scaled by ``max_speed`` (m/s) and ``max_turn_rate`` (rad/s).

    ## Observation Space
    The arm tasks' Dict layout with the base's planar pose as its "joints", so
    every agent view applies: ``observation`` = (x, y, yaw, vx, vy, wz, x, y, 0)
    (pose, base-frame velocity, the base's floor point), ``achieved_goal`` = the
    base's floor point, ``desired_goal`` = the active waypoint, ``targets`` (3K),
    ``active_index`` (1).

    ## Rewards, Episode End
    As the arm tasks (``reward_type``: ``"dense"``, ``"sparse"`` or ``"cumulative"``,
    see :class:`~seqreach_gym.subgoal_env.SubgoalEnv`); terminates on the last
    waypoint, truncates after 150 K steps of 40 ms.

    ## Arguments
    ``body`` (a name of :data:`seqreach_gym.bases.BASES`), ``depth`` (K >= 1),
    ``success_threshold`` (m, 0.15), ``max_speed`` (m/s, 0.5), ``max_turn_rate``
    (rad/s, 1.0), ``control_dt`` (s, 0.04), ``subgoal_bonus`` (1.0),
    ``reward_type`` (``"dense"``), ``render_mode`` (``"rgb_array"``, or ``"human"`` with a display).
    """

    def __init__(
        self,
        body: str = "go2",
        depth: int = 1,
        *,
        success_threshold: float = 0.15,
        max_speed: float = 0.5,
        max_turn_rate: float = 1.0,
        control_dt: float = 0.04,
        subgoal_bonus: float = 1.0,
        reward_type: str = "dense",
        target_sampling: str = "near_home",
        render_mode: str | None = None,
        width: int | None = None,
        height: int | None = None,
        camera_id: int | None = None,
        camera_name: str | None = None,
    ):
        self.depth = validate_depth(depth)
        self.success_threshold = checked_float("success_threshold", success_threshold, positive=True)
        self.control_dt = checked_float("control_dt", control_dt, positive=True)
        self.subgoal_bonus = checked_float("subgoal_bonus", subgoal_bonus)
        self.reward_type = check_reward_type(reward_type)
        self.target_sampling = target_sampling  # one regime: waypoints are not sampled from a joint box
        modes = check_render_mode(render_mode)
        self.render_mode = render_mode
        self.arm = body
        self.base = load_base_model(body)
        self.model = self.base.model
        self.data = mujoco.MjData(self.model)
        self._init_render_options(width, height, camera_id, camera_name)
        self.mover = KinematicBaseMover(
            self.base,
            checked_float("max_speed", max_speed, positive=True),
            checked_float("max_turn_rate", max_turn_rate, positive=True),
        )
        self.thresholds = np.full(self.depth, self.success_threshold)
        self.max_episode_steps = max_episode_steps(self.depth, "Goto")
        self.metadata = {**self.metadata, "render_modes": modes, "render_fps": int(round(1.0 / self.control_dt))}
        self.action_space = spaces.Box(-1.0, 1.0, (3,), dtype=np.float32)
        position = spaces.Box(-POSITION_BOUND, POSITION_BOUND, (3,), dtype=np.float64)
        bound = np.array(
            [
                POSITION_BOUND,
                POSITION_BOUND,
                np.pi,
                VELOCITY_BOUND,
                VELOCITY_BOUND,
                VELOCITY_BOUND,
                POSITION_BOUND,
                POSITION_BOUND,
                POSITION_BOUND,
            ]
        )
        self.observation_space = spaces.Dict(
            {
                "observation": spaces.Box(-bound, bound, dtype=np.float64),
                "achieved_goal": position,
                "desired_goal": position,
                "targets": spaces.Box(-POSITION_BOUND, POSITION_BOUND, (3 * self.depth,), dtype=np.float64),
                "active_index": spaces.Box(0, self.depth, (1,), dtype=np.int64),
            }
        )
        self.targets = np.zeros((self.depth, 3))
        self._init_episode_state()

    # ----------------------------------------------------------------- hooks
    def floor_point(self) -> np.ndarray:
        x, y, _ = self.mover.pose(self.data)
        return np.array([x, y, 0.0])

    def _achieved(self, k: int) -> np.ndarray:
        return self.floor_point()

    def _reset_physics(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self.base.stand_qpos
        self.data.ctrl[:] = self.base.stand_ctrl
        yaw = self.np_random.uniform(-np.pi, np.pi)
        a = self.base.free_qpos_adr
        self.data.qpos[a + 3 : a + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        self.mover.velocity = np.zeros(3)
        mujoco.mj_kinematics(self.model, self.data)

    def _sample_targets(self) -> np.ndarray:
        targets, previous = np.zeros((self.depth, 3)), np.zeros(2)
        for k in range(self.depth):
            while True:
                distance, angle = self.np_random.uniform(0.5, 2.0), self.np_random.uniform(-np.pi, np.pi)
                point = previous + distance * np.array([math.cos(angle), math.sin(angle)])
                if np.linalg.norm(point) <= 3.0:
                    break
            targets[k, :2] = previous = point
        return targets

    def _apply_action(self, action: np.ndarray) -> None:
        self.mover.move(self.data, np.asarray(action, dtype=np.float64), self.control_dt)
        mujoco.mj_kinematics(self.model, self.data)

    def _get_obs(self) -> dict[str, np.ndarray]:
        x, y, yaw = self.mover.pose(self.data)
        point = np.array([x, y, 0.0])
        return {
            "observation": np.array([x, y, yaw, *self.mover.velocity, x, y, 0.0]),
            "achieved_goal": point,
            "desired_goal": self.active_target.copy(),
            "targets": self.targets.ravel().copy(),
            "active_index": np.array([self.active_index], dtype=np.int64),
        }

    def _default_camera(self) -> dict[str, Any]:
        return {"lookat": np.zeros(3), "distance": 7.0, "azimuth": 135.0, "elevation": -45.0}
