"""Sampling reach targets inside an arm's own reachable workspace.

A target is the end-effector position of a collision-free configuration, so
every target is reachable by construction. Two regimes say where those
configurations come from:

* ``"near_home"`` (the default): a joint box of half-width ``workspace_spread``
  (0.6 rad) around home; the DLS expert solves every such task.
* ``"workspace"``: the arm's full joint range (continuous joints over one turn),
  so targets spread over the whole reachable workspace, far from home and near
  singular or joint-limited poses: the paper's regime, where expert quality
  varies widely by arm.
"""

from __future__ import annotations

import mujoco
import numpy as np

from seqreach_gym.errors import InvalidArgumentError, WorkspaceSamplingError
from seqreach_gym.keys import TARGET_SAMPLINGS
from seqreach_gym.models import ArmModel


class TargetSampler:
    """Draws ordered target sequences for one arm.

    Args:
        arm_model: The arm's compiled task model.
        min_separation: Least distance (m) between consecutive targets, and
            between the start pose and the first target.
        min_height: Least target height (m) above the floor.
        max_tries: Configurations drawn per target before giving up.
        mode: One of :data:`TARGET_SAMPLINGS`.
    """

    def __init__(
        self,
        arm_model: ArmModel,
        *,
        min_separation: float = 0.1,
        min_height: float = 0.05,
        max_tries: int = 2000,
        mode: str = "near_home",
    ):
        if mode not in TARGET_SAMPLINGS:
            raise InvalidArgumentError(f"target_sampling must be one of {TARGET_SAMPLINGS}, got {mode!r}")
        self.arm_model = arm_model
        self.mode = mode
        self.min_separation = float(min_separation)
        self.min_height = float(min_height)
        self.max_tries = int(max_tries)
        self._data = mujoco.MjData(arm_model.model)
        home = arm_model.home_qpos[arm_model.qpos_adr]
        low = np.where(np.isfinite(arm_model.joint_low), arm_model.joint_low, home - np.pi)
        high = np.where(np.isfinite(arm_model.joint_high), arm_model.joint_high, home + np.pi)
        if mode == "near_home":
            spread = arm_model.spec.workspace_spread
            low, high = np.maximum(low, home - spread), np.minimum(high, home + spread)
        self._low, self._high = low, high

    def sample_configuration(self, rng: np.random.Generator) -> np.ndarray | None:
        """A collision-free configuration of the driven joints whose end effector clears the floor, or None."""
        model, data, am = self.arm_model.model, self._data, self.arm_model
        data.qpos[:] = am.home_qpos
        q = rng.uniform(self._low, self._high)
        data.qpos[am.qpos_adr] = q
        mujoco.mj_fwdPosition(model, data)
        if data.ncon > 0 or data.site_xpos[am.ee_site_id][2] < self.min_height:
            return None
        return q

    def _sample_reachable(self, rng: np.random.Generator) -> np.ndarray | None:
        if self.sample_configuration(rng) is None:
            return None
        return self._data.site_xpos[self.arm_model.ee_site_id].copy()

    def sample(self, rng: np.random.Generator, depth: int, start: np.ndarray) -> np.ndarray:
        """``depth`` targets, shape ``(depth, 3)``, each clearly apart from the one before."""
        targets = np.empty((depth, 3))
        previous = np.asarray(start, dtype=np.float64)
        for k in range(depth):
            for _ in range(self.max_tries):
                point = self._sample_reachable(rng)
                if point is not None and np.linalg.norm(point - previous) >= self.min_separation:
                    break
            else:
                raise WorkspaceSamplingError(
                    f"arm {self.arm_model.spec.name!r}: no reachable target {self.min_separation} m "
                    f"from the previous one in {self.max_tries} tries; lower min_separation"
                )
            targets[k] = previous = point
        return targets
