"""The task's rules, written once: the subgoal pointer, its advance on reach, and the reward.

Every place that applies a rule calls these functions: the batched step
(:class:`~seqreach_gym.batch.SeqReachBatch`, which every SeqReach env steps
through, a ``gym.make`` env as a batch of one), the mobile families' per-env
step (:class:`~seqreach_gym.subgoal_env.SubgoalEnv`), the goal env's
``compute_reward`` (HER's relabelling) and the agent-side plan
(:mod:`wrappers.plan`). They take NumPy arrays of any shape or Python scalars
alike (a step's own row, the cheaper form for one), with the same IEEE double
operations in the same order either way, so one episode gives the same bits
whichever caller computed it.
"""

from __future__ import annotations

import numpy as np


def active_index(completed, depth: int):
    """The active subgoal after ``completed`` reached ones: the first not yet reached, staying on the last
    (``depth - 1``) once all are."""
    return np.minimum(completed, depth - 1) if isinstance(completed, np.ndarray) else min(completed, depth - 1)


def within(distance, threshold):
    """Whether a point at ``distance`` from a subgoal satisfies it: strictly inside its ``threshold`` radius."""
    return distance < threshold


def advance(completed, distance, threshold, depth: int):
    """One step of the pointer: ``(reached_now, completed)``, whether the active subgoal was reached this step
    (its ``distance`` :func:`within` ``threshold`` while subgoals remain) and the new count of reached subgoals."""
    reached_now = (completed < depth) & within(distance, threshold)
    return reached_now, completed + reached_now


def reward_terms(
    reward_type: str,
    subgoal_bonus: float,
    *,
    distance=None,
    distance_before=None,
    reached_now=None,
    reached=None,
) -> tuple:
    """A step's reward under ``reward_type`` and its named terms (what ``info`` carries).

    ``distance`` is the achieved point's distance to the subgoal active after the step, ``distance_before`` the
    distance to that subgoal of the point before the step; ``reached_now`` whether the step reached a subgoal,
    ``reached`` the subgoals reached after it. Each reward type reads
    only its own terms (see :class:`~seqreach_gym.subgoal_env.SubgoalEnv` for their meaning):

    * ``"dense"``: ``distance_before - distance`` plus ``subgoal_bonus`` if ``reached_now``;
    * ``"sparse"``: 0 if ``reached_now``, else -1 (Fetch's sparse reward, on the active subgoal);
    * ``"cumulative"``: ``-distance + subgoal_bonus * reached``.
    """
    if reward_type == "dense":
        progress = distance_before - distance
        subgoal = subgoal_bonus * reached_now  # a bool (or bool array) times a float: the bonus or 0.0
        return progress + subgoal, {"reward_progress": progress, "reward_subgoal": subgoal}
    if reward_type == "sparse":
        sparse = -1.0 + reached_now  # -1.0, or 0.0 (+0.0) on a step that reaches the active subgoal
        return sparse, {"reward_sparse": sparse}
    reward_distance = -distance
    reward_subgoal = subgoal_bonus * reached
    return reward_distance + reward_subgoal, {"reward_distance": reward_distance, "reward_subgoal": reward_subgoal}


__all__ = ["active_index", "advance", "reward_terms", "within"]
