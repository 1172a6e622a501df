"""Named slices of a flat observation, so no policy or test hard-codes offsets."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ObservationLayout:
    """An ordered list of named fields of a flat vector.

    Attributes:
        fields: ``(name, size)`` pairs in vector order.
    """

    fields: tuple[tuple[str, int], ...]

    @classmethod
    def of(cls, fields: Sequence[tuple[str, int]]) -> ObservationLayout:
        return cls(tuple((str(name), int(size)) for name, size in fields))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.fields)

    @property
    def size(self) -> int:
        return sum(size for _, size in self.fields)

    @property
    def slices(self) -> dict[str, slice]:
        out, start = {}, 0
        for name, size in self.fields:
            out[name] = slice(start, start + size)
            start += size
        return out

    def __getitem__(self, name: str) -> slice:
        try:
            return self.slices[name]
        except KeyError:
            raise KeyError(f"no field {name!r}; fields: {', '.join(self.names)}") from None

    def split(self, vector: np.ndarray) -> dict[str, np.ndarray]:
        """The fields of ``vector`` (last axis) by name."""
        return {name: vector[..., s] for name, s in self.slices.items()}


def get_layout(env) -> ObservationLayout:
    """The layout of a made env's agent view, the sanctioned way through Gymnasium's wrapper stack.

    ``env.layout`` on a ``gym.make`` env works but warns (Gymnasium 0.29
    deprecates reaching wrapper attributes through other wrappers); this is
    ``env.get_wrapper_attr("layout")``.

    Example:
        >>> env = gym.make("SeqReach-panda-K3-Hint-v0")
        >>> get_layout(env)["active_error"]
        slice(32, 35, None)
    """
    return env.get_wrapper_attr("layout")
