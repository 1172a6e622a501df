"""A ``spec`` that Gymnasium's ``make_vec`` can assign on the view an entry point returns."""

from __future__ import annotations

import gymnasium as gym


class SettableSpec:
    """Mixin for the view wrappers our entry points return.

    ``gym.make_vec`` (sync and async) sets ``env.spec = spec`` on what the entry point
    returns; Gymnasium 0.29's ``Wrapper.spec`` is a read-only property, so a view
    would fail there. This keeps the property's reading and lets the assignment set
    the cached spec, as it does on a bare env.
    """

    @property
    def spec(self):
        return gym.Wrapper.spec.fget(self)

    @spec.setter
    def spec(self, value) -> None:
        self._cached_spec = value
