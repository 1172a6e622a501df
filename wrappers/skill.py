"""The deliberative agent's interface: a plan picks the active subgoal for one depth-1 skill.

The wrappers keep a :class:`~wrappers.plan.ReachPlan` over the task's targets and
advance its pointer from the agent's own observation (end-effector position and
targets) with the task's public success threshold; they never read the env's
active index. The skill sees its own configuration and the plan's active
subgoal, coded three ways that differ only in precision:

* :class:`AgentPointerObservation` (V1, structured): target and offset as coordinates;
* :class:`TokenObservation` (V2): the offset as a 78-way direction-magnitude one-hot;
* :class:`LatentObservation` (V3): the offset as an 8-centroid softmax.

The observation's shape does not depend on K, so one skill serves every depth.
The pointer is ``info["agent_pointer"]``. With ``pointer="env"`` the same view
reads the active subgoal from the env instead (the env-side variant of the
paper's §3.3 check); the two agree whenever the plan's pointer is right.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from seqreach_gym._spec import SettableSpec
from seqreach_gym.errors import CodebookError, PlanMismatchError
from wrappers._dict_obs import DictObs
from wrappers.coding import (
    DEFAULT_MAGNITUDE_EDGES,
    N_LATENTS,
    N_TOKENS,
    LatentCodebook,
    default_latent_codebook,
    encode_token,
)
from wrappers.layout import ObservationLayout
from wrappers.plan import ReachPlan


class PlanObservation(SettableSpec, gym.Wrapper):
    """Base of the plan-driven skill observations; subclasses code the channel.

    Args:
        env: A bare SeqReach env.
        plan_depth: The depth the plan is built for; defaults to the env's K, and
            a mismatch raises :class:`PlanMismatchError`.
        pointer: ``"agent"`` (the plan's own pointer; the default) or ``"env"``
            (the env's active subgoal, for the env-side check).
    """

    POINTERS = ("agent", "env")
    observes_batches = True  # observe_batch gives many envs' views at once (wrappers.batch)

    def __init__(self, env: gym.Env, plan_depth: int | None = None, pointer: str = "agent"):
        if pointer not in self.POINTERS:
            raise PlanMismatchError(f"pointer must be one of {self.POINTERS}, got {pointer!r}")
        self.pointer = pointer
        super().__init__(env)
        dict_obs = DictObs.of(env)
        if plan_depth is not None and (isinstance(plan_depth, bool) or not isinstance(plan_depth, (int, np.integer))):
            raise PlanMismatchError(f"plan_depth must be an int (the env's K) or None, got {plan_depth!r}")
        if plan_depth is not None and plan_depth != dict_obs.depth:
            raise PlanMismatchError(
                f"the plan is built for K={plan_depth} but {env.spec.id if env.spec else env} has K={dict_obs.depth}"
            )
        self.plan_depth = dict_obs.depth
        self.success_threshold = float(env.unwrapped.success_threshold)  # public task parameter
        fields, bounds = self._channel_space(dict_obs)
        self._channel_size = sum(size for _, size in fields)
        self.layout = ObservationLayout.of([*dict_obs.proprioception_fields(), *fields])
        self.observation_space = dict_obs.box(*bounds)
        self.plan: ReachPlan | None = None
        # Set only by fault injection (wrappers.faults): how the skill's target is distorted, and a frozen pointer.
        self.target_transform = None
        self.frozen = False

    def _channel_space(self, dict_obs: DictObs) -> tuple[list[tuple[str, int]], list[tuple[np.ndarray, np.ndarray]]]:
        """The channel's fields and their (low, high) bounds."""
        raise NotImplementedError

    def encode_channel(self, target: np.ndarray, ee_pos: np.ndarray) -> np.ndarray:
        """The skill's view of the active subgoal."""
        raise NotImplementedError

    def encode_channels(self, targets: np.ndarray, ee_pos: np.ndarray) -> np.ndarray:
        """:meth:`encode_channel` of each row of ``(m, 3)`` targets and end-effector positions."""
        if not len(targets):
            return np.zeros((0, self._channel_size))
        return np.stack([self.encode_channel(t, e) for t, e in zip(targets, ee_pos, strict=True)])

    def observe_batch(self, observation: dict[str, np.ndarray], targets: np.ndarray) -> np.ndarray:
        """The skill's views of bare observations whose entries have a leading ``(m,)`` axis, each row
        seeing its own ``targets`` row (what :meth:`skill_target` gives one env)."""
        channel = self.encode_channels(targets, observation["achieved_goal"])
        return np.concatenate((observation["observation"], channel), axis=-1, dtype=np.float32)

    def skill_target(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The active target as the skill receives it: the plan's (or the env's), through any injected distortion."""
        target = self.plan.active_target if self.pointer == "agent" else observation["desired_goal"]
        return target if self.target_transform is None else self.target_transform(target)

    def _observe(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        target = self.skill_target(observation)
        channel = self.encode_channel(target, observation["achieved_goal"])
        return np.concatenate((observation["observation"], channel), dtype=np.float32)

    def start(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """A fresh plan over a reset's bare observation, and the skill's view of it."""
        self.plan = ReachPlan.from_targets(observation["targets"], self.success_threshold, depth=self.plan_depth)
        return self._observe(observation)

    def reset(self, **kwargs) -> tuple[np.ndarray, dict[str, Any]]:
        observation, info = self.env.reset(**kwargs)
        skill_observation = self.start(observation)
        info["agent_pointer"] = self.plan.active_index
        return skill_observation, info

    def advance_and_observe(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """Step the plan on a bare observation and return the skill's view of it."""
        if not self.frozen:
            self.plan.update(observation["achieved_goal"])
        return self._observe(observation)

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        skill_observation = self.advance_and_observe(observation)
        info["agent_pointer"] = self.plan.active_index
        return skill_observation, reward, terminated, truncated, info


class AgentPointerObservation(PlanObservation):
    """Structured coding V1: the plan's active target and its offset, as coordinates.

    Layout (float32, length ``2n + 9`` for every K; also ``self.layout``):
    ``qpos`` (n), ``qvel`` (n), ``ee_pos`` (3), ``active_target`` (3),
    ``active_error`` (3, active target minus end effector).
    """

    def _channel_space(self, dict_obs):
        goal, span = dict_obs.space["desired_goal"], dict_obs.offset_span
        return [("active_target", 3), ("active_error", 3)], [(goal.low, goal.high), (-span, span)]

    def encode_channel(self, target, ee_pos):
        return np.concatenate((target, target - ee_pos), axis=-1)

    def encode_channels(self, targets, ee_pos):
        return self.encode_channel(targets, ee_pos)  # elementwise: one call codes every row


class TokenObservation(PlanObservation):
    """Token coding V2: the offset as a 78-way one-hot (26 directions x 3 magnitudes).

    Layout (float32, length ``2n + 3 + 78``; also ``self.layout``):
    ``qpos`` (n), ``qvel`` (n), ``ee_pos`` (3), ``token`` (78; index
    ``direction * 3 + magnitude``, see :mod:`wrappers.coding`).

    Args:
        magnitude_edges: Two increasing offset lengths (m) bounding the 3 magnitude bins.
    """

    def __init__(
        self,
        env: gym.Env,
        plan_depth: int | None = None,
        pointer: str = "agent",
        magnitude_edges=DEFAULT_MAGNITUDE_EDGES,
    ):
        try:
            edges = tuple(float(e) for e in magnitude_edges)
        except (TypeError, ValueError):  # not a sequence of numbers ("abc", None)
            raise CodebookError(
                f"magnitude_edges must be two increasing positive lengths, got {magnitude_edges!r}"
            ) from None
        if isinstance(magnitude_edges, str) or len(edges) != 2 or not 0 < edges[0] < edges[1]:
            raise CodebookError(f"magnitude_edges must be two increasing positive lengths, got {magnitude_edges!r}")
        self.magnitude_edges = edges
        super().__init__(env, plan_depth, pointer)

    def _channel_space(self, dict_obs):
        return [("token", N_TOKENS)], [(np.zeros(N_TOKENS), np.ones(N_TOKENS))]

    def encode_channel(self, target, ee_pos):
        return encode_token(target - ee_pos, self.magnitude_edges)


class LatentObservation(PlanObservation):
    """Latent coding V3: the offset as a softmax over 8 centroids.

    Layout (float32, length ``2n + 3 + 8``; also ``self.layout``):
    ``qpos`` (n), ``qvel`` (n), ``ee_pos`` (3), ``latent`` (8, a probability vector).

    Args:
        centroids: (8, 3) offset centroids (m); default: the shipped codebook.
        temperature: Softmax temperature (m^2); default: the shipped codebook's.
    """

    def __init__(
        self,
        env: gym.Env,
        plan_depth: int | None = None,
        pointer: str = "agent",
        centroids: np.ndarray | None = None,
        temperature: float | None = None,
    ):
        default = default_latent_codebook()
        self.codebook = LatentCodebook(
            default.centroids if centroids is None else np.asarray(centroids, dtype=np.float64),
            default.temperature if temperature is None else float(temperature),
        )
        super().__init__(env, plan_depth, pointer)

    def _channel_space(self, dict_obs):
        return [("latent", N_LATENTS)], [(np.zeros(N_LATENTS), np.ones(N_LATENTS))]

    def encode_channel(self, target, ee_pos):
        return self.codebook.encode(target - ee_pos)
