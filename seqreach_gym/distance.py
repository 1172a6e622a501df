"""The one distance every reach test uses, bit-identical for a single point and a batch.

The env, its goal-env reward and the agent-side plan must agree exactly on
whether a target is reached, so the distance is written out element by element
(no BLAS dot products, whose rounding can differ between call shapes). The
scalar form does the same IEEE double operations in the same order with
Python floats, which is several times faster for one point on the hot path.
"""

from __future__ import annotations

import math

import numpy as np


def goal_distance(achieved_goal: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
    """Euclidean distance over the last axis (size 3)."""
    d = np.asarray(achieved_goal, dtype=np.float64) - np.asarray(desired_goal, dtype=np.float64)
    return np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2])


def point_distance(a: np.ndarray, b: np.ndarray) -> float:
    """:func:`goal_distance` of two 3-vectors, bit for bit, as a Python float."""
    ax, ay, az = a.tolist()
    bx, by, bz = b.tolist()
    dx, dy, dz = ax - bx, ay - by, az - bz
    return math.sqrt(dx * dx + dy * dy + dz * dz)
