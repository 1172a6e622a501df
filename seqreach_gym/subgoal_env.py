"""What every task family shares: K subgoals reached in order, and the episode around them.

:class:`SubgoalEnv` holds the lifecycle (reset bookkeeping, the subgoal pointer
and its advance on reach, the dense reward, termination and truncation, the
errors for stepping out of an episode), the checks on common arguments, and
rendering with the targets drawn. A family says how its body moves and what it
observes through a few hooks: ``_reset_physics``, ``_sample_targets``,
``_apply_action``, ``_achieved`` (the point that must reach subgoal ``k``),
``_get_obs`` and ``_default_camera``.
"""

from __future__ import annotations

import functools
import math
import os
import sys
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from seqreach_gym import compat, rules
from seqreach_gym._spec import check_caller_time_limit
from seqreach_gym.distance import point_distance
from seqreach_gym.errors import InvalidActionError, InvalidArgumentError, RenderUnavailableError, ResetNeededError

_ACTIVE_RGBA = np.array([0.9, 0.15, 0.1, 0.9], dtype=np.float32)
_PENDING_RGBA = np.array([0.2, 0.4, 0.9, 0.5], dtype=np.float32)
_REACHED_RGBA = np.array([0.2, 0.8, 0.3, 0.5], dtype=np.float32)


def display_available() -> bool:
    """Whether a window can open here (``render_mode="human"`` needs an X11 or Wayland display)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def checked_float(
    name: str, value: object, *, minimum: float | None = None, positive: bool = False, maximum: float | None = None
) -> float:
    """``value`` as a finite float (``> 0`` if ``positive``, ``>= minimum`` and ``<= maximum`` if given), else
    :class:`InvalidArgumentError`."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    ok = (
        math.isfinite(number)
        and (not positive or number > 0)
        and (minimum is None or number >= minimum)
        and (maximum is None or number <= maximum)
    )
    if not ok:
        wanted = (
            "a finite number"
            + (" > 0" if positive else "")
            + (f" >= {minimum}" if minimum is not None else "")
            + (f" and <= {maximum}" if maximum is not None else "")
        )
        raise InvalidArgumentError(f"{name} must be {wanted}, got {value!r}")
    return number


REWARD_TYPES: tuple[str, ...] = ("dense", "sparse", "cumulative")


def check_reward_type(reward_type: object) -> str:
    """``reward_type`` if it is one of :data:`REWARD_TYPES`, else :class:`InvalidArgumentError` naming them."""
    if not isinstance(reward_type, str) or reward_type not in REWARD_TYPES:
        raise InvalidArgumentError(
            f"reward_type must be one of {', '.join(map(repr, REWARD_TYPES))}, got {reward_type!r}"
        )
    return reward_type


def check_render_mode(render_mode: str | None) -> list[str]:
    """The render modes this machine offers; :class:`RenderUnavailableError` for ``human`` without a display."""
    modes = ["human", "rgb_array"] if display_available() else ["rgb_array"]
    if render_mode == "human" and "human" not in modes:
        raise RenderUnavailableError(
            "render_mode='human' needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set; "
            "use render_mode='rgb_array' (frames as arrays; headless with MUJOCO_GL=egl)"
        )
    if render_mode is not None and render_mode not in modes:
        raise InvalidArgumentError(f"render_mode must be one of {modes} or None, got {render_mode!r}")
    return modes


class SubgoalEnv(gym.Env):
    """Reach ``depth`` subgoals in order (see the module docstring for the hooks).

    Subclasses set, before using the lifecycle: ``depth``, ``thresholds`` (one
    success radius per subgoal, m), ``subgoal_bonus``, ``reward_type`` (one of
    :data:`REWARD_TYPES`), ``max_episode_steps``, ``model``, ``data``,
    ``render_mode``, ``action_space``, ``observation_space`` and ``targets``
    (``(depth, 3)``), then call :meth:`_init_episode_state`.

    Rewards (``reward_type``; the terms are also in ``info``):

    * ``"dense"`` (the default): ``subgoal_bonus`` once, on the step that reaches a
      subgoal (``info["reward_subgoal"]``), plus the step's progress towards the
      subgoal active after it, the distance from the point before the step minus
      the distance after (``info["reward_progress"]``). Progress telescopes within
      a subgoal, so an episode's return is ``subgoal_bonus`` per subgoal reached
      plus the distance it closed: stalling earns nothing and finishing pays most
      (tested for K up to 8). At K = 1 this is potential-based shaping (Ng, Harada
      and Russell, 1999) of a sparse bonus on reaching the target.
    * ``"sparse"``: Fetch's sparse reward on the active subgoal: 0 on a step that
      reaches it, -1 on every other step (``info["reward_sparse"]``). It is a
      function of the point after the step and the subgoal active before it alone,
      so HER relabels it from the two goals at any K (the goal envs' default); the
      sequence is carried by the observation (``active_index``, ``desired_goal``).
    * ``"cumulative"``: ``-distance + subgoal_bonus * subgoals_reached``, the
      reward of the first releases (``info["reward_distance"]``,
      ``info["reward_subgoal"]``). Each reached subgoal raises every later step's
      reward, and reaching the last one ends that stream, so for K >= 2 an agent
      that stalls before the last target earns more than one that finishes: kept
      to reproduce results recorded with it, not for learning.
    """

    _reward_type, _subgoal_bonus = "dense", 1.0  # until a family's __init__ sets them
    # Whether the env truncates its own episodes after ``max_episode_steps``. An env built directly (the batches,
    # the DLS expert's rollouts) does; one built by ``gym.make`` does not: the ``TimeLimit`` Gymnasium adds does it,
    # so ``gym.make(id, max_episode_steps=N)`` truncates after N steps (see ``seqreach_gym.seqreach``).
    truncates_itself = True

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 25}

    def _init_render_options(self, width, height, camera_id, camera_name) -> None:
        """Gymnasium's MuJoCo render arguments: frame ``width`` x ``height`` (None: the model's offscreen size) and the
        camera, by id or by name (not both; neither: the env's default view)."""
        for name, value in (("width", width), ("height", height)):
            if value is not None and (
                isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 1 <= value <= 8192
            ):
                raise InvalidArgumentError(f"{name} must be an int in 1..8192 pixels or None, got {value!r}")
        if camera_id is not None and camera_name is not None:
            raise InvalidArgumentError("give camera_id or camera_name, not both")
        cameras = [self.model.camera(i).name for i in range(self.model.ncam)]
        if camera_name is not None and camera_name not in cameras:
            raise InvalidArgumentError(
                f"camera_name {camera_name!r} is not a camera of this model; its cameras: {cameras or 'none'}"
            )
        if camera_id is not None and (
            isinstance(camera_id, bool)
            or not isinstance(camera_id, (int, np.integer))
            or not -1 <= camera_id < self.model.ncam
        ):
            raise InvalidArgumentError(
                f"camera_id must be an int in -1..{self.model.ncam - 1} (-1: the free camera), got {camera_id!r}"
            )
        self.width, self.height, self.camera_id, self.camera_name = width, height, camera_id, camera_name

    def _init_episode_state(self) -> None:
        self.active_index = 0
        self.subgoals_reached = 0
        self.elapsed_steps = 0
        self._episode_over = None  # None before the first reset, then whether the episode has ended
        self._renderer = None

    def __getstate__(self) -> dict:
        # The renderer holds an OpenGL context, which neither copies nor pickles; it is rebuilt lazily.
        return {**self.__dict__, "_renderer": None}

    # ----------------------------------------------------------------- hooks
    def _reset_physics(self) -> None:
        raise NotImplementedError

    def _sample_targets(self) -> np.ndarray:
        raise NotImplementedError

    def _apply_action(self, action: np.ndarray) -> None:
        raise NotImplementedError

    def _achieved(self, k: int) -> np.ndarray:
        """The point that must come within ``thresholds[k]`` of ``targets[k]``."""
        raise NotImplementedError

    def _get_obs(self) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def _default_camera(self) -> dict[str, Any]:
        raise NotImplementedError

    def _marker_positions(self) -> np.ndarray:
        """World positions to draw the targets at (the targets themselves unless in another frame)."""
        return self.targets

    def _markers(self) -> list[tuple[np.ndarray, float, np.ndarray]]:
        """``(position, radius, rgba)`` of each marker a frame draws: the active target red, the others blue
        until reached, then green; each as large as its success radius."""
        markers = []
        for k, target in enumerate(self._marker_positions()):
            rgba = _REACHED_RGBA if k < self.subgoals_reached else _PENDING_RGBA
            if k == self.active_index and self.subgoals_reached < self.depth:
                rgba = _ACTIVE_RGBA
            markers.append((target, self.thresholds[k], rgba))
        return markers

    # ----------------------------------------------------------------- state
    @property
    def active_target(self) -> np.ndarray:
        return self.targets[self.active_index]

    def _get_info(self, distance: float) -> dict[str, Any]:
        return {
            "is_success": self.subgoals_reached == self.depth,
            "subgoals_reached": self.subgoals_reached,
            "active_index": self.active_index,
            "distance": distance,
        }

    # -------------------------------------------------------------- settings
    @property
    def reward_type(self) -> str:
        """One of :data:`REWARD_TYPES`; settable (``set_attr`` included), and checked when set."""
        return self._reward_type

    @reward_type.setter
    def reward_type(self, value: str) -> None:
        self._reward_type = check_reward_type(value)

    @property
    def subgoal_bonus(self) -> float:
        """The reward for reaching a subgoal; settable, a finite number."""
        return self._subgoal_bonus

    @subgoal_bonus.setter
    def subgoal_bonus(self, value: float) -> None:
        self._subgoal_bonus = checked_float("subgoal_bonus", value)

    # ------------------------------------------------------------------- API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if options is not None and not isinstance(options, dict):
            raise InvalidArgumentError(
                f"options must be a dict or None (this env reads none), got {type(options).__name__}"
            )
        sys.audit("seqreach.env.reset", seed)  # what benchmarks.plugins audits a plugin for; free with no hook
        check_caller_time_limit()
        super().reset(seed=seed)
        self._reset_physics()
        self.targets = self._sample_targets()
        self.active_index = 0
        self.subgoals_reached = 0
        self.elapsed_steps = 0
        self._episode_over = False
        if self.render_mode == "human":
            self.render()
        return self._get_obs(), self._get_info(point_distance(self._achieved(0), self.active_target))

    def _validated_action(self, action: Any) -> np.ndarray:
        array = np.asarray(action)
        if array.dtype.kind not in "fiu":
            raise InvalidActionError(f"action dtype must be a real number type (float32 expected), got {array.dtype}")
        if array.shape != self.action_space.shape:
            raise InvalidActionError(
                f"action shape must be {self.action_space.shape} for {self._body_name()!r}, got {array.shape}"
            )
        values = array.ravel().tolist()  # one action's few numbers: Python's min and max cost less than NumPy's
        if not all(map(math.isfinite, values)):
            raise InvalidActionError(f"action must be finite, got {array.tolist()}")
        return np.clip(array, -1.0, 1.0) if min(values) < -1.0 or max(values) > 1.0 else array

    def _body_name(self) -> str:
        return getattr(self, "arm", type(self).__name__)

    def _checked_action(self, action: Any) -> np.ndarray:
        """``action`` checked for a step: the episode must be running, the action valid (then clipped)."""
        if self._episode_over is not False:
            when = "before the first reset()" if self._episode_over is None else "after the episode ended"
            raise ResetNeededError(f"step() called {when}; call reset() to start an episode")
        return self._validated_action(action)

    def step(self, action):
        """One control step of a family whose step is per env (the mobile bodies; SeqReach arms step batch-first,
        :class:`~seqreach_gym.batch.SeqReachBatch`), under the same rules (:mod:`seqreach_gym.rules`)."""
        sys.audit("seqreach.env.step")
        action = self._checked_action(action)
        k = self.active_index
        following = min(k + 1, self.depth - 1)
        before = self._achieved(k).copy()  # the points that must reach the active subgoal and the next, before the step
        before_following = before if following == k else self._achieved(following).copy()
        self._apply_action(action)
        self.elapsed_steps += 1

        distance = point_distance(self._achieved(k), self.active_target)
        reached, completed = rules.advance(self.subgoals_reached, distance, float(self.thresholds[k]), self.depth)
        reached, self.subgoals_reached = bool(reached), int(completed)
        if reached:
            self.active_index = int(rules.active_index(self.subgoals_reached, self.depth))
            distance = point_distance(self._achieved(self.active_index), self.active_target)
        previous = before_following if reached else before  # the point before the step that the active subgoal needs
        terminated = self.subgoals_reached == self.depth
        truncated = self.truncates_itself and not terminated and self.elapsed_steps >= self.max_episode_steps
        self._episode_over = terminated or truncated
        reward, terms = rules.reward_terms(
            self.reward_type,
            self.subgoal_bonus,
            distance=distance,
            distance_before=point_distance(previous, self.active_target),
            reached_now=reached,
            reached=self.subgoals_reached,
        )

        info = self._get_info(distance)
        info.update({name: float(term) for name, term in terms.items()})
        info["subgoal_reached"] = bool(reached)
        if self.render_mode == "human":
            self.render()
        return self._get_obs(), float(reward), bool(terminated), bool(truncated), info

    # ------------------------------------------------------------- rendering
    def render(self):
        if self.render_mode is None:
            return None
        sizes = self.model.vis.global_
        default = (sizes.offwidth, sizes.offheight)
        size = (getattr(self, "width", None) or default[0], getattr(self, "height", None) or default[1])
        if self._renderer is None:
            if self.render_mode == "rgb_array" and not os.environ.get("MUJOCO_GL") and not display_available():
                # Headless, Gymnasium's viewer would reach for GLFW and fail; EGL renders offscreen. Gymnasium reads
                # the variable when a viewer is made, so this sets it for the process (as a user would have to).
                os.environ["MUJOCO_GL"] = "egl"
            camera = {"camera_id": getattr(self, "camera_id", None), "camera_name": getattr(self, "camera_name", None)}
            if camera["camera_id"] is None and camera["camera_name"] is None:
                # the free camera at the env's default view (Gymnasium would look for "track")
                camera = {"camera_id": -1}
            self._renderer = compat.mujoco_renderer(
                self.model, self.data, self._default_camera(), width=size[0], height=size[1], **camera
            )
        try:
            # The offscreen buffer's size, as Gymnasium's MujocoEnv sets it. The viewer reads it once, when it is
            # made, and the model is shared by every env of this arm in the process, so it is put back at once.
            sizes.offwidth, sizes.offheight = size
            viewer = self._renderer._get_viewer(self.render_mode)
        except mujoco.FatalError as exc:
            raise RenderUnavailableError(_render_advice(exc)) from exc
        finally:
            sizes.offwidth, sizes.offheight = default
        # Gymnasium (0.29 and 1.x) fills marker geoms field by field and leaves fields MuJoCo 4 added
        # (e.g. matid) as whatever the scene slot held, which can crash mjr_render;
        # mjv_initGeom initializes every field.
        # A partial over the scene alone: a lambda naming the viewer would make a cycle that keeps the
        # viewer (and its GL context) alive after close() until a full garbage collection.
        viewer._add_marker_to_scene = functools.partial(_add_marker, viewer.scn)
        viewer._markers.clear()  # the offscreen viewer never clears its markers itself
        for position, radius, rgba in self._markers():
            viewer.add_marker(pos=position, radius=radius, rgba=rgba)
        try:
            return compat.render_frame(self._renderer, self.render_mode)
        except mujoco.FatalError as exc:
            raise RenderUnavailableError(_render_advice(exc)) from exc

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _render_advice(exc: Exception) -> str:
    return (
        f"cannot render ({exc}); without a display set MUJOCO_GL=egl (or osmesa) before Python starts, "
        f"MUJOCO_GL is now {os.environ.get('MUJOCO_GL')!r}"
    )


def _add_marker(scene: mujoco.MjvScene, marker: dict) -> None:
    _add_sphere(scene, **marker)


def _add_sphere(scene: mujoco.MjvScene, *, pos: np.ndarray, radius: float, rgba: np.ndarray) -> None:
    """Append a decorative sphere to ``scene`` with every geom field initialized."""
    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(
        scene.geoms[scene.ngeom],
        int(mujoco.mjtGeom.mjGEOM_SPHERE),
        np.full(3, radius),
        np.asarray(pos, dtype=np.float64),
        np.eye(3).ravel(),
        np.asarray(rgba, dtype=np.float32),
    )
    scene.ngeom += 1
