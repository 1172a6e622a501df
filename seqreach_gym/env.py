"""The depth-K sequential-reach task on a Menagerie arm."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium_robotics.core import GoalEnv

from seqreach_gym import rules
from seqreach_gym.arms import ARMS
from seqreach_gym.batch import SeqReachBatch
from seqreach_gym.distance import goal_distance
from seqreach_gym.errors import InvalidArgumentError
from seqreach_gym.keys import validate_depth
from seqreach_gym.models import ArmModel, load_arm_model
from seqreach_gym.registration import max_episode_steps
from seqreach_gym.subgoal_env import (  # noqa: F401
    REWARD_TYPES,
    SubgoalEnv,
    check_render_mode,
    check_reward_type,
    checked_float,
    display_available,
)
from seqreach_gym.workspace import TargetSampler

DEFAULT_SUCCESS_THRESHOLD = 0.05
MAX_JOINT_DELTA = 0.5  # rad a control step, the most max_joint_delta may be
MAX_CONTROL_DT = 1.0  # s, the longest control step
# Finite observation bounds (the env checkers reject infinite ones): loose but true.
POSITION_BOUND = 10.0  # m, any Cartesian position
VELOCITY_BOUND = 1.0e3  # rad/s
JOINT_SLACK = 0.5  # rad beyond a joint limit (limits are soft constraints)
UNLIMITED_JOINT_BOUND = 64.0  # rad, for continuous joints


def _as_index(indices: np.ndarray) -> slice | np.ndarray:
    """A slice where ``indices`` are contiguous: slicing is a view, several times faster in ``step``."""
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return indices


class SeqReachEnv(SubgoalEnv):
    """Reach K targets in order with the end effector of a Menagerie arm.

    ## Description
    An episode samples K target positions in the arm's own reachable workspace
    (end-effector positions of collision-free configurations, near home by
    default or over the full joint range, each at least ``min_separation`` from
    the one before). The active subgoal is the first
    target not yet reached; the env advances it when the end effector comes
    within ``success_threshold`` of it. The episode succeeds when all K are
    reached in order.

    ## Action Space
    ``Box(-1, 1, (n,), float32)``, one entry per driven joint: a normalized joint
    position delta. The position actuators are commanded to
    ``qpos + action * max_joint_delta`` (clipped to their control range) and the
    physics runs ``frame_skip`` steps per control step of ``control_dt`` seconds.
    Grippers, where a model has them, are held at home. NaN/inf actions and
    actions of the wrong shape or dtype raise :class:`InvalidActionError`; finite
    actions are clipped to [-1, 1].

    ## Observation Space
    A ``Dict`` following the goal-env convention (float64 everywhere):

    ==============  ========  ==============================================
    key             shape     content
    ==============  ========  ==============================================
    observation     (2n+3,)   joint positions (n), joint velocities (n),
                              end-effector position (3)
    achieved_goal   (3,)      end-effector position
    desired_goal    (3,)      the active target
    targets         (3K,)     all K targets, in order, flattened
    active_index    (1,)      index of the active subgoal (stays K-1 at the end)
    ==============  ========  ==============================================

    The active-target error is ``desired_goal - achieved_goal``.

    ## Rewards
    ``reward_type="dense"`` (the default): ``subgoal_bonus`` (1.0) once, on the
    step that reaches a subgoal, plus the step's progress towards the subgoal
    active after it (its distance from the end effector before the step minus
    after). An episode's return is the bonus per subgoal reached plus the distance
    closed, so finishing pays most. ``"sparse"``: Fetch's sparse reward on the
    active subgoal, 0 on a step that reaches it and -1 on every other step (the
    default of the registered bare ids, :class:`SeqReachGoalEnv`, whose
    ``compute_reward`` HER relabels from the two goals alone).
    ``"cumulative"``: ``-distance + subgoal_bonus * subgoals_reached``, the reward
    of the first releases, which pays an agent to stall before the last target
    for K >= 2 (kept for results recorded with it). The terms are in ``info``
    (see :class:`~seqreach_gym.subgoal_env.SubgoalEnv`). The BC agents never read
    the reward. The registered bare ids are :class:`SeqReachGoalEnv`, which adds
    the goal-env API for HER.

    ## Starting State
    The arm's home configuration, each driven joint perturbed by
    ``U(-reset_noise_scale, reset_noise_scale)``, at rest.

    ## Episode End
    Terminates with ``info["is_success"] = True`` when all K subgoals are reached;
    truncates after ``90 * K`` control steps: through the ``TimeLimit`` of its
    id when made by ``gym.make`` (which ``max_episode_steps=`` sets), by itself
    when constructed directly.

    ## Arguments
    ``arm`` (a name of :data:`seqreach_gym.arms.ARMS`), ``depth`` (K >= 1),
    ``success_threshold`` (m; None, the default, is :data:`DEFAULT_SUCCESS_THRESHOLD`, 0.05),
    ``max_joint_delta`` (rad, 0.05),
    ``control_dt`` (s, 0.04), ``min_separation`` (m, 0.1), ``subgoal_bonus``
    (1.0), ``reward_type`` (``"dense"``, ``"sparse"`` or ``"cumulative"``; see Rewards),
    ``reset_noise_scale`` (rad, 0.02), ``target_sampling`` (``"near_home"``,
    the default, or ``"workspace"``: targets over the arm's full joint range, the
    paper's harder regime; see :mod:`seqreach_gym.workspace`), ``render_mode`` (``"rgb_array"`` or
    ``"human"``; frames are :data:`seqreach_gym.models.RENDER_SIZE`).
    """

    reports_previous_achieved = False  # whether a step's info carries the end effector before it (the goal env's)

    def __init__(
        self,
        arm: str = "panda",
        depth: int = 1,
        *,
        success_threshold: float | None = None,
        max_joint_delta: float = 0.05,
        control_dt: float = 0.04,
        min_separation: float = 0.1,
        subgoal_bonus: float = 1.0,
        reward_type: str = "dense",
        reset_noise_scale: float = 0.02,
        target_sampling: str = "near_home",
        render_mode: str | None = None,
        width: int | None = None,
        height: int | None = None,
        camera_id: int | None = None,
        camera_name: str | None = None,
    ):
        self.depth = validate_depth(depth)
        self.reward_type = check_reward_type(reward_type)
        if success_threshold is None:  # read here, not bound at import: the knob's value when the env is made
            success_threshold = DEFAULT_SUCCESS_THRESHOLD
        self.success_threshold = checked_float("success_threshold", success_threshold, positive=True)
        # A joint moves at most MAX_JOINT_DELTA rad a control step (beyond it the position servos go unstable and
        # observations leave their space), and a control step lasts up to MAX_CONTROL_DT s.
        self.max_joint_delta = checked_float("max_joint_delta", max_joint_delta, positive=True, maximum=MAX_JOINT_DELTA)
        control_dt = checked_float("control_dt", control_dt, positive=True, maximum=MAX_CONTROL_DT)
        min_separation = checked_float("min_separation", min_separation, minimum=0.0)
        self.subgoal_bonus = checked_float("subgoal_bonus", subgoal_bonus)
        self.reset_noise_scale = checked_float("reset_noise_scale", reset_noise_scale, minimum=0.0)
        modes = check_render_mode(render_mode)
        self.thresholds = np.full(self.depth, self.success_threshold)
        self.arm_model: ArmModel = load_arm_model(arm)
        self.arm = arm
        self.render_mode = render_mode
        self.max_episode_steps = max_episode_steps(self.depth)

        self.model = self.arm_model.model
        self.data = mujoco.MjData(self.model)
        self._init_render_options(width, height, camera_id, camera_name)
        if control_dt < self.model.opt.timestep:
            raise InvalidArgumentError(
                f"control_dt must be at least the model's physics timestep "
                f"({self.model.opt.timestep} s for {arm!r}), got {control_dt!r}"
            )
        self.frame_skip = max(1, round(control_dt / self.model.opt.timestep))
        self.control_dt = self.frame_skip * self.model.opt.timestep
        self.metadata = {**self.metadata, "render_modes": modes, "render_fps": int(round(1.0 / self.control_dt))}
        self.sampler = TargetSampler(self.arm_model, min_separation=min_separation, mode=target_sampling)
        self.target_sampling = target_sampling
        self._qpos_index = _as_index(self.arm_model.qpos_adr)
        self._qvel_index = _as_index(self.arm_model.dof_adr)
        self._ctrl_index = _as_index(self.arm_model.actuator_ids)
        self._ctrl_clipped = bool(
            np.isfinite(self.arm_model.ctrl_low).any() or np.isfinite(self.arm_model.ctrl_high).any()
        )

        n = self.arm_model.n_joints
        self.action_space = spaces.Box(-1.0, 1.0, (n,), dtype=np.float32)
        self.observation_space = spaces.Dict(
            {
                "observation": self._proprioception_space(),
                "achieved_goal": self._position_space(1),
                "desired_goal": self._position_space(1),
                "targets": self._position_space(self.depth),
                "active_index": spaces.Box(
                    0, self.depth, (1,), dtype=np.int64
                ),  # values < K; K keeps K=1 non-degenerate
            }
        )

        self.targets = np.zeros((self.depth, 3))
        self._batch: SeqReachBatch | None = None  # the batch of one this env steps through, built at the first step
        self._init_episode_state()

    def _proprioception_space(self) -> spaces.Box:
        am = self.arm_model
        q_low = np.where(np.isfinite(am.joint_low), am.joint_low - JOINT_SLACK, -UNLIMITED_JOINT_BOUND)
        q_high = np.where(np.isfinite(am.joint_high), am.joint_high + JOINT_SLACK, UNLIMITED_JOINT_BOUND)
        v = np.full(am.n_joints, VELOCITY_BOUND)
        p = np.full(3, POSITION_BOUND)
        return spaces.Box(np.concatenate((q_low, -v, -p)), np.concatenate((q_high, v, p)), dtype=np.float64)

    @staticmethod
    def _position_space(count: int) -> spaces.Box:
        return spaces.Box(-POSITION_BOUND, POSITION_BOUND, (3 * count,), dtype=np.float64)

    # ----------------------------------------------------------------- state
    @property
    def ee_pos(self) -> np.ndarray:
        """End-effector position in the world frame (a view into ``data``)."""
        return self.data.site_xpos[self.arm_model.ee_site_id]

    def _achieved(self, k: int) -> np.ndarray:
        return self.ee_pos

    def _get_obs(self) -> dict[str, np.ndarray]:
        data = self.data
        ee = self.ee_pos.copy()
        return {
            "observation": np.concatenate((data.qpos[self._qpos_index], data.qvel[self._qvel_index], ee)),
            "achieved_goal": ee,
            "desired_goal": self.active_target.copy(),
            "targets": self.targets.ravel().copy(),
            "active_index": np.array([self.active_index], dtype=np.int64),
        }

    # ----------------------------------------------------------------- hooks
    def _reset_physics(self) -> None:
        am, model, data = self.arm_model, self.model, self.data
        mujoco.mj_resetData(model, data)
        data.qpos[:] = am.home_qpos
        noise = self.np_random.uniform(-self.reset_noise_scale, self.reset_noise_scale, am.n_joints)
        data.qpos[am.qpos_adr] = np.clip(am.home_qpos[am.qpos_adr] + noise, am.joint_low, am.joint_high)
        data.ctrl[:] = am.home_ctrl
        data.ctrl[am.actuator_ids] = np.clip(data.qpos[am.qpos_adr], am.ctrl_low, am.ctrl_high)
        mujoco.mj_forward(model, data)

    def _sample_targets(self) -> np.ndarray:
        return self.sampler.sample(self.np_random, self.depth, self.ee_pos)

    # ------------------------------------------------------------------ step
    def step(self, action):
        """One control step: this env's row of a :class:`~seqreach_gym.batch.SeqReachBatch` of itself, the one
        implementation of the step (the actuator command, the physics, the pointer, the reward)."""
        action = self._checked_action(action)
        batch = self._batch
        if batch is None or batch.envs[0].data is not self.data or batch.model is not self.model:
            batch = self._batch = SeqReachBatch([self])
        return batch.step_one(self, action)

    def __getstate__(self) -> dict:
        # The batch of one holds this env, and the step's views into its MjData would come back as detached copies:
        # both are rebuilt at the next step (a copy gets its own).
        return {**super().__getstate__(), "_batch": None, "_step_views": None}

    # ------------------------------------------------------------- rendering
    def _default_camera(self) -> dict[str, Any]:
        data = mujoco.MjData(self.model)
        data.qpos[:] = self.arm_model.home_qpos
        mujoco.mj_kinematics(self.model, data)
        home_ee = data.site_xpos[self.arm_model.ee_site_id]
        reach = float(np.linalg.norm(home_ee))
        return {
            "lookat": np.array([home_ee[0] * 0.5, home_ee[1] * 0.5, home_ee[2] * 0.6]),
            "distance": 2.2 * reach + 0.2,
            "azimuth": 135.0,
            "elevation": -25.0,
        }


def _infos(info, shape: tuple) -> list[dict]:
    """``info`` (one dict, or SB3's array of them, of any shape) as a flat list of one dict per goal."""
    if isinstance(info, dict):
        infos = [info]
    else:
        infos = list(np.asarray(info, dtype=object).reshape(-1)) if np.ndim(info) else [info]
    if not all(isinstance(i, dict) for i in infos):
        kinds = sorted({type(i).__name__ for i in infos if not isinstance(i, dict)})
        raise InvalidArgumentError(f"info must be a dict or an array of dicts (one per goal), got {', '.join(kinds)}")
    if len(infos) != max(1, int(np.prod(shape))):
        raise InvalidArgumentError(f"{len(infos)} infos for {int(np.prod(shape))} goals; give one info per goal")
    return infos


def _info_column(infos: list[dict], name: str, shape: tuple) -> np.ndarray:
    """Each info's ``name`` as floats of the goals' shape; missing: an :class:`InvalidArgumentError` (never a guess)."""
    if any(name not in i for i in infos):
        raise InvalidArgumentError(
            f"these infos lack {name!r}, which the reward of a SeqReach goal env reads; SB3's HerReplayBuffer keeps "
            "the step's infos only with replay_buffer_kwargs={'copy_info_dict': True}"
        )
    return np.array([i[name] for i in infos], dtype=np.float64).reshape(shape)


class SeqReachGoalEnv(SeqReachEnv, GoalEnv):
    """:class:`SeqReachEnv` with gymnasium-robotics' goal-env API, so SB3's HER can relabel goals.

    The registered bare ids (``SeqReach-<arm>-K<n>-v0``) make this env, with
    ``reward_type="sparse"`` by default: Fetch's sparse reward on the active
    subgoal, so SB3's documented recipe (``SAC("MultiInputPolicy", env,
    replay_buffer_class=HerReplayBuffer)``) runs on a bare id unchanged, at any K.

    A step's reward is ``compute_reward(achieved_goal, desired_goal, info)`` with
    the end effector after the step and the goal of the observation the action
    was taken from, the form HER relabels (SB3's ``HerReplayBuffer`` passes the
    next observation's achieved goal and the sampled goal). After a step that
    reaches a subgoal, the new observation's ``desired_goal`` is already the next
    one; only on such a step does the new observation's pair give a different
    reward. ``info`` may be one dict or an array of them (SB3 passes a batch).

    What each reward type needs, and where it raises (:class:`InvalidArgumentError`,
    never a guess):

    * ``"sparse"``: the two goals alone, at any K; ``info`` is not read (HER with or
      without ``copy_info_dict``).
    * ``"dense"`` and ``"cumulative"`` follow the subgoal active *after* the step,
      which neither goal says once a step moves the pointer on, so from K = 2 they
      cannot be relabeled and ``compute_reward`` raises. At K = 1, ``"cumulative"``
      needs the goals alone, and ``"dense"`` the end effector before the step
      (``info["previous_achieved_goal"]``, which only this env adds and HER keeps
      only with ``copy_info_dict``).

    The agent wrappers wrap the plain :class:`SeqReachEnv`: their flat views are
    not goal envs.
    """

    reports_previous_achieved = True  # info["previous_achieved_goal"], which compute_reward's progress term reads

    def __init__(self, arm: str = "panda", depth: int = 1, *, reward_type: str = "sparse", **kwargs):
        super().__init__(arm, depth, reward_type=reward_type, **kwargs)

    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray | float:
        distance = goal_distance(achieved_goal, desired_goal)
        infos = _infos(info, np.shape(distance))
        reached = rules.within(distance, self.success_threshold)  # the goal, the subgoal active before the step
        if self.reward_type != "sparse" and self.depth > 1:
            raise InvalidArgumentError(
                f"compute_reward cannot relabel reward_type={self.reward_type!r} at K = {self.depth}: its terms follow "
                "the subgoal active after the step, which the goals do not say once a step reaches one; make the "
                "env with reward_type='sparse' (the bare ids' default), a function of the two goals alone"
            )
        if self.reward_type == "sparse":
            terms = {"reached_now": reached}
        elif self.reward_type == "dense":
            if any("previous_achieved_goal" not in i for i in infos):
                raise InvalidArgumentError(
                    "compute_reward under reward_type='dense' reads info['previous_achieved_goal'] (the progress "
                    "term), and these infos lack it; SB3's HerReplayBuffer keeps infos only with "
                    "replay_buffer_kwargs={'copy_info_dict': True}, or make the env with reward_type='sparse' "
                    "(the bare ids' default, a function of the two goals alone, as Fetch's)"
                )
            previous = np.array([i["previous_achieved_goal"] for i in infos], dtype=np.float64).reshape(
                np.shape(achieved_goal)
            )
            terms = {"distance_before": goal_distance(previous, desired_goal), "reached_now": reached}
        else:
            terms = {"reached": reached}  # at K = 1 the subgoals reached after the step: this one or none
        reward, _ = rules.reward_terms(self.reward_type, self.subgoal_bonus, distance=distance, **terms)
        return reward if np.ndim(reward) else float(reward)

    def _subgoals_before(self, infos: list[dict], shape: tuple) -> np.ndarray:
        """The subgoals reached before each step, from its info's counts; at K = 1 always 0 (reaching the one target
        ends the episode), so there the infos need not hold them (HER without ``copy_info_dict``)."""
        if self.depth == 1:
            return np.zeros(shape)
        return _info_column(infos, "subgoals_reached", shape) - _info_column(infos, "subgoal_reached", shape)

    def compute_terminated(self, achieved_goal, desired_goal, info) -> bool | np.ndarray:
        """Whether reaching ``desired_goal`` ends the episode: only on the last subgoal, read from ``info``'s counts
        (the subgoals reached before the step), never from the env's live state; batched as ``compute_reward``."""
        distance = goal_distance(achieved_goal, desired_goal)
        before = self._subgoals_before(_infos(info, np.shape(distance)), np.shape(distance))
        terminated = rules.within(distance, self.success_threshold) & (before >= self.depth - 1)
        return terminated if np.ndim(terminated) else bool(terminated)

    def compute_truncated(self, achieved_goal, desired_goal, info) -> bool:
        return self.truncates_itself and self.elapsed_steps >= self.max_episode_steps


__all__ = [
    "ARMS",
    "REWARD_TYPES",
    "SeqReachEnv",
    "SeqReachGoalEnv",
    "display_available",
    "goal_distance",
    "validate_depth",
]
