"""A ``spec`` that Gymnasium's ``make_vec`` can assign on what an entry point returns."""

from __future__ import annotations

import sys
import weakref

import gymnasium as gym

from seqreach_gym.errors import InvalidArgumentError


class SettableSpec:
    """Mixin for the wrappers our entry points return (the views, :class:`DepthTimeLimit`).

    ``gym.make_vec`` (sync and async) sets ``env.spec = spec`` on what the entry point
    returns; Gymnasium 0.29's ``Wrapper.spec`` is a read-only property, so a wrapper
    would fail there. This keeps the wrapper's own reading of the property and lets the
    assignment set the cached spec, as it does on a bare env.
    """

    @property
    def spec(self):
        return super().spec

    @spec.setter
    def spec(self, value) -> None:
        self._cached_spec = value


class DepthTimeLimit(SettableSpec, gym.wrappers.TimeLimit):
    """The ``TimeLimit`` of a depth-free id (``SeqReach-panda-v0``, ``depth=K``), which its entry point adds.

    A depth-free id's budget depends on the ``depth`` keyword, which its registered
    spec cannot know, so the entry point wraps the task in the limit of that depth
    (90 K steps for SeqReach) and ``env.spec.max_episode_steps`` reports it. It sits
    inside what ``gym.make`` adds: ``max_episode_steps=`` there can shorten an episode
    but not lengthen it. For another budget use a depth-specific id, whose limit is
    Gymnasium's own: ``seqreach_gym.make(TaskKey(arm, K, view), max_episode_steps=N)``.
    """


_CHECKED: weakref.WeakSet = weakref.WeakSet()


def check_caller_time_limit(depth: int = 8) -> None:
    """Refuse a ``TimeLimit`` wrapping this env whose ``max_episode_steps`` is not an int >= 1.

    ``gym.make(id, max_episode_steps=N)`` wraps the env in ``TimeLimit(env, N)``
    after making it, and Gymnasium 0.29's ``TimeLimit`` takes anything (0 or -3: every
    episode one step long; ``"7"``: a TypeError at the first step), while 1.x asserts a
    positive int. The env never sees the wrapper, only its call: so the reset looks up
    its callers (a few frames: TimeLimit, OrderEnforcing, the env checker) for one and
    checks it once.
    """
    frame = sys._getframe(2)
    for _ in range(depth):
        if frame is None:
            return
        owner = frame.f_locals.get("self")
        if isinstance(owner, gym.wrappers.TimeLimit):
            if owner not in _CHECKED:
                steps = owner._max_episode_steps
                if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
                    raise InvalidArgumentError(
                        f"max_episode_steps must be an int >= 1 (control steps before truncation), got {steps!r}"
                    )
                _CHECKED.add(owner)
            return
        frame = frame.f_back
