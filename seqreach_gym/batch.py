"""The SeqReach step, batch-first: one Python call per control step for any number of episodes.

:class:`SeqReachBatch` holds N :class:`~seqreach_gym.env.SeqReachEnv` of one arm
and depth and steps any subset of them at once. It is the only implementation
of the step: a ``gym.make`` env's own ``step`` is this batch's step of that env
alone (a batch of one, as ManiSkill3's envs are batch-first), and the
evaluation, demo-collection and RL loops step many envs through one batch.
The rules it applies (the pointer, its advance, the reward) are
:mod:`seqreach_gym.rules`.

Each env keeps its own ``MjData``, its own ``np_random`` and its own episode
state (targets, subgoals reached, steps, whether the episode is over): a reset
is the env's own ``reset``, a step reads the rows' state from their envs and
writes it back, so an env may be stepped alone or in any batch, and anything
that reads an env (the DLS expert, ``render``) sees its current state. Only
the actuator command and the physics calls are a loop over the rows' ``MjData``.

Example:
    >>> batch = SeqReachBatch([SeqReachEnv("panda", 2) for _ in range(4)])
    >>> obs, _ = batch.reset(seeds=[0, 1, 2, 3])
    >>> obs["observation"].shape
    (4, 17)
    >>> out = batch.step(np.zeros((4, 7), np.float32))
    >>> out.reward.shape, out.terminated.dtype
    ((4,), dtype('bool'))
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from seqreach_gym import rules
from seqreach_gym.distance import goal_distance, point_distance
from seqreach_gym.errors import InvalidActionError, InvalidArgumentError, ResetNeededError
from seqreach_gym.subgoal_env import SubgoalEnv

# The per-env info's Python types, so that a row's info equals what a per-env step returned before the step was
# batch-first, key by key (which reward terms a step has depends on the env's reward_type; array entries stay arrays).
_INFO_TYPES = {
    "is_success": bool,
    "subgoals_reached": int,
    "active_index": int,
    "distance": float,
    "reward_progress": float,
    "reward_sparse": float,
    "reward_distance": float,
    "reward_subgoal": float,
    "subgoal_reached": bool,
}

# The task settings every row must share (read off the envs; the reward settings are read at each step).
_TASK_FIELDS = (
    "arm",
    "depth",
    "success_threshold",
    "max_joint_delta",
    "frame_skip",
    "subgoal_bonus",
    "reward_type",
    "max_episode_steps",
)


@dataclass(frozen=True)
class BatchStep:
    """What one batched step returns for its ``m`` rows, in the order they were given.

    Attributes:
        observation: The bare Dict observation, each entry with a leading ``(m,)`` axis.
        reward: ``(m,)`` float64, each row's ``env.step`` reward.
        terminated: ``(m,)`` bool.
        truncated: ``(m,)`` bool.
        info: The keys of ``env.step``'s info, each an array with a leading ``(m,)`` axis.
    """

    observation: dict[str, np.ndarray]
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    info: dict[str, np.ndarray]

    @property
    def done(self) -> np.ndarray:
        return self.terminated | self.truncated

    def info_dicts(self) -> list[dict[str, Any]]:
        """One info dict per row, equal (keys, values and Python types) to what ``env.step`` returns."""
        return [self.row_info(j) for j in range(len(self.reward))]

    def row_info(self, j: int) -> dict[str, Any]:
        """Row ``j``'s info as ``env.step`` returns it: Python scalars, and arrays as copies."""
        return {
            k: v[j].copy() if v.ndim > 1 else _INFO_TYPES.get(k, _identity)(v[j].item()) for k, v in self.info.items()
        }


def _identity(value):
    return value


def _is_seqreach_env(env) -> bool:
    """A :class:`~seqreach_gym.env.SeqReachEnv` (or subclass): a subgoal env on a Menagerie arm, read by its
    hooks rather than its class, so that the env module can step itself through this one."""
    return isinstance(env, SubgoalEnv) and hasattr(env, "arm_model") and hasattr(env, "_qpos_index")


class _One:
    """The rows' form for one env's step: its scalars as Python numbers, its targets as its ``(depth, 3)`` array."""

    distance = staticmethod(point_distance)

    @staticmethod
    def take(targets: np.ndarray, index: int) -> np.ndarray:
        return targets[index]

    @staticmethod
    def moved_on(moved: bool, distance: float, ee: np.ndarray, desired: np.ndarray) -> float:
        return point_distance(ee, desired) if moved else distance


_ONE = _One()


class _Rows:
    """The rows' form for ``m`` envs together: arrays with a leading ``(m,)`` axis; targets ``(m, depth, 3)``."""

    distance = staticmethod(goal_distance)

    def __init__(self, m: int):
        self._index = np.arange(m)

    def take(self, targets: np.ndarray, index: np.ndarray) -> np.ndarray:
        return targets[self._index, index]

    @staticmethod
    def moved_on(moved: np.ndarray, distance: np.ndarray, ee: np.ndarray, desired: np.ndarray) -> np.ndarray:
        return np.where(moved, goal_distance(ee, desired), distance) if moved.any() else distance


class SeqReachBatch:
    """N SeqReach envs of one arm and depth, stepped together (see the module docstring).

    Args:
        envs: Bare :class:`~seqreach_gym.env.SeqReachEnv` (or subclasses, e.g. the goal env) of one arm, depth
            and set of task parameters.
    """

    def __init__(self, envs: Sequence):
        envs = list(envs)
        if not envs or not all(_is_seqreach_env(env) for env in envs):
            raise InvalidArgumentError(
                f"a SeqReachBatch needs one or more SeqReachEnv, got {[type(e).__name__ for e in envs]}"
            )
        if len({id(env) for env in envs}) != len(envs):
            repeated = sorted({i for i, env in enumerate(envs) if any(env is other for other in envs[:i])})
            raise InvalidArgumentError(
                f"a SeqReachBatch needs one env per row; rows {repeated} repeat an earlier row's env (one MjData "
                "would be stepped twice a step)"
            )
        first = envs[0]
        for env in envs[1:]:
            differing = [f for f in _TASK_FIELDS if getattr(env, f) != getattr(first, f)]
            if differing or env.model is not first.model:
                raise InvalidArgumentError(
                    f"the envs of a SeqReachBatch must share one task; they differ in {differing or ['model']}"
                )
        self.envs = envs
        self.n = len(envs)
        self.arm, self.depth = first.arm, first.depth
        self.model, self.frame_skip = first.model, first.frame_skip
        self.max_joint_delta = first.max_joint_delta
        self.success_threshold = float(first.success_threshold)
        self._goal_env = first.reports_previous_achieved  # the goal env adds the end effector before each step
        self.action_shape = first.action_space.shape
        am = first.arm_model
        self.n_joints = am.n_joints
        self._ctrl_low, self._ctrl_high, self._ctrl_clipped = am.ctrl_low, am.ctrl_high, first._ctrl_clipped
        self._qpos_index, self._qvel_index, self._ctrl_index = first._qpos_index, first._qvel_index, first._ctrl_index
        self._ee_site = am.ee_site_id
        self._sliced = all(isinstance(i, slice) for i in (self._qpos_index, self._qvel_index, self._ctrl_index))
        self._all = np.arange(self.n)

    # The task settings a user may change on the envs (set_attr): read from them, never copied, so the batch's steps
    # and the envs' own compute_reward agree.
    @property
    def reward_type(self) -> str:
        return self.envs[0].reward_type

    @property
    def subgoal_bonus(self) -> float:
        return self.envs[0].subgoal_bonus

    @property
    def max_episode_steps(self) -> int:
        return self.envs[0].max_episode_steps

    # ------------------------------------------------------------------ API
    def reset(
        self,
        rows: Sequence[int] | np.ndarray | None = None,
        *,
        seeds: Sequence[int | None] | None = None,
        options: Sequence[dict | None] | None = None,
    ) -> tuple[dict[str, np.ndarray], list[dict[str, Any]]]:
        """Reset ``rows`` (default: all) with the envs' own ``reset``; their stacked observations and the infos."""
        rows = self.rows(rows)
        seeds = [None] * len(rows) if seeds is None else list(seeds)
        options = [None] * len(rows) if options is None else list(options)
        if not len(seeds) == len(options) == len(rows):
            raise InvalidArgumentError(f"reset got {len(rows)} rows, {len(seeds)} seeds and {len(options)} options")
        observations, infos = [], []
        for i, seed, option in zip(rows.tolist(), seeds, options, strict=True):
            observation, info = self.envs[i].reset(seed=seed, options=option)
            observations.append(observation)
            infos.append(info)
        if not observations:
            return {
                k: np.zeros((0, *space.shape), space.dtype) for k, space in self.envs[0].observation_space.items()
            }, []
        return {k: np.stack([o[k] for o in observations]) for k in observations[0]}, infos

    def step(self, actions: np.ndarray, rows: Sequence[int] | np.ndarray | None = None) -> BatchStep:
        """Advance ``rows`` (default: all, in order) by one control step; ``actions[j]`` drives ``rows[j]``."""
        rows = self.rows(rows)
        envs = [self.envs[i] for i in rows.tolist()]
        actions = self._validated(actions, rows)
        for j, env in enumerate(envs):
            if env._episode_over is not False:
                when = "before the first reset()" if env._episode_over is None else "after the episode ended"
                raise ResetNeededError(
                    f"step() called on row {int(rows[j])} {when}; reset that row to start an episode"
                )
        return self.step_checked(envs, actions)

    def step_checked(self, envs: list, actions: np.ndarray) -> BatchStep:
        """The step of ``envs`` (rows of this batch whose episodes run) under ``actions`` already checked: ``(m,
        *action_shape)``, finite, in [-1, 1]. What :meth:`step` does after its checks."""
        m, n, depth = len(envs), self.n_joints, self.depth
        observation, before = self._start(envs, actions)
        rows = _Rows(m)
        completed = np.fromiter((env.subgoals_reached for env in envs), np.int64, m)
        elapsed = np.fromiter((env.elapsed_steps for env in envs), np.int64, m)
        truncates = np.fromiter((env.truncates_itself for env in envs), bool, m)
        targets = np.array([env.targets for env in envs], dtype=np.float64).reshape(m, depth, 3)
        active, reached, distance, reached_now, terminated, truncated, elapsed, reward, terms, desired = self._rules(
            rows, observation[:, 2 * n :], before, targets, completed, elapsed, truncates
        )
        for env, a, r, e, over in zip(
            envs, active.tolist(), reached.tolist(), elapsed.tolist(), (terminated | truncated).tolist(), strict=True
        ):
            self._finish(env, a, r, e, over)
        return BatchStep(
            observation={
                "observation": observation,
                "achieved_goal": observation[:, 2 * n :].copy(),
                "desired_goal": desired,
                "targets": targets.reshape(m, 3 * depth),
                "active_index": active[:, None].copy(),
            },
            reward=reward,
            terminated=terminated,
            truncated=truncated,
            info={
                "is_success": terminated.copy(),
                "subgoals_reached": reached,
                "active_index": active.copy(),
                "distance": distance,
                **terms,
                "subgoal_reached": reached_now,
                **({"previous_achieved_goal": before} if self._goal_env else {}),
            },
        )

    def step_one(self, env, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """One env's step (a row of this batch) under an ``action`` already checked, as Gymnasium's ``step`` returns
        it: :meth:`step_checked`'s step of one row, its rules on Python scalars rather than arrays of one."""
        n = self.n_joints
        observation, before = self._start([env], action[None])
        active, reached, distance, reached_now, terminated, truncated, elapsed, reward, terms, desired = self._rules(
            _ONE,
            observation[0, 2 * n :],
            before[0],
            env.targets,
            env.subgoals_reached,
            env.elapsed_steps,
            env.truncates_itself,
        )
        self._finish(env, active, reached, elapsed, terminated or truncated)
        info = {
            "is_success": terminated,
            "subgoals_reached": reached,
            "active_index": active,
            "distance": distance,
            **terms,
            "subgoal_reached": reached_now,
            **({"previous_achieved_goal": before[0].copy()} if self._goal_env else {}),
        }
        obs = {
            "observation": observation[0],
            "achieved_goal": observation[0, 2 * n :].copy(),
            "desired_goal": desired.copy(),
            "targets": env.targets.flatten(),
            "active_index": np.array([active], dtype=np.int64),
        }
        return obs, float(reward), terminated, truncated, info

    def _start(self, envs: list, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The physics of every row (:meth:`_physics`): the new proprioception ``(m, 2n + 3)`` and the end effectors
        before the step ``(m, 3)``."""
        sys.audit("seqreach.env.step")  # what benchmarks.plugins audits a plugin for; free with no hook
        observation = np.empty((len(envs), 2 * self.n_joints + 3))
        return observation, self._physics(envs, actions, observation)

    def _rules(self, kernel, ee, before, targets, completed, elapsed, truncates) -> tuple:
        """The one implementation of the step's rules (:mod:`seqreach_gym.rules`): the pointer, its advance, the
        episode's end and the reward, given the end effectors after (``ee``) and ``before`` the step, each row's
        ``targets``, subgoals ``completed`` and ``elapsed`` steps before it, and whether it ``truncates`` itself.

        ``kernel`` is the form of the rows: :data:`_ONE` (one row's Python scalars, the cheaper form for one) or
        :class:`_Rows` (arrays with a leading ``(m,)`` axis); both do the same IEEE double operations in the same
        order (:mod:`seqreach_gym.distance`), so a row's bits do not depend on its batch.

        Returns ``(active, reached, distance, reached_now, terminated, truncated, elapsed, reward, terms,
        desired_goal)`` after the step."""
        depth = self.depth
        distance = kernel.distance(ee, kernel.take(targets, rules.active_index(completed, depth)))
        reached_now, reached = rules.advance(completed, distance, self.success_threshold, depth)
        active = rules.active_index(reached, depth)
        desired = kernel.take(targets, active)
        distance = kernel.moved_on(reached_now, distance, ee, desired)  # the distance to the new active target
        elapsed = elapsed + 1
        terminated = reached == depth
        truncated = truncates & (reached != depth) & (elapsed >= self.max_episode_steps)
        reward, terms = rules.reward_terms(
            self.reward_type,
            self.subgoal_bonus,
            distance=distance,
            distance_before=kernel.distance(before, desired),
            reached_now=reached_now,
            reached=reached,
        )
        return active, reached, distance, reached_now, terminated, truncated, elapsed, reward, terms, desired

    @staticmethod
    def _finish(env, active: int, reached: int, elapsed: int, over: bool) -> None:
        """Write a row's episode state back to its env (the source of truth between steps); redraw a human view."""
        env.active_index, env.subgoals_reached, env.elapsed_steps, env._episode_over = active, reached, elapsed, over
        if env.render_mode == "human":
            env.render()

    def rows(self, rows: Sequence[int] | np.ndarray | None) -> np.ndarray:
        """``rows`` as an index array (None: every row), each in range and given once."""
        if rows is None or rows is self._all:
            return self._all
        given = np.asarray(rows)
        if given.size and (given.dtype.kind not in "iu"):
            raise InvalidArgumentError(f"rows must be ints (row indices), got {given.dtype}: {given.tolist()}")
        rows = given.astype(np.int64).reshape(-1)
        if len(rows) and (
            rows.min() < 0 or rows.max() >= self.n or len(rows) > 1 and np.count_nonzero(np.bincount(rows)) != len(rows)
        ):
            raise InvalidArgumentError(f"rows must be distinct and in 0..{self.n - 1}, got {rows.tolist()}")
        return rows

    # -------------------------------------------------------------- helpers
    def _physics(self, envs: list, actions: np.ndarray, observation: np.ndarray) -> np.ndarray:
        """Command and step every row's arm, writing its new proprioception into ``observation``; the end effectors
        before the step.

        The command is ``qpos + action * max_joint_delta``, clipped to the control range; after the ``frame_skip``
        substeps, forward kinematics gives the positions of the new state (not of the last substep)."""
        views = [self._views(env) for env in envs]
        if len(views) == 1:  # an env's own step: its arrays as they are, not stacked (the same operations)
            before = views[0][4].copy()
            self._drive(views[0], self._clipped(views[0][2] + actions[0] * self.max_joint_delta), observation[0])
            return before[None]
        before = np.array([v[4] for v in views]).reshape(len(views), 3)
        commands = self._clipped(np.array([v[2] for v in views]) + actions * self.max_joint_delta)
        for view, command, row in zip(views, commands, observation, strict=True):
            self._drive(view, command, row)
        return before

    def _clipped(self, command: np.ndarray) -> np.ndarray:
        """``command`` clipped to the control range in place: np.clip's values, for finite commands, without its
        per-call cost."""
        if self._ctrl_clipped:
            np.minimum(np.maximum(command, self._ctrl_low, out=command), self._ctrl_high, out=command)
        return command

    def _drive(self, view: tuple, command: np.ndarray, row: np.ndarray) -> None:
        """One row's physics: the command to its actuators, ``frame_skip`` substeps, kinematics, its proprioception
        into ``row``."""
        data, ctrl, qpos, qvel, ee = view
        if ctrl is None:  # joints or actuators not contiguous in the model: indexed, not viewed
            data.ctrl[self._ctrl_index] = command
        else:
            ctrl[:] = command
        mujoco.mj_step(self.model, data, nstep=self.frame_skip)
        mujoco.mj_kinematics(self.model, data)
        if qvel is None:
            qpos, qvel, ee = data.qpos[self._qpos_index], data.qvel[self._qvel_index], data.site_xpos[self._ee_site]
        n = self.n_joints
        row[:n] = qpos
        row[n : 2 * n] = qvel
        row[2 * n :] = ee

    def _views(self, env) -> tuple:
        """``(data, ctrl, qpos, qvel, ee)`` of an env: views into its ``MjData`` (valid for the data's life, so kept on
        the env while its data is the same), the indexed ones None where an index is not a slice."""
        data = env.data
        if not self._sliced:  # indexing copies: read afresh each step
            return data, None, data.qpos[self._qpos_index], None, data.site_xpos[self._ee_site]
        views = env.__dict__.get("_step_views")
        if views is None or views[0] is not data:
            views = env._step_views = (
                data,
                data.ctrl[self._ctrl_index],
                data.qpos[self._qpos_index],
                data.qvel[self._qvel_index],
                data.site_xpos[self._ee_site],
            )
        return views

    def _validated(self, actions, rows: np.ndarray) -> np.ndarray:
        """The rows' actions as ``env.step`` checks them: a real dtype, one action per row, finite; clipped
        to [-1, 1]."""
        array = np.asarray(actions)
        if array.dtype.kind not in "fiu":
            raise InvalidActionError(f"action dtype must be a real number type (float32 expected), got {array.dtype}")
        if array.shape != (len(rows), *self.action_shape):
            raise InvalidActionError(
                f"actions must have shape {(len(rows), *self.action_shape)} (one action per stepped row) for "
                f"{self.arm!r}, got {array.shape}"
            )
        if not len(array):
            return array
        low, high = array.min(), array.max()  # NaN propagates through both
        if not (-np.inf < low and high < np.inf):
            bad = rows[~np.all(np.isfinite(array.reshape(len(rows), -1)), axis=1)]
            raise InvalidActionError(f"action must be finite; rows {bad.tolist()} are not")
        return np.clip(array, -1.0, 1.0) if low < -1.0 or high > 1.0 else array


__all__ = ["BatchStep", "SeqReachBatch"]
