"""The sequential-reach task on PyBullet's Franka Panda: a second physics engine for the same arm and task.

Only the diagnosis experiment's cross-simulator control uses it (paper §4.8):
the same task, the same plan views, the same controller law, another engine.
PyBullet is an optional extra (``pip install -e ".[diagnosis]"``); its
``pybullet_data`` package ships the Panda URDF.

The observation Dict and the public parameters are those of
:class:`seqreach_gym.env.SeqReachEnv`, so every agent view wraps it unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from seqreach_gym.errors import InvalidArgumentError, InvalidTypeError
from seqreach_gym.keys import validate_depth
from seqreach_gym.subgoal_env import SubgoalEnv, checked_float

PANDA_URDF = "franka_panda/panda.urdf"
PANDA_JOINTS = tuple(range(7))
PANDA_EE_LINK = 7  # panda_link8, the flange: where MuJoCo's panda_nohand has its attachment site
PANDA_HOME = (0.0, 0.0, 0.0, -1.57079, 0.0, 1.57079, -0.7853)
SUBSTEPS = 10  # 10 x 1/240 s: about the MuJoCo task's 40 ms control step


class PyBulletReachEnv(SubgoalEnv):
    """Reach K targets in order with PyBullet's Panda (joint-position control, gravity off like gravity compensation).

    Targets are end-effector positions of configurations within ±0.6 rad of
    home (the MuJoCo task's default regime, without its collision check),
    consecutive ones at least 0.1 m apart; success radius 0.05 m; 90 K steps.
    ``arm`` must be ``"panda"``.
    """

    def __init__(
        self,
        arm: str = "panda",
        depth: int = 1,
        *,
        success_threshold: float = 0.05,
        max_joint_delta: float = 0.05,
        min_separation: float = 0.1,
        subgoal_bonus: float = 1.0,
        reset_noise_scale: float = 0.02,
        render_mode: str | None = None,
    ):
        import pybullet  # lazy: loads PyBullet (an extra)
        import pybullet_data  # lazy: PyBullet is an extra

        if arm != "panda":
            raise InvalidArgumentError(f"PyBulletReachEnv has the Panda only, got arm={arm!r}")
        self.p = pybullet
        self.client = pybullet.connect(pybullet.DIRECT)
        pybullet.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.client)
        pybullet.setGravity(0, 0, 0, physicsClientId=self.client)
        self.robot = pybullet.loadURDF(PANDA_URDF, useFixedBase=True, physicsClientId=self.client)
        self.arm, self.depth = arm, validate_depth(depth)
        self.success_threshold = checked_float("success_threshold", success_threshold, positive=True)
        self.max_joint_delta = checked_float("max_joint_delta", max_joint_delta, positive=True)
        self.min_separation = checked_float("min_separation", min_separation, minimum=0.0)
        self.subgoal_bonus = checked_float("subgoal_bonus", subgoal_bonus)
        self.reset_noise_scale = checked_float("reset_noise_scale", reset_noise_scale, minimum=0.0)
        self.thresholds = np.full(self.depth, self.success_threshold)
        self.max_episode_steps = 90 * self.depth
        self.render_mode = None  # no renderer: a control experiment
        self.model = self.data = None
        info = [pybullet.getJointInfo(self.robot, j, physicsClientId=self.client) for j in PANDA_JOINTS]
        self.joint_low = np.array([i[8] for i in info])
        self.joint_high = np.array([i[9] for i in info])
        self.home = np.array(PANDA_HOME)
        n = len(PANDA_JOINTS)
        self.action_space = spaces.Box(-1.0, 1.0, (n,), dtype=np.float32)
        high = np.concatenate((self.joint_high + 0.5, np.full(n, 1e3), np.full(3, 10.0)))
        low = np.concatenate((self.joint_low - 0.5, np.full(n, -1e3), np.full(3, -10.0)))
        position = spaces.Box(-10.0, 10.0, (3,), dtype=np.float64)
        self.observation_space = spaces.Dict(
            {
                "observation": spaces.Box(low, high, dtype=np.float64),
                "achieved_goal": position,
                "desired_goal": position,
                "targets": spaces.Box(-10.0, 10.0, (3 * self.depth,), dtype=np.float64),
                "active_index": spaces.Box(0, self.depth, (1,), dtype=np.int64),
            }
        )
        self.targets = np.zeros((self.depth, 3))
        self._init_episode_state()

    # ------------------------------------------------------------- physics
    def set_configuration(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        for j, angle in zip(PANDA_JOINTS, q, strict=True):
            self.p.resetJointState(
                self.robot, j, float(angle), 0.0 if qd is None else float(qd[j]), physicsClientId=self.client
            )

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        states = self.p.getJointStates(self.robot, PANDA_JOINTS, physicsClientId=self.client)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    @property
    def ee_pos(self) -> np.ndarray:
        return np.array(
            self.p.getLinkState(self.robot, PANDA_EE_LINK, computeForwardKinematics=True, physicsClientId=self.client)[
                4
            ]
        )

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """The flange's positional Jacobian at ``q`` (3, 7), from PyBullet's own model."""
        positions = [*map(float, q), *self._finger_positions()]  # PyBullet wants every movable dof (the fingers too)
        zeros = [0.0] * len(positions)
        linear, _ = self.p.calculateJacobian(
            self.robot, PANDA_EE_LINK, [0.0, 0.0, 0.0], positions, zeros, zeros, physicsClientId=self.client
        )
        return np.array(linear)[:, : len(PANDA_JOINTS)]

    def _finger_positions(self) -> list[float]:
        movable = [
            j
            for j in range(self.p.getNumJoints(self.robot, physicsClientId=self.client))
            if self.p.getJointInfo(self.robot, j, physicsClientId=self.client)[2] != self.p.JOINT_FIXED
        ]
        fingers = [j for j in movable if j not in PANDA_JOINTS]
        return [self.p.getJointState(self.robot, j, physicsClientId=self.client)[0] for j in fingers]

    # ----------------------------------------------------------------- hooks
    def _achieved(self, k: int) -> np.ndarray:
        return self.ee_pos

    def _reset_physics(self) -> None:
        noise = self.np_random.uniform(-self.reset_noise_scale, self.reset_noise_scale, len(PANDA_JOINTS))
        q = np.clip(self.home + noise, self.joint_low, self.joint_high)
        self.set_configuration(q)
        self._hold(q)

    def _hold(self, q: np.ndarray) -> None:
        self.p.setJointMotorControlArray(
            self.robot,
            PANDA_JOINTS,
            self.p.POSITION_CONTROL,
            targetPositions=list(map(float, q)),
            forces=[87.0] * 4 + [12.0] * 3,
            physicsClientId=self.client,
        )

    def _sample_targets(self) -> np.ndarray:
        q0, _ = self.joint_state()
        targets, previous = np.zeros((self.depth, 3)), self.ee_pos
        low, high = np.maximum(self.joint_low, self.home - 0.6), np.minimum(self.joint_high, self.home + 0.6)
        for k in range(self.depth):
            while True:
                self.set_configuration(self.np_random.uniform(low, high))
                point = self.ee_pos
                if point[2] >= 0.05 and np.linalg.norm(point - previous) >= self.min_separation:
                    break
            targets[k] = previous = point
        self.set_configuration(q0)
        return targets

    def _apply_action(self, action: np.ndarray) -> None:
        q, _ = self.joint_state()
        self._hold(np.clip(q + action * self.max_joint_delta, self.joint_low, self.joint_high))
        for _ in range(SUBSTEPS):
            self.p.stepSimulation(physicsClientId=self.client)

    def _get_obs(self) -> dict[str, np.ndarray]:
        q, qd = self.joint_state()
        ee = self.ee_pos
        return {
            "observation": np.concatenate((q, qd, ee)),
            "achieved_goal": ee,
            "desired_goal": self.active_target.copy(),
            "targets": self.targets.ravel().copy(),
            "active_index": np.array([self.active_index], dtype=np.int64),
        }

    def _default_camera(self) -> dict[str, Any]:
        return {}

    def close(self) -> None:
        if getattr(self, "client", None) is not None and self.p.isConnected(self.client):
            self.p.disconnect(self.client)
        self.client = None

    def __getstate__(self) -> dict:
        raise InvalidTypeError("a PyBullet env holds a physics client and cannot be copied; make a new one")
