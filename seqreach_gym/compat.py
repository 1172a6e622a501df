"""Where gymnasium 0.29 and gymnasium 1.x differ, in one place.

SeqReach runs on two stacks (README): gymnasium 0.29 with imitation as declared,
and gymnasium 1.x with gymnasium-robotics 1.4. Everything that differs between
them for this code goes through this module:

* **registration.** 0.29 runs every ``gymnasium.envs`` entry point on ``import
  gymnasium``, so ``gym.make("SeqReach-panda-K3-v0")`` works in a fresh process;
  1.0 removed that plugin hook, and a script imports ``seqreach_gym`` first (or
  names ``"seqreach_gym:SeqReach-panda-K3-v0"``), as every 1.x env package asks.
  :data:`PLUGIN_HOOK` says which.
* **the MuJoCo renderer.** 0.29's ``MujocoRenderer`` takes the camera at each
  ``render`` call and sizes its offscreen viewer from the model; 1.x takes size
  and camera when it is made and ``render`` takes the mode alone.
  :func:`mujoco_renderer` and :func:`render_frame` hide that, chosen by the
  renderer's own signature, not by a version number.
* **imitation.** imitation 1.0.x, the latest, declares ``gymnasium~=0.29``; on
  1.x it is installed without its requirements. :func:`require_imitation` names
  the install line for the stack at hand when it is missing.

Wrapper attribute forwarding (removed in 1.0) needs nothing here: the code reads
env attributes through ``env.unwrapped`` or ``get_wrapper_attr``, which both
versions have. SeqReach uses SB3's vector envs, not ``gymnasium.vector``.

The module imports nothing heavy at the top (the versions come from package
metadata), so it is safe anywhere, even while ``import gymnasium`` is running.
"""

from __future__ import annotations

import functools
import importlib.metadata
import inspect
from typing import Any

from seqreach_gym.errors import MissingDependencyError


def _version(package: str) -> tuple[int, ...]:
    parts = []
    for part in importlib.metadata.version(package).split(".")[:3]:
        digits = "".join(ch for ch in part if ch.isdigit())
        parts.append(int(digits or 0))
    return tuple(parts)


GYMNASIUM_VERSION: tuple[int, ...] = _version("gymnasium")
"""The installed gymnasium's (major, minor, patch), read from its metadata (safe while gymnasium is importing)."""

GYMNASIUM_1: bool = GYMNASIUM_VERSION >= (1, 0)
"""Whether this is the gymnasium 1.x stack."""

PLUGIN_HOOK: bool = not GYMNASIUM_1
"""Whether ``import gymnasium`` registers SeqReach's ids itself (0.29's ``gymnasium.envs`` entry point)."""

IMITATION_VERSION = "1.0.0"
"""The imitation release both stacks use (1.0.1 declares stable-baselines3~=2.2.1)."""


def stack() -> str:
    """A short name of the installed stack, for provenance and messages: ``"gymnasium 1.4.0"``."""
    return "gymnasium " + importlib.metadata.version("gymnasium")


# --------------------------------------------------------------------------- the MuJoCo renderer
@functools.cache
def _renderer_takes_size() -> bool:
    from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer  # lazy: loads OpenGL

    return "width" in inspect.signature(MujocoRenderer.__init__).parameters


def mujoco_renderer(
    model: Any,
    data: Any,
    camera_config: dict[str, Any] | None,
    *,
    width: int,
    height: int,
    camera_id: int | None = None,
    camera_name: str | None = None,
) -> Any:
    """Gymnasium's ``MujocoRenderer`` for ``model``/``data`` at ``width`` x ``height``, looking through
    ``camera_id``/``camera_name`` (-1: the free camera set by ``camera_config``).

    1.x takes the size and camera here; 0.29 takes the camera per frame (:func:`render_frame` passes it) and sizes
    its offscreen viewer from ``model.vis.global_.offwidth/offheight``, which the caller sets around the viewer's
    creation either way (the GL context's offscreen buffer is made at that size on both versions)."""
    from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer  # lazy: loads OpenGL

    if _renderer_takes_size():
        return MujocoRenderer(
            model, data, camera_config, width=width, height=height, camera_id=camera_id, camera_name=camera_name
        )
    renderer = MujocoRenderer(model, data, camera_config)
    renderer._seqreach_camera = {"camera_id": camera_id, "camera_name": camera_name}
    return renderer


def render_frame(renderer: Any, render_mode: str) -> Any:
    """One frame (or, for ``"human"``, a window update) from a renderer made by :func:`mujoco_renderer`."""
    if _renderer_takes_size():
        return renderer.render(render_mode)
    return renderer.render(render_mode, **renderer._seqreach_camera)


# --------------------------------------------------------------------------- imitation
def install_imitation_advice() -> str:
    """The install line for imitation on this stack."""
    if GYMNASIUM_1:
        return (
            f'pip install --no-deps "imitation=={IMITATION_VERSION}" (on {stack()}: imitation declares '
            "gymnasium~=0.29, and what SeqReach imports of it runs on 1.x)"
        )
    return 'pip install "seqreach-gym[imitation]"'


def require_imitation() -> None:
    """Raise :class:`~seqreach_gym.errors.MissingDependencyError` with this stack's install line if imitation is
    not installed."""
    try:
        importlib.metadata.version("imitation")
    except importlib.metadata.PackageNotFoundError:
        raise MissingDependencyError(
            "behavior cloning and the demonstrations need imitation, which is not installed: "
            + install_imitation_advice()
        ) from None


__all__ = [
    "GYMNASIUM_1",
    "GYMNASIUM_VERSION",
    "IMITATION_VERSION",
    "PLUGIN_HOOK",
    "install_imitation_advice",
    "mujoco_renderer",
    "render_frame",
    "require_imitation",
    "stack",
]
