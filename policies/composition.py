"""The composed agent of the walk-then-reach task: a plan sequencing two independently trained skills (paper §4.7)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from policies.agents import BatchPredictor, BCAgent
from policies.config import TrainStats
from seqreach_gym.errors import AgentEnvMismatchError
from seqreach_gym.keys import TaskKey

BASE_FEATURES = 6  # the BaseFrame view's length


@dataclass
class ComposedAgent(BatchPredictor):
    """``goto`` with a locomotion skill, then ``reach`` with a manipulation skill; no composite demonstrations.

    It acts in the ``Composed`` view of ``WalkReach``, whose last entry is the
    plan's own phase: phase 0 hands the ``BaseFrame`` features to the locomotion
    skill (trained on quadruped ``Goto`` demonstrations) and keeps the arm
    still; phase 1 hands the ``AgentPointer`` features to the manipulation skill
    (trained on the arm task's reach demonstrations) and keeps the base still.
    """

    locomotion: BCAgent
    manipulation: BCAgent
    key: TaskKey
    kind: ClassVar[str] = "composed"

    def __post_init__(self) -> None:
        if self.key.task != "WalkReach" or self.key.view != "Composed":
            raise AgentEnvMismatchError(f"a composed agent acts in a WalkReach Composed view, not {self.key}")
        if self.locomotion.key.view != "BaseFrame" or self.manipulation.key.view != "AgentPointer":
            raise AgentEnvMismatchError(
                "the locomotion skill reads BaseFrame and the manipulation skill AgentPointer, got "
                f"{self.locomotion.key.view} and {self.manipulation.key.view}"
            )

    @property
    def train_stats(self) -> TrainStats | None:
        return None  # its skills were trained on other tasks' demonstrations, none of this one's

    def check_serves(self, key: TaskKey | str) -> None:
        if TaskKey.coerce(key) != self.key:
            raise AgentEnvMismatchError(f"this composed agent acts in {self.key}, not {key}")

    def predict_batch(self, obs, state, episode_start, deterministic):
        n_arm = self.manipulation.policy.action_space.shape[0]
        actions = np.zeros((len(obs), 3 + n_arm), dtype=np.float32)
        phase = obs[:, -1] >= 0.5
        if (~phase).any():
            actions[~phase, :3], _ = self.locomotion.predict(obs[~phase, :BASE_FEATURES], deterministic=deterministic)
        if phase.any():
            actions[phase, 3:], _ = self.manipulation.predict(obs[phase, BASE_FEATURES:-1], deterministic=deterministic)
        return actions, state
