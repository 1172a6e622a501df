"""The symbolic plan: an ordered list of reach subgoals with a pointer.

The plan knows nothing about bodies or environments: it is stepped with an
end-effector position and advances its pointer when the active subgoal is
satisfied, using the task's public success threshold. That is what lets one
plan serve every arm, and what a deliberative agent's skill is sequenced by.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from seqreach_gym import rules
from seqreach_gym.distance import goal_distance, point_distance
from seqreach_gym.errors import PlanMismatchError


@dataclass(frozen=True)
class ReachSubgoal:
    """Bring the end effector within ``threshold`` (m) of ``target`` (world frame, shape (3,))."""

    target: np.ndarray
    threshold: float

    def is_satisfied(self, ee_pos: np.ndarray) -> bool:
        return bool(rules.within(point_distance(np.asarray(ee_pos, dtype=np.float64), self.target), self.threshold))


@dataclass
class ReachPlan:
    """Reach ``subgoals`` in order.

    Attributes:
        subgoals: The ordered subgoals.
        completed: How many subgoals are done; the pointer.
    """

    subgoals: tuple[ReachSubgoal, ...]
    completed: int = field(default=0)

    @classmethod
    def from_targets(cls, targets: np.ndarray, threshold, *, depth: int | None = None) -> ReachPlan:
        """A plan over ``targets`` (shape (K, 3) or flat (3K,)); checks K against ``depth``.

        ``threshold`` is one radius (m) for every subgoal, or one per subgoal.
        """
        targets = np.asarray(targets, dtype=np.float64)
        if targets.ndim == 1 and targets.size % 3 == 0:
            targets = targets.reshape(-1, 3)
        if targets.ndim != 2 or targets.shape[1] != 3 or len(targets) == 0:
            raise PlanMismatchError(f"targets must have shape (K, 3) or (3K,) with K >= 1, got {targets.shape}")
        if depth is not None and len(targets) != depth:
            raise PlanMismatchError(f"the plan is built for K={depth} but the task has {len(targets)} targets")
        thresholds = np.broadcast_to(np.asarray(threshold, dtype=np.float64), (len(targets),))
        return cls(tuple(ReachSubgoal(t.copy(), float(r)) for t, r in zip(targets, thresholds, strict=True)))

    @property
    def depth(self) -> int:
        return len(self.subgoals)

    @property
    def done(self) -> bool:
        return self.completed >= self.depth

    @property
    def active_index(self) -> int:
        """The active subgoal; stays on the last one once the plan is done, as the env does."""
        return int(rules.active_index(self.completed, self.depth))

    @property
    def active_target(self) -> np.ndarray:
        return self.subgoals[self.active_index].target

    def update(self, ee_pos: np.ndarray) -> bool:
        """Advance past the active subgoal if ``ee_pos`` satisfies it (the env's rule, :func:`rules.advance
        <seqreach_gym.rules.advance>`); returns whether it did."""
        if self.done:
            return False
        subgoal = self.subgoals[self.completed]
        distance = point_distance(np.asarray(ee_pos, dtype=np.float64), subgoal.target)
        advanced, completed = rules.advance(self.completed, distance, subgoal.threshold, self.depth)
        self.completed = int(completed)
        return bool(advanced)


class PlanBatch:
    """:class:`ReachPlan` for ``n`` episodes at once, as arrays: the same pointer, advanced by the same test.

    Attributes:
        targets: ``(n, K, 3)`` each row's subgoals (m).
        completed: ``(n,)`` each row's pointer, as :attr:`ReachPlan.completed`.
    """

    def __init__(self, n: int, depth: int, threshold: float):
        self.depth, self.threshold = int(depth), float(threshold)
        self.targets = np.zeros((n, self.depth, 3))
        self.completed = np.zeros(n, np.int64)

    def start(self, rows: np.ndarray, targets: np.ndarray) -> None:
        """Fresh plans for ``rows`` over their flat ``(m, 3K)`` targets."""
        targets = np.asarray(targets, dtype=np.float64)
        if targets.shape != (len(rows), 3 * self.depth):
            raise PlanMismatchError(
                f"the plans are built for K={self.depth}: targets must have shape "
                f"{(len(rows), 3 * self.depth)}, got {targets.shape}"
            )
        self.targets[rows] = targets.reshape(len(rows), self.depth, 3)
        self.completed[rows] = 0

    def active_index(self, rows: np.ndarray) -> np.ndarray:
        return rules.active_index(self.completed[rows], self.depth)

    def active_target(self, rows: np.ndarray) -> np.ndarray:
        return self.targets[rows, self.active_index(rows)]

    def update(self, rows: np.ndarray, ee_pos: np.ndarray) -> np.ndarray:
        """:meth:`ReachPlan.update` of each row with its ``ee_pos`` (``(m, 3)``); which rows advanced."""
        completed = self.completed[rows]
        distance = goal_distance(ee_pos, self.targets[rows, rules.active_index(completed, self.depth)])
        advanced, self.completed[rows] = rules.advance(completed, distance, self.threshold, self.depth)
        return advanced
