"""Many episodes of one SeqReach task advanced together: one Python call per control step for all of them.

:class:`SeqReachBatch` holds N :class:`~seqreach_gym.env.SeqReachEnv` of one arm
and depth and steps any subset of them at once. Each env keeps its own
``MjData`` and its own ``np_random``: a reset is the env's own ``reset``, so a
seeded row starts exactly the episode a ``gym.make`` env would. A step does,
as arrays over the rows, what :meth:`SubgoalEnv.step <seqreach_gym.subgoal_env.SubgoalEnv.step>`
does for one env (the same floating-point operations in the same order, so the
episodes are the same bit for bit, which the tests hold); only the actuator
command and the physics calls stay a loop over the rows' ``MjData``. The
subgoal bookkeeping is written back to each env after every step, so anything
that reads an env (the DLS expert, ``render``) sees its current state.

It is an implementation detail of the evaluation, demo-collection and RL loops:
the ``gym.make`` envs do not use it and do not change.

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

from seqreach_gym.distance import goal_distance
from seqreach_gym.env import SeqReachEnv, SeqReachGoalEnv
from seqreach_gym.errors import InvalidActionError, InvalidArgumentError, ResetNeededError

# The per-env info's Python types, so that info_dicts() equals what env.step returns, key by key
# (which reward terms a step has depends on the env's reward_type; array entries stay arrays).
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

# Episode state of a row (the env's ``_episode_over``: None before the first reset, then whether it ended).
_NEVER_RESET, _RUNNING, _OVER = -1, 0, 1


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
        columns = {
            k: list(v.copy()) if v.ndim > 1 else [_INFO_TYPES.get(k, _identity)(x) for x in v.tolist()]
            for k, v in self.info.items()
        }
        return [dict(zip(columns, values, strict=True)) for values in zip(*columns.values(), strict=True)]


def _identity(value):
    return value


class SeqReachBatch:
    """N SeqReach envs of one arm and depth, stepped together (see the module docstring).

    Args:
        envs: Bare :class:`SeqReachEnv` (or subclasses, e.g. the goal env) of one arm,
            depth and set of task parameters; they are reset and stepped through this
            batch from now on.
    """

    def __init__(self, envs: Sequence[SeqReachEnv]):
        envs = list(envs)
        if not envs or not all(isinstance(env, SeqReachEnv) for env in envs):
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
        fields = (
            "arm",
            "depth",
            "success_threshold",
            "max_joint_delta",
            "frame_skip",
            "subgoal_bonus",
            "reward_type",
            "max_episode_steps",
        )
        for env in envs[1:]:
            differing = [f for f in fields if getattr(env, f) != getattr(first, f)]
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
        self._goal_env = isinstance(first, SeqReachGoalEnv)  # adds the end effector before each step to its info
        self.action_shape = first.action_space.shape
        am = first.arm_model
        self.n_joints = am.n_joints
        self._ctrl_low, self._ctrl_high, self._ctrl_clipped = am.ctrl_low, am.ctrl_high, first._ctrl_clipped
        self._qpos_index, self._qvel_index, self._ctrl_index = first._qpos_index, first._qvel_index, first._ctrl_index
        self._ee_site = am.ee_site_id
        # Where every index is a slice, each row's qpos, qvel, ctrl and end effector are views into its
        # MjData (valid for the data's lifetime), so a step copies rows instead of indexing again.
        self._views = None
        if all(isinstance(i, slice) for i in (self._qpos_index, self._qvel_index, self._ctrl_index)):
            self._views = [
                (
                    env.data,
                    env.data.ctrl[self._ctrl_index],
                    env.data.qpos[self._qpos_index],
                    env.data.qvel[self._qvel_index],
                    env.data.site_xpos[self._ee_site],
                )
                for env in envs
            ]
        self._all = np.arange(self.n)
        self.targets = np.zeros((self.n, self.depth, 3))
        self.active = np.zeros(self.n, np.int64)
        self.reached = np.zeros(self.n, np.int64)
        self.elapsed = np.zeros(self.n, np.int64)
        self.state = np.full(self.n, _NEVER_RESET, np.int8)
        self._human = {
            i for i, env in enumerate(envs) if env.render_mode == "human"
        }  # redrawn after each step, as env.step does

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
            env = self.envs[i]
            observation, info = env.reset(seed=seed, options=option)
            self.targets[i] = env.targets
            self.active[i] = self.reached[i] = self.elapsed[i] = 0
            self.state[i] = _RUNNING
            observations.append(observation)
            infos.append(info)
        if not observations:
            return {
                k: np.zeros((0, *space.shape), space.dtype) for k, space in self.envs[0].observation_space.items()
            }, []
        return {k: np.stack([o[k] for o in observations]) for k in observations[0]}, infos

    def step(self, actions: np.ndarray, rows: Sequence[int] | np.ndarray | None = None) -> BatchStep:
        """Advance ``rows`` (default: all, in order) by one control step; ``actions[j]`` drives ``rows[j]``."""
        sys.audit("seqreach.env.step")
        rows = self.rows(rows)
        m, n, depth = len(rows), self.n_joints, self.depth
        actions = self._validated(actions, rows)
        if (self.state[rows] != _RUNNING).any():
            self._raise_not_running(rows)
        row_list = rows.tolist()
        observation = np.empty((m, 2 * n + 3))
        if self._views is not None:
            before = self._step_views(row_list, actions, observation)
        else:
            before = self._step_indexed(row_list, actions, observation)
        ee = observation[:, 2 * n :]

        elapsed = self.elapsed[rows] + 1
        targets = self.targets[rows]
        index = self._all[:m]
        active = self.active[rows]
        distance = goal_distance(ee, targets[index, active])
        reached_now = distance < self.success_threshold
        reached = self.reached[rows]
        if reached_now.any():  # as env.step: the pointer moves on and the distance is to the new active target
            reached = reached + reached_now
            active = np.where(reached_now, np.minimum(reached, depth - 1), active)
            distance = np.where(reached_now, goal_distance(ee, targets[index, active]), distance)
            self.reached[rows], self.active[rows] = reached, active
        terminated = reached == depth
        truncated = ~terminated & (elapsed >= self.max_episode_steps)
        done = terminated | truncated
        reward, terms = self._reward(before, ee, targets[index, active], distance, reached_now, reached, terminated)
        self.elapsed[rows] = elapsed
        if done.any():
            self.state[rows[done]] = _OVER
        for env, a, r, e, over in zip(
            [self.envs[i] for i in row_list],
            active.tolist(),
            reached.tolist(),
            elapsed.tolist(),
            done.tolist(),
            strict=True,
        ):
            env.active_index, env.subgoals_reached, env.elapsed_steps, env._episode_over = a, r, e, over
        for i in self._human.intersection(row_list):
            self.envs[i].render()
        return BatchStep(
            observation={
                "observation": observation,
                "achieved_goal": ee.copy(),
                "desired_goal": targets[index, active],
                "targets": targets.reshape(m, 3 * depth),
                "active_index": active[:, None].copy(),
            },
            reward=reward,
            terminated=terminated,
            truncated=truncated,
            info={
                "is_success": terminated.copy(),
                "subgoals_reached": reached.copy(),
                "active_index": active.copy(),
                "distance": distance,
                **terms,
                "subgoal_reached": reached_now,
                **({"previous_achieved_goal": before} if self._goal_env else {}),
            },
        )

    def _reward(
        self, before, ee, active_targets, distance, reached_now, reached, terminated
    ) -> tuple[np.ndarray, dict]:
        """:meth:`SubgoalEnv._reward <seqreach_gym.subgoal_env.SubgoalEnv._reward>` of every row (the same
        operations)."""
        if self.reward_type == "dense":
            progress = goal_distance(before, active_targets) - distance
            subgoal = self.subgoal_bonus * reached_now.astype(np.float64)
            return progress + subgoal, {"reward_progress": progress, "reward_subgoal": subgoal}
        if self.reward_type == "sparse":
            sparse = np.where(terminated, 0.0, -1.0)
            return sparse, {"reward_sparse": sparse}
        reward_distance, reward_subgoal = -distance, self.subgoal_bonus * reached.astype(np.float64)
        return reward_distance + reward_subgoal, {"reward_distance": reward_distance, "reward_subgoal": reward_subgoal}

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
    def _commands(self, qpos: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """The actuator commands ``env._apply_action`` sends, for every row at once (the same operations)."""
        command = qpos + actions * self.max_joint_delta
        if self._ctrl_clipped:  # np.clip's values, for finite commands, without its per-call cost
            np.minimum(np.maximum(command, self._ctrl_low, out=command), self._ctrl_high, out=command)
        return command

    def _step_views(self, row_list: list[int], actions: np.ndarray, observation: np.ndarray) -> np.ndarray:
        """Step the rows, writing their new proprioception into ``observation``; the end effectors before the step."""
        n, views = self.n_joints, self._views
        handles = [views[i] for i in row_list]
        before = np.array([h[4] for h in handles]).reshape(len(row_list), 3)
        command = self._commands(np.array([h[2] for h in handles]).reshape(len(row_list), n), actions)
        model, nstep, step, kinematics = self.model, self.frame_skip, mujoco.mj_step, mujoco.mj_kinematics
        for row, c, (data, ctrl, qpos, qvel, ee) in zip(observation, command, handles, strict=True):
            ctrl[:] = c
            step(model, data, nstep=nstep)
            kinematics(model, data)  # positions of the new state, not of the last substep (as the env does)
            row[:n] = qpos
            row[n : 2 * n] = qvel
            row[2 * n :] = ee
        return before

    def _step_indexed(self, row_list: list[int], actions: np.ndarray, observation: np.ndarray) -> np.ndarray:
        n, datas = self.n_joints, [self.envs[i].data for i in row_list]
        before = np.array([d.site_xpos[self._ee_site] for d in datas]).reshape(len(row_list), 3)
        command = self._commands(np.array([d.qpos[self._qpos_index] for d in datas]).reshape(len(row_list), n), actions)
        for row, c, data in zip(observation, command, datas, strict=True):
            data.ctrl[self._ctrl_index] = c
            mujoco.mj_step(self.model, data, nstep=self.frame_skip)
            mujoco.mj_kinematics(self.model, data)
            row[:n] = data.qpos[self._qpos_index]
            row[n : 2 * n] = data.qvel[self._qvel_index]
            row[2 * n :] = data.site_xpos[self._ee_site]
        return before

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

    def _raise_not_running(self, rows: np.ndarray) -> None:
        states = self.state[rows]
        j = int(np.flatnonzero(states != _RUNNING)[0])
        when = "before the first reset()" if states[j] == _NEVER_RESET else "after the episode ended"
        raise ResetNeededError(f"step() called on row {int(rows[j])} {when}; reset that row to start an episode")


__all__ = ["BatchStep", "SeqReachBatch"]
