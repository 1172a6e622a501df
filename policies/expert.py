"""The scripted experts every agent is cloned from, one per task family (:data:`EXPERTS`)."""

from __future__ import annotations

import math
import sys
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

from seqreach_gym.env import SeqReachEnv
from seqreach_gym.errors import (
    AgentEnvMismatchError,
    InvalidArgumentError,
    InvalidTypeError,
)
from seqreach_gym.goto import GotoEnv, rotate_to_body
from seqreach_gym.walkreach import WalkReachEnv
from wrappers.coding import (
    DEFAULT_MAGNITUDE_EDGES,
    decode_token_offset,
    default_latent_codebook,
    token_index,
)


class _Expert:
    """SB3's ``predict`` for one env or for every sub-env of a vector env (anything with a list ``envs``,
    read at every call), from the envs' own state; ``observation`` is unused."""

    env_type: type = gym.Env

    def __init__(self, env: gym.Env | DummyVecEnv):
        sys.audit("seqreach.expert", type(self).__name__)  # what benchmarks.plugins audits a plugin for
        self.vectorized = not isinstance(env, gym.Env) and isinstance(getattr(env, "envs", None), list)
        self._source = env
        for unwrapped in self.envs:
            if not isinstance(unwrapped, self.env_type):
                raise InvalidTypeError(
                    f"{type(self).__name__} needs {self.env_type.__name__} envs, got {type(unwrapped).__name__}"
                )

    @property
    def envs(self) -> list:
        """The bare envs it acts for (a vector env's current sub-envs)."""
        return [e.unwrapped for e in self._source.envs] if self.vectorized else [self._source.unwrapped]

    def compute_action(self, env) -> np.ndarray:
        raise NotImplementedError

    def check_serves(self, key) -> None:
        """An expert instance acts from its own env's state, so it cannot drive the envs ``evaluate`` builds."""
        name = type(self).__name__
        raise AgentEnvMismatchError(
            f"this {name} acts from the state of the env it was built on, not from observations; to evaluate the "
            f"expert on {key}, pass the class, evaluate({name}, key, ...), which builds one for each batch of envs"
        )

    def __call__(self, observations, states=None, episode_starts=None):
        """imitation's policy-callable form of :meth:`predict`."""
        return self.predict(observations, states, episode_starts)

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, Any]:
        """The expert's actions for its envs' current states (read from the envs: ``observation`` and
        ``deterministic`` change nothing; SB3's default kept)."""
        if self.vectorized:
            return np.stack([self.compute_action(env) for env in self.envs]), state
        return self.compute_action(self.envs[0]), state


class _DLS:
    """Damped-least-squares IK with a null-space pull to home, on a scratch copy of an env's state."""

    def __init__(self, damping: float, gain: float, nullspace_gain: float):
        self.damping, self.gain, self.nullspace_gain = float(damping), float(gain), float(nullspace_gain)
        self._scratch: dict[int, tuple[mujoco.MjData, np.ndarray]] = {}

    def joint_step(self, model, qpos, qpos_adr, dof_adr, site_id, error_world, home, max_delta) -> np.ndarray:
        if id(model) not in self._scratch:
            self._scratch[id(model)] = (mujoco.MjData(model), np.zeros((3, model.nv)))
        scratch, jac_full = self._scratch[id(model)]
        scratch.qpos[:] = qpos
        mujoco.mj_kinematics(model, scratch)
        mujoco.mj_comPos(model, scratch)
        mujoco.mj_jacSite(model, scratch, jac_full, None, site_id)
        jac = jac_full[:, dof_adr]
        jjt = jac @ jac.T + self.damping**2 * np.eye(3)
        jac_pinv = jac.T @ np.linalg.solve(jjt, np.eye(3))
        q = scratch.qpos[qpos_adr]
        dq = jac_pinv @ (self.gain * error_world) + (np.eye(len(q)) - jac_pinv @ jac) @ (
            self.nullspace_gain * (home - q)
        )
        largest = np.max(np.abs(dq))
        if largest > max_delta:
            dq *= max_delta / largest
        return (dq / max_delta).astype(np.float32)

    def error_world(self, scratch_site: np.ndarray, target: np.ndarray) -> np.ndarray:
        return target - scratch_site


class DLSExpert(_Expert):
    """Damped-least-squares inverse kinematics on the env's privileged state (SeqReach).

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

    env_type = SeqReachEnv

    def __init__(self, env, *, damping: float = 0.05, gain: float = 1.0, nullspace_gain: float = 0.1):
        super().__init__(env)
        self.dls = _DLS(damping, gain, nullspace_gain)
        self.damping, self.gain, self.nullspace_gain = self.dls.damping, self.dls.gain, self.dls.nullspace_gain

    def channel(self, offset: np.ndarray) -> np.ndarray:
        """The active-target offset the expert steers on (the exact one)."""
        return offset

    def compute_action(self, env: SeqReachEnv) -> np.ndarray:
        """The expert's normalized action for ``env``'s current state."""
        am = env.arm_model
        error = self.channel(env.active_target - env.data.site_xpos[am.ee_site_id])
        return self.dls.joint_step(
            am.model,
            env.data.qpos,
            am.qpos_adr,
            am.dof_adr,
            am.ee_site_id,
            error,
            am.home_qpos[am.qpos_adr],
            env.max_joint_delta,
        )


CHANNEL_CODINGS = ("AgentPointer", "Token", "Latent")  # V1 structured, V2 token, V3 latent


class CodedChannelExpert(DLSExpert):
    """The DLS expert steering on what a coded planner-to-skill channel carries (a diagnostic reader).

    Each step it codes the active offset as the skill's view would
    (``AgentPointer``: the offset itself; ``Token``: the 78-way token;
    ``Latent``: the 8-centroid soft code), decodes it by a fixed rule (the
    token's direction times its bin's length, :func:`wrappers.coding.token_lengths`;
    the latent's centroid mean under its weights) and solves DLS for the decoded
    offset. It reads what the skill reads (the coded offset and the arm's own
    state), so its success says how much of the task a channel's information
    supports for a scripted reader; it is not an agent of the paper.

    Args:
        env: As for :class:`DLSExpert`.
        coding: One of :data:`CHANNEL_CODINGS`.
        magnitude_edges: The token's magnitude bins (``Token``).
        codebook: The latent codebook (``Latent``; default: the shipped one, as the ``Latent`` view's).
        damping, gain, nullspace_gain: As for :class:`DLSExpert`.
    """

    def __init__(
        self,
        env,
        coding: str,
        *,
        magnitude_edges=None,
        codebook=None,
        damping: float = 0.05,
        gain: float = 1.0,
        nullspace_gain: float = 0.1,
    ):
        if coding not in CHANNEL_CODINGS:
            raise InvalidArgumentError(f"coding must be one of {', '.join(CHANNEL_CODINGS)}, got {coding!r}")
        super().__init__(env, damping=damping, gain=gain, nullspace_gain=nullspace_gain)
        self.coding = coding
        self.magnitude_edges = tuple(DEFAULT_MAGNITUDE_EDGES if magnitude_edges is None else magnitude_edges)
        self.codebook = (codebook or default_latent_codebook()) if coding == "Latent" else None

    def channel(self, offset: np.ndarray) -> np.ndarray:
        """The offset as the reader gets it back from the channel."""
        if self.coding == "Token":
            return decode_token_offset(token_index(offset, self.magnitude_edges), self.magnitude_edges)
        if self.coding == "Latent":
            return self.codebook.decode(self.codebook.encode(offset))
        return offset


def goto_command(
    x: float,
    y: float,
    yaw: float,
    waypoint: np.ndarray,
    max_speed: float,
    max_turn_rate: float,
    *,
    slow_down: float = 1.5,
    turn_gain: float = 2.0,
) -> np.ndarray:
    """Head for ``waypoint``: holonomic velocity towards it (slowing within ``max_speed / slow_down`` m),
    turning to face it."""
    error = rotate_to_body(yaw, np.asarray(waypoint[:2]) - (x, y))
    distance = float(np.linalg.norm(error))
    if distance < 1e-9:
        return np.zeros(3, dtype=np.float32)
    speed = min(max_speed, slow_down * distance)
    velocity = error / distance * speed / max_speed
    turn = np.clip(turn_gain * math.atan2(error[1], error[0]) / max_turn_rate, -1.0, 1.0)
    return np.array([velocity[0], velocity[1], turn], dtype=np.float32)


class GotoExpert(_Expert):
    """Drives a ``Goto`` base to the active waypoint (:func:`goto_command`)."""

    env_type = GotoEnv

    def compute_action(self, env: GotoEnv) -> np.ndarray:
        x, y, yaw = env.mover.pose(env.data)
        return goto_command(x, y, yaw, env.active_target, env.mover.max_speed, env.mover.max_turn_rate)


class WalkReachExpert(_Expert):
    """Phase 1: the ``Goto`` controller on the base, arm still. Phase 2: base still, DLS on the arm."""

    env_type = WalkReachEnv

    def __init__(self, env, *, damping: float = 0.05, gain: float = 1.0, nullspace_gain: float = 0.1):
        super().__init__(env)
        self.dls = _DLS(damping, gain, nullspace_gain)

    def compute_action(self, env: WalkReachEnv) -> np.ndarray:
        am = env.arm_index
        action = np.zeros(env.action_space.shape, dtype=np.float32)
        x, y, yaw = env.pose()
        if env.active_index == 0:
            action[:3] = goto_command(x, y, yaw, env.targets[0], env.mover.max_speed, env.mover.max_turn_rate)
            return action
        error_body = env.targets[1] - env.ee_body
        c, s = math.cos(yaw), math.sin(yaw)
        error_world = np.array(
            [c * error_body[0] - s * error_body[1], s * error_body[0] + c * error_body[1], error_body[2]]
        )
        action[3:] = self.dls.joint_step(
            env.model,
            env.data.qpos,
            am.qpos_adr,
            am.dof_adr,
            am.ee_site_id,
            error_world,
            am.home_qpos[am.qpos_adr],
            env.max_joint_delta,
        )
        return action


EXPERTS: dict[str, type[_Expert]] = {"SeqReach": DLSExpert, "Goto": GotoExpert, "WalkReach": WalkReachExpert}
