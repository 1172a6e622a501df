"""A ``spec`` that Gymnasium's ``make_vec`` can assign on what an entry point returns."""

from __future__ import annotations

import gymnasium as gym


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
