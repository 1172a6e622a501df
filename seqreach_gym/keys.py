"""Task keys: which task family, body, depth and agent view, as one validated value.

A :class:`TaskKey` travels between the layers (envs, agents, benchmark cells);
the env-id string (``SeqReach-<arm>-K<n>[-<view>]-v0``, ``Goto-<base>-K<n>[-<view>]-v0``,
``WalkReach-<body>[-<view>]-v0``) is formatted in one place,
:meth:`TaskKey.env_id`, and parsed in one, :meth:`TaskKey.parse`. Any depth K in
``1..MAX_DEPTH`` works through keys, not only the registered 1..4.

The families are one table, :data:`TASKS`: which bodies each runs on (an arm
of the arm table, a base of the base table), which views it has, whether its
depth is fixed, and its time budget per subgoal.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass

import numpy as np

from seqreach_gym.arms import ARMS
from seqreach_gym.bases import BASES
from seqreach_gym.errors import (
    InvalidDepthError,
    RegisteredDepthError,
    UnknownArmError,
    UnknownEnvIdError,
    UnknownWrapperError,
)

TASK = "SeqReach"
REGISTERED_DEPTHS: tuple[int, ...] = (1, 2, 3, 4)
# Targets are drawn at reset, up to 2,000 forward-kinematics samples each, and an episode
# runs 90 K control steps, so a depth bounds both; deeper tasks are refused rather than left
# to hang in reset.
MAX_DEPTH = 64
# How targets are sampled (the env's ``target_sampling``; see seqreach_gym.workspace).
TARGET_SAMPLINGS: tuple[str, ...] = ("near_home", "workspace")
# The agent views, in the order of the wrapper table (``wrappers.table``), which a
# test holds equal to this list. Registration needs only the names, so that
# ``import gymnasium`` imports nothing of ours above the task package.
ARM_VIEWS: tuple[str, ...] = ("Hint", "NoHint", "AgentPointer", "Token", "Latent", "HintNoTargets", "NoHintOffsets")
BASE_VIEWS: tuple[str, ...] = ("BaseFrame",)
COMPOSITE_VIEWS: tuple[str, ...] = ("Composed", "Monolith")
VIEW_NAMES: tuple[str, ...] = (*ARM_VIEWS, *BASE_VIEWS, *COMPOSITE_VIEWS)


STEPS_PER_SUBGOAL = 90  # SeqReach's time budget per subgoal: a depth-K episode has 90 K control steps


@dataclass(frozen=True)
class TaskFamily:
    """One task family.

    Attributes:
        name: The id prefix (``SeqReach``).
        bodies: The bodies it runs on (names of the arm or base table).
        views: The agent views it has.
        fixed_depth: Its depth when it has only one (the composite task's two phases), else None.
        steps_per_subgoal: Control steps each subgoal adds to the time budget.
    """

    name: str
    bodies: tuple[str, ...]
    views: tuple[str, ...]
    fixed_depth: int | None = None
    steps_per_subgoal: tuple[int, ...] = (STEPS_PER_SUBGOAL,)

    def max_episode_steps(self, depth: int) -> int:
        per = self.steps_per_subgoal
        return sum(per) if self.fixed_depth else per[0] * depth


TASKS: dict[str, TaskFamily] = {
    family.name: family
    for family in (
        TaskFamily(TASK, tuple(ARMS), ARM_VIEWS),
        TaskFamily("Goto", tuple(BASES), (*ARM_VIEWS, *BASE_VIEWS), steps_per_subgoal=(150,)),
        TaskFamily(
            "WalkReach",
            tuple(b for b, spec in BASES.items() if spec.arm is not None),
            COMPOSITE_VIEWS,
            fixed_depth=2,
            steps_per_subgoal=(150, 90),
        ),
    )
}

_ID_PATTERN = re.compile(
    r"^(?P<task>[A-Za-z]+)-(?P<arm>[A-Za-z0-9_]+)(?:-K(?P<depth>\d+))?(?:-(?P<view>[A-Za-z0-9]+))?-v0$"
)


def validate_depth(depth: object) -> int:
    """``depth`` as an int, or :class:`InvalidDepthError` unless it is an int in ``1..MAX_DEPTH``."""
    if isinstance(depth, bool) or not isinstance(depth, (int, np.integer)) or not 1 <= depth <= MAX_DEPTH:
        raise InvalidDepthError(depth, MAX_DEPTH)
    return int(depth)


@dataclass(frozen=True, order=True)
class TaskKey:
    """One task: a body (an arm, or a base for ``Goto``/``WalkReach``), a depth K, an agent view
    (None: the bare task) and the task family (``SeqReach`` by default).

    Example:
        >>> key = TaskKey("panda", 3, "NoHint")
        >>> key.env_id()
        'SeqReach-panda-K3-NoHint-v0'
        >>> TaskKey.parse("SeqReach-panda-K6-v0").with_view("Hint")
        TaskKey(arm='panda', depth=6, view='Hint', task='SeqReach')
        >>> TaskKey.parse("Goto-go2-K2-BaseFrame-v0").task
        'Goto'
    """

    arm: str
    depth: int
    view: str | None = None
    task: str = TASK

    def __post_init__(self) -> None:
        family = TASKS.get(self.task)
        if family is None:
            raise UnknownEnvIdError(f"unknown task family {self.task!r}; known: {', '.join(TASKS)}")
        if self.arm not in family.bodies:
            raise UnknownArmError(self.arm, family.bodies)
        object.__setattr__(self, "depth", validate_depth(self.depth))
        if family.fixed_depth is not None and self.depth != family.fixed_depth:
            raise InvalidDepthError(self.depth, family.fixed_depth)
        if self.view is not None and self.view not in family.views:
            raise UnknownWrapperError(self.view, family.views)

    @property
    def family(self) -> TaskFamily:
        return TASKS[self.task]

    def env_id(self) -> str:
        """The Gymnasium id, e.g. ``SeqReach-panda-K3-NoHint-v0`` (``...-K3-v0`` for the bare task)."""
        view = "" if self.view is None else f"-{self.view}"
        depth = "" if self.family.fixed_depth else f"-K{self.depth}"
        return f"{self.task}-{self.arm}{depth}{view}-v0"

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
        family = TASKS.get(match["task"]) if match else None
        depth = None
        if family is not None:
            depth = family.fixed_depth if family.fixed_depth and match["depth"] is None else match["depth"]
        if match is None or family is None or depth is None:
            raise UnknownEnvIdError(
                f"{env_id!r} is not a SeqReach env id; the form is SeqReach-<arm>-K<depth>[-<view>]-v0 "
                f"(e.g. 'SeqReach-panda-K3-NoHint-v0'), with arm one of {', '.join(ARMS)}, "
                f"depth 1..{MAX_DEPTH} and view one of {', '.join(ARM_VIEWS)} or none; also "
                f"Goto-<base>-K<depth>[-<view>]-v0 and WalkReach-<body>[-<view>]-v0"
            )
        return cls(match["arm"], int(depth), match["view"], match["task"])

    @classmethod
    def resolve(cls, key: TaskKey | str, kwargs: dict) -> tuple[TaskKey, dict]:
        """``(key, kwargs)`` as ``gym.make(key, **kwargs)`` reads them: a depth-free id (``SeqReach-panda-v0``)
        takes its depth from ``depth=``; a depth-specific key with another ``depth=`` is a
        :class:`RegisteredDepthError` (the same one is dropped). ``kwargs`` is not changed."""
        kwargs = dict(kwargs)
        depth = kwargs.pop("depth", None)
        if isinstance(key, str) and (match := _ID_PATTERN.match(key)) and match["depth"] is None:
            family = TASKS.get(match["task"])
            if family is not None and family.fixed_depth is None:
                if depth is None:
                    raise InvalidDepthError(depth, MAX_DEPTH)
                return cls(match["arm"], depth, match["view"], match["task"]), kwargs
        key = cls.coerce(key)
        if depth is not None and (isinstance(depth, bool) or depth != key.depth):
            view = "" if key.view is None else f"-{key.view}"
            raise RegisteredDepthError(
                f"{key} is the depth-{key.depth} task, got depth={depth!r}; for another depth use its "
                f"depth-free id {key.task}-{key.arm}{view}-v0 with depth=, or TaskKey({key.arm!r}, {depth!r}, "
                f"{key.view!r})"
            )
        return key, kwargs

    @classmethod
    def coerce(cls, key: TaskKey | str) -> TaskKey:
        """``key`` itself, or the key of an env-id string (the public API takes either)."""
        return key if isinstance(key, TaskKey) else cls.parse(key)


def env_id(arm: str, depth: int, view: str | None = None) -> str:
    """Shorthand for ``TaskKey(arm, depth, view).env_id()``."""
    return TaskKey(arm, depth, view).env_id()
