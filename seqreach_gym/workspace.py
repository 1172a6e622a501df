"""Sampling reach targets inside an arm's own reachable workspace.

A target is the end-effector position of a collision-free configuration drawn
from a joint box around home, so every target is reachable by construction.
"""

from __future__ import annotations

import mujoco
import numpy as np

from seqreach_gym.errors import WorkspaceSamplingError
from seqreach_gym.models import ArmModel


class TargetSampler:
    """Draws ordered target sequences for one arm.

    Args:
        arm_model: The arm's compiled task model.
        min_separation: Least distance (m) between consecutive targets, and
            between the start pose and the first target.
        min_height: Least target height (m) above the floor.
        max_tries: Configurations drawn per target before giving up.
    """

    def __init__(
        self,
        arm_model: ArmModel,
        *,
        min_separation: float = 0.1,
        min_height: float = 0.05,
        max_tries: int = 2000,
    ):
        self.arm_model = arm_model
        self.min_separation = float(min_separation)
        self.min_height = float(min_height)
        self.max_tries = int(max_tries)
        self._data = mujoco.MjData(arm_model.model)
        home = arm_model.home_qpos[arm_model.qpos_adr]
        spread = arm_model.spec.workspace_spread
        self._low = np.maximum(arm_model.joint_low, home - spread)
        self._high = np.minimum(arm_model.joint_high, home + spread)

    def _sample_reachable(self, rng: np.random.Generator) -> np.ndarray | None:
        model, data, am = self.arm_model.model, self._data, self.arm_model
        data.qpos[:] = am.home_qpos
        data.qpos[am.qpos_adr] = rng.uniform(self._low, self._high)
        mujoco.mj_fwdPosition(model, data)
        if data.ncon > 0:
            return None
        point = data.site_xpos[am.ee_site_id].copy()
        return point if point[2] >= self.min_height else None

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
