"""Walk-then-reach on a humanoid (paper §4.7): go to a base waypoint, then reach a target with the right hand."""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from seqreach_gym.arms import get_arm
from seqreach_gym.bases import get_base
from seqreach_gym.errors import InvalidArgumentError
from seqreach_gym.goto import KinematicBaseMover, rotate_to_body
from seqreach_gym.keys import TASKS
from seqreach_gym.models import _index_model, load_arm_model, load_base_model
from seqreach_gym.subgoal_env import SubgoalEnv, check_render_mode, check_reward_type, checked_float
from seqreach_gym.workspace import TargetSampler

BOUND = 10.0


class WalkReachEnv(SubgoalEnv):
    """A two-phase composite task: ``goto`` a base waypoint, then ``reach`` a target with the right hand.

    ## Description
    The humanoid stands with its legs held at the standing pose; its base is
    moved by the same kinematic planar mover as the ``Goto`` task (so the legs
    are not actuated). Phase 1 succeeds when the base is within 0.15 m of a
    waypoint 1 to 2 m away; phase 2 when the right hand's end effector is
    within 0.05 m of a target given in the body frame (a reachable target of the
    body's arm task, ``SeqReach-g1_right_arm``), so the reach is well posed
    wherever the base stops. Success needs both, in order.

    The body frame is the base's pose moved to the origin and turned to face
    +x: exactly the frame of the fixed-base arm task, so an arm skill reads the
    same numbers here as there.

    ## Action Space
    ``Box(-1, 1, (3 + n,), float32)``: the base command (forward, left, turn) as
    in ``Goto``, then the arm's normalized joint deltas as in ``SeqReach``.

    ## Observation Space
    ``Dict``: ``base`` (x, y, yaw, vx, vy, wz), ``arm`` (joint positions n,
    velocities n, end effector in the body frame 3), ``waypoint`` (3, world,
    z = 0), ``reach_target`` (3, body frame), ``achieved_goal`` / ``desired_goal``
    (the active phase's point and goal), ``targets`` (6), ``active_index`` (1).

    ## Rewards, Episode End
    As the arm tasks (``reward_type``, see :class:`~seqreach_gym.subgoal_env.SubgoalEnv`);
    terminates when both phases are done, truncates after 150 + 90 steps of 40 ms.
    """

    def __init__(
        self,
        body: str = "g1",
        depth: int = 2,
        *,
        goto_threshold: float = 0.15,
        reach_threshold: float = 0.05,
        max_speed: float = 0.5,
        max_turn_rate: float = 1.0,
        max_joint_delta: float = 0.05,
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
        family = TASKS["WalkReach"]
        if depth != family.fixed_depth:
            raise InvalidArgumentError(f"WalkReach has exactly {family.fixed_depth} phases, got depth={depth!r}")
        self.depth = family.fixed_depth
        self.thresholds = np.array(
            [
                checked_float("goto_threshold", goto_threshold, positive=True),
                checked_float("reach_threshold", reach_threshold, positive=True),
            ]
        )
        self.success_threshold = float(self.thresholds[1])
        self.max_joint_delta = checked_float("max_joint_delta", max_joint_delta, positive=True)
        control_dt = checked_float("control_dt", control_dt, positive=True)
        self.subgoal_bonus = checked_float("subgoal_bonus", subgoal_bonus)
        self.reward_type = check_reward_type(reward_type)
        self.target_sampling = target_sampling
        modes = check_render_mode(render_mode)
        self.render_mode = render_mode
        self.arm = body
        spec = get_base(body)
        self.base = load_base_model(body)
        self.model = self.base.model
        self.data = mujoco.MjData(self.model)
        self._init_render_options(width, height, camera_id, camera_name)
        self.arm_index = _index_model(get_arm_spec(spec.arm), self.model)
        fixed = load_arm_model(spec.arm)
        scratch = mujoco.MjData(fixed.model)
        scratch.qpos[:] = fixed.home_qpos
        mujoco.mj_kinematics(fixed.model, scratch)
        # The standing height of the fixed-base arm task, so both share the body frame exactly.
        self.stand_height = float(
            scratch.xpos[fixed.model.body(self.model.body(self.model.jnt_bodyid[self._free_joint()]).name).id][2]
        )
        self.reach_sampler = TargetSampler(fixed, mode=target_sampling)
        self.mover = KinematicBaseMover(
            self.base,
            checked_float("max_speed", max_speed, positive=True),
            checked_float("max_turn_rate", max_turn_rate, positive=True),
        )
        self.frame_skip = max(1, round(control_dt / self.model.opt.timestep))
        self.control_dt = self.frame_skip * self.model.opt.timestep
        self.max_episode_steps = family.max_episode_steps(self.depth)
        self.metadata = {**self.metadata, "render_modes": modes, "render_fps": int(round(1.0 / self.control_dt))}
        n = self.arm_index.n_joints
        self.action_space = spaces.Box(-1.0, 1.0, (3 + n,), dtype=np.float32)
        box = lambda size: spaces.Box(-BOUND, BOUND, (size,), dtype=np.float64)  # noqa: E731
        self.observation_space = spaces.Dict(
            {
                "base": box(6),
                "arm": spaces.Box(-1e3, 1e3, (2 * n + 3,), dtype=np.float64),
                "waypoint": box(3),
                "reach_target": box(3),
                "achieved_goal": box(3),
                "desired_goal": box(3),
                "targets": box(6),
                "active_index": spaces.Box(0, 2, (1,), dtype=np.int64),
            }
        )
        self.targets = np.zeros((2, 3))
        self._init_episode_state()

    def _free_joint(self) -> int:
        return int(np.flatnonzero(self.model.jnt_qposadr == self.base.free_qpos_adr)[0])

    # ------------------------------------------------------------- frames
    def pose(self) -> tuple[float, float, float]:
        return self.mover.pose(self.data)

    def to_body(self, world: np.ndarray) -> np.ndarray:
        """A world point in the body frame (the fixed-base arm task's world)."""
        x, y, yaw = self.pose()
        planar = rotate_to_body(yaw, np.asarray(world[:2]) - (x, y))
        return np.array([planar[0], planar[1], world[2]])

    def to_world(self, body: np.ndarray) -> np.ndarray:
        x, y, yaw = self.pose()
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([x + c * body[0] - s * body[1], y + s * body[0] + c * body[1], body[2]])

    @property
    def ee_body(self) -> np.ndarray:
        return self.to_body(self.data.site_xpos[self.arm_index.ee_site_id])

    # ----------------------------------------------------------------- hooks
    def _achieved(self, k: int) -> np.ndarray:
        if k == 0:
            x, y, _ = self.pose()
            return np.array([x, y, 0.0])
        return self.ee_body

    def _reset_physics(self) -> None:
        am = self.arm_index
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self.base.stand_qpos
        a = self.base.free_qpos_adr
        yaw = self.np_random.uniform(-np.pi, np.pi)
        self.data.qpos[a + 2] = self.stand_height
        self.data.qpos[a + 3 : a + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        self.data.qpos[am.qpos_adr] = am.home_qpos[am.qpos_adr]
        self.data.ctrl[:] = self.base.stand_ctrl
        self.data.ctrl[am.actuator_ids] = np.clip(self.data.qpos[am.qpos_adr], am.ctrl_low, am.ctrl_high)
        self.mover.velocity = np.zeros(3)
        mujoco.mj_forward(self.model, self.data)

    def _sample_targets(self) -> np.ndarray:
        distance, angle = self.np_random.uniform(1.0, 2.0), self.np_random.uniform(-np.pi, np.pi)
        waypoint = np.array([distance * math.cos(angle), distance * math.sin(angle), 0.0])
        reach = self.reach_sampler.sample(self.np_random, 1, self.ee_body)[0]
        return np.stack([waypoint, reach])

    def _apply_action(self, action: np.ndarray) -> None:
        am, model, data = self.arm_index, self.model, self.data
        self.mover.move(data, np.asarray(action[:3], dtype=np.float64), self.control_dt)
        a, d = self.base.free_qpos_adr, self.base.free_dof_adr
        base_pose = data.qpos[a : a + 7].copy()
        command = data.qpos[am.qpos_adr] + action[3:] * self.max_joint_delta
        data.ctrl[am.actuator_ids] = np.clip(command, am.ctrl_low, am.ctrl_high)
        data.qvel[d : d + 6] = 0.0
        mujoco.mj_step(model, data, nstep=self.frame_skip)
        data.qpos[a : a + 7] = base_pose  # the base is kinematic: physics moves only the joints
        data.qvel[d : d + 6] = 0.0
        mujoco.mj_kinematics(model, data)

    def _get_obs(self) -> dict[str, np.ndarray]:
        am = self.arm_index
        x, y, yaw = self.pose()
        k = self.active_index
        return {
            "base": np.array([x, y, yaw, *self.mover.velocity]),
            "arm": np.concatenate((self.data.qpos[am.qpos_adr], self.data.qvel[am.dof_adr], self.ee_body)),
            "waypoint": self.targets[0].copy(),
            "reach_target": self.targets[1].copy(),
            "achieved_goal": self._achieved(k),
            "desired_goal": self.targets[k].copy(),
            "targets": self.targets.ravel().copy(),
            "active_index": np.array([k], dtype=np.int64),
        }

    def _marker_positions(self) -> np.ndarray:
        return np.stack([self.targets[0], self.to_world(self.targets[1])])

    def _default_camera(self) -> dict[str, Any]:
        return {"lookat": np.array([0.0, 0.0, 0.7]), "distance": 3.0, "azimuth": 150.0, "elevation": -35.0}


def get_arm_spec(name: str):

    return get_arm(name)
