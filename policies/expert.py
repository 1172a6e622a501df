"""The damped-least-squares IK expert that every agent is cloned from."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

from seqreach_gym.env import SeqReachEnv


class DLSExpert:
    """Damped-least-squares inverse kinematics on the env's privileged state.

    Each control step solves ``dq = J^T (J J^T + damping^2 I)^-1 (gain * error)``
    for the active-target error, adds a null-space pull towards home that keeps
    redundant arms away from their joint limits, scales ``dq`` so that no joint
    moves more than the env's ``max_joint_delta`` and returns it as a normalized
    action. It reads the (possibly wrapped) env's physics state, not ``obs``, so
    it drives any observation wrapper. Given a ``DummyVecEnv`` (or anything with
    a list ``envs``, read at every call) it answers for every sub-env at once,
    with a leading batch axis, as SB3 policies do.

    Args:
        env: A SeqReach env, wrapped or not, or a ``DummyVecEnv`` of them.
        damping: DLS damping (m).
        gain: Fraction of the Cartesian error corrected per step before scaling.
        nullspace_gain: Pull of the redundant joints towards home per step.
    """

    def __init__(
        self,
        env: gym.Env | DummyVecEnv,
        *,
        damping: float = 0.05,
        gain: float = 1.0,
        nullspace_gain: float = 0.1,
    ):
        self.vectorized = not isinstance(env, gym.Env) and isinstance(getattr(env, "envs", None), list)
        self._source = env
        for unwrapped in self.envs:
            if not isinstance(unwrapped, SeqReachEnv):
                raise TypeError(f"DLSExpert needs SeqReach envs, got {type(unwrapped).__name__}")
        self.damping = float(damping)
        self.gain = float(gain)
        self.nullspace_gain = float(nullspace_gain)
        self._scratch: dict[int, tuple[mujoco.MjData, np.ndarray]] = {}

    @property
    def envs(self) -> list[SeqReachEnv]:
        """The bare envs it acts for (a vector env's current sub-envs)."""
        return [e.unwrapped for e in self._source.envs] if self.vectorized else [self._source.unwrapped]

    def compute_action(self, env: SeqReachEnv) -> np.ndarray:
        """The expert's normalized action for ``env``'s current state."""
        am = env.arm_model
        if id(am.model) not in self._scratch:
            self._scratch[id(am.model)] = (mujoco.MjData(am.model), np.zeros((3, am.model.nv)))
        scratch, jac_full = self._scratch[id(am.model)]
        scratch.qpos[:] = env.data.qpos
        mujoco.mj_kinematics(am.model, scratch)
        mujoco.mj_comPos(am.model, scratch)
        mujoco.mj_jacSite(am.model, scratch, jac_full, None, am.ee_site_id)
        jac = jac_full[:, am.dof_adr]

        error = env.active_target - scratch.site_xpos[am.ee_site_id]
        jjt = jac @ jac.T + self.damping**2 * np.eye(3)
        jac_pinv = jac.T @ np.linalg.solve(jjt, np.eye(3))
        dq = jac_pinv @ (self.gain * error)
        q = scratch.qpos[am.qpos_adr]
        nullspace = np.eye(am.n_joints) - jac_pinv @ jac
        dq += nullspace @ (self.nullspace_gain * (am.home_qpos[am.qpos_adr] - q))

        largest = np.max(np.abs(dq))
        if largest > env.max_joint_delta:
            dq *= env.max_joint_delta / largest
        return (dq / env.max_joint_delta).astype(np.float32)

    def __call__(self, observations, states=None, episode_starts=None):
        """imitation's policy-callable form of :meth:`predict`."""
        return self.predict(observations, states, episode_starts)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """SB3's ``predict``: actions for the envs' current states; ``observation`` is unused."""
        if self.vectorized:
            return np.stack([self.compute_action(env) for env in self.envs]), state
        return self.compute_action(self.envs[0]), state
