"""Task keys: which arm, depth and agent view, as one validated value.

A :class:`TaskKey` travels between the layers (envs, agents, benchmark cells);
the env-id string ``SeqReach-<arm>-K<n>[-<view>]-v0`` is formatted in one
place, :meth:`TaskKey.env_id`, and parsed in one, :meth:`TaskKey.parse`. Any
depth K in ``1..MAX_DEPTH`` works through keys, not only the registered 1..4.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass

import numpy as np

from seqreach_gym.arms import ARMS, get_arm
from seqreach_gym.errors import InvalidDepthError, UnknownEnvIdError, UnknownWrapperError

TASK = "SeqReach"
REGISTERED_DEPTHS: tuple[int, ...] = (1, 2, 3, 4)
# Targets are drawn at reset, up to 2,000 forward-kinematics samples each, and an
# episode runs 90 K control steps: K = 64 resets in well under a second and runs
# 5,760 steps. Deeper tasks are refused rather than left to hang in reset.
MAX_DEPTH = 64
# The agent views, in the order of the wrapper table (``wrappers.table``), which a
# test holds equal to this list. Registration needs only the names, so that
# ``import gymnasium`` imports nothing of ours above the task package.
VIEW_NAMES: tuple[str, ...] = ("Hint", "NoHint", "AgentPointer", "Token", "Latent")

_ID_PATTERN = re.compile(rf"^{TASK}-(?P<arm>[A-Za-z0-9_]+)-K(?P<depth>\d+)(?:-(?P<view>[A-Za-z0-9]+))?-v0$")


def validate_depth(depth: object) -> int:
    """``depth`` as an int, or :class:`InvalidDepthError` unless it is an int in ``1..MAX_DEPTH``."""
    if isinstance(depth, bool) or not isinstance(depth, (int, np.integer)) or not 1 <= depth <= MAX_DEPTH:
        raise InvalidDepthError(depth, MAX_DEPTH)
    return int(depth)


@dataclass(frozen=True, order=True)
class TaskKey:
    """One task: an arm of the arm table, a depth K, and an agent view (None: the bare task).

    Example:
        >>> key = TaskKey("panda", 3, "NoHint")
        >>> key.env_id()
        'SeqReach-panda-K3-NoHint-v0'
        >>> TaskKey.parse("SeqReach-panda-K6-v0").with_view("Hint")
        TaskKey(arm='panda', depth=6, view='Hint')
    """

    arm: str
    depth: int
    view: str | None = None

    def __post_init__(self) -> None:
        get_arm(self.arm)
        object.__setattr__(self, "depth", validate_depth(self.depth))
        if self.view is not None and self.view not in VIEW_NAMES:
            raise UnknownWrapperError(self.view, VIEW_NAMES)

    def env_id(self) -> str:
        """The Gymnasium id, e.g. ``SeqReach-panda-K3-NoHint-v0`` (``...-K3-v0`` for the bare task)."""
        view = "" if self.view is None else f"-{self.view}"
        return f"{TASK}-{self.arm}-K{self.depth}{view}-v0"

    def __str__(self) -> str:
        return self.env_id()

    @property
    def bare(self) -> TaskKey:
        """The same task without an agent view."""
        return dataclasses.replace(self, view=None)

    def with_depth(self, depth: int) -> TaskKey:
        return dataclasses.replace(self, depth=depth)

    def with_view(self, view: str | None) -> TaskKey:
        return dataclasses.replace(self, view=view)

    def with_arm(self, arm: str) -> TaskKey:
        return dataclasses.replace(self, arm=arm)

    @classmethod
    def parse(cls, env_id: str) -> TaskKey:
        """The key of ``env_id``; :class:`UnknownEnvIdError` (or an arm, view or depth error) names what is wrong."""
        match = _ID_PATTERN.match(env_id) if isinstance(env_id, str) else None
        if match is None:
            raise UnknownEnvIdError(
                f"{env_id!r} is not a SeqReach env id; the form is SeqReach-<arm>-K<depth>[-<view>]-v0 "
                f"(e.g. 'SeqReach-panda-K3-NoHint-v0'), with arm one of {', '.join(ARMS)}, "
                f"depth 1..{MAX_DEPTH} and view one of {', '.join(VIEW_NAMES)} or none"
            )
        return cls(match["arm"], int(match["depth"]), match["view"])

    @classmethod
    def coerce(cls, key: TaskKey | str) -> TaskKey:
        """``key`` itself, or the key of an env-id string (the public API takes either)."""
        return key if isinstance(key, TaskKey) else cls.parse(key)


def env_id(arm: str, depth: int, view: str | None = None) -> str:
    """Shorthand for ``TaskKey(arm, depth, view).env_id()``."""
    return TaskKey(arm, depth, view).env_id()
