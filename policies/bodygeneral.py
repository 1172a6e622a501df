"""Body-general reach skills: one object that serves the plan-driven view of any arm (paper §4.6).

A per-morphology policy is tied to its arm's observation size; these skills are
not. Each reads what a deployed controller has: the arm's kinematic model (from
the arm table), its own state (joint positions in the observation) and the
plan's active target (the view's ``active_error``). They never touch the env.

* :class:`AnalyticReachSkill`: damped-least-squares IK on the model's Jacobian,
  with a null-space pull to home (the expert's control law, fed from the
  observation instead of the simulator's state).
* :class:`GraphReachSkill`: a message-passing network over the kinematic chain,
  trained by BC on the source arms' reach segments. Nodes are driven joints;
  each node's features are read off the model at the current configuration:
  joint axis and anchor in the world, the vectors to the end effector and the
  target, the joint's Jacobian column and its projection on the error, the
  joint's offset from home and its distance to its limits; the error enters
  every node. The output is one normalized action per joint, so one set of
  weights acts on any joint count.

:class:`BodyGeneralAgent` binds a skill to a key (SB3's ``predict``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import mujoco
import numpy as np
import torch as th
from torch import nn

from policies._imitation import Trajectory
from policies.agents import BatchPredictor
from policies.config import AgentConfig, TrainStats
from policies.demos import split_at_pointer_advances
from policies.expert import goto_command
from policies.progress import bar
from seqreach_gym.errors import AgentEnvMismatchError
from seqreach_gym.keys import TaskKey
from seqreach_gym.models import ArmModel, load_arm_model

MAX_JOINT_DELTA = 0.05  # rad: the task's public action scale (a normalized action of 1 moves a joint this far)
N_NODE_FEATURES = 23


class ArmKinematics:
    """Forward kinematics and the end-effector Jacobian of one arm, from its model alone."""

    def __init__(self, arm: str):
        self.arm_model: ArmModel = load_arm_model(arm)
        self.data = mujoco.MjData(self.arm_model.model)
        self._jac = np.zeros((3, self.arm_model.model.nv))
        am = self.arm_model
        self.home = am.home_qpos[am.qpos_adr].copy()
        self.joint_ids = np.array([am.model.joint(name).id for name in am.spec.joints])

    @property
    def n_joints(self) -> int:
        return self.arm_model.n_joints

    def set_configuration(self, q: np.ndarray) -> None:
        am, data = self.arm_model, self.data
        data.qpos[:] = am.home_qpos
        data.qpos[am.qpos_adr] = q
        mujoco.mj_kinematics(am.model, data)
        mujoco.mj_comPos(am.model, data)

    @property
    def ee_pos(self) -> np.ndarray:
        return self.data.site_xpos[self.arm_model.ee_site_id]

    def jacobian(self) -> np.ndarray:
        """``(3, n)``: end-effector velocity per unit velocity of each driven joint."""
        am = self.arm_model
        mujoco.mj_jacSite(am.model, self.data, self._jac, None, am.ee_site_id)
        return self._jac[:, am.dof_adr].copy()

    def joint_frames(self) -> tuple[np.ndarray, np.ndarray]:
        """``(anchors (n, 3), axes (n, 3))`` of the driven joints in the world frame."""
        return self.data.xanchor[self.joint_ids].copy(), self.data.xaxis[self.joint_ids].copy()


@functools.cache
def kinematics(arm: str) -> ArmKinematics:
    return ArmKinematics(arm)


def dls_step(
    jac: np.ndarray,
    error: np.ndarray,
    q: np.ndarray,
    home: np.ndarray,
    *,
    damping: float = 0.05,
    gain: float = 1.0,
    nullspace_gain: float = 0.1,
    max_delta: float = MAX_JOINT_DELTA,
) -> np.ndarray:
    """The DLS joint step for an end-effector ``error``, with a null-space pull to ``home``, as a normalized action."""
    jjt = jac @ jac.T + damping**2 * np.eye(3)
    pinv = jac.T @ np.linalg.solve(jjt, np.eye(3))
    dq = pinv @ (gain * error) + (np.eye(len(q)) - pinv @ jac) @ (nullspace_gain * (home - q))
    largest = np.max(np.abs(dq))
    if largest > max_delta:
        dq *= max_delta / largest
    return (dq / max_delta).astype(np.float32)


def node_features(kin: ArmKinematics, q: np.ndarray, qvel: np.ndarray, error: np.ndarray) -> np.ndarray:
    """``(n, N_NODE_FEATURES)`` per-joint features of one state (see the module docstring)."""
    kin.set_configuration(q)
    anchors, axes = kin.joint_frames()
    ee = kin.ee_pos.copy()
    target = ee + error
    to_ee, to_target = ee - anchors, target - anchors
    columns = np.cross(axes, to_ee)  # the joint's Jacobian column (hinge joints)
    am = kin.arm_model
    low = np.where(np.isfinite(am.joint_low), am.joint_low, q - np.pi)
    high = np.where(np.isfinite(am.joint_high), am.joint_high, q + np.pi)
    per_joint = np.column_stack(
        [
            axes,
            to_ee,
            to_target,
            columns,
            columns @ error,
            np.sin(q),
            np.cos(q),
            qvel,
            kin.home - q,
            q - low,
            high - q,
        ]
    )
    shared = np.broadcast_to(np.concatenate([error, [np.linalg.norm(error)]]), (len(q), 4))
    return np.concatenate([per_joint, shared], axis=1).astype(np.float32)


class AnalyticReachSkill:
    """DLS IK on each arm's own kinematic model: a body-general skill with nothing learned."""

    kind: ClassVar[str] = "analytic_skill"
    train_stats = None

    def act(self, arm: str, q: np.ndarray, qvel: np.ndarray, error: np.ndarray) -> np.ndarray:
        kin = kinematics(arm)
        kin.set_configuration(q)
        return dls_step(kin.jacobian(), error, q, kin.home)


class ChainMessagePassing(nn.Module):
    """Node encoder, ``rounds`` of message passing along the chain (both directions), per-node action head."""

    def __init__(self, hidden: int = 128, rounds: int = 3):
        super().__init__()
        self.encode = nn.Sequential(nn.Linear(N_NODE_FEATURES, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU())
        self.to_child = nn.ModuleList(nn.Linear(hidden, hidden) for _ in range(rounds))
        self.to_parent = nn.ModuleList(nn.Linear(hidden, hidden) for _ in range(rounds))
        self.update = nn.ModuleList(nn.Sequential(nn.Linear(3 * hidden, hidden), nn.ReLU()) for _ in range(rounds))
        self.head = nn.Sequential(nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, 1))
        self.register_buffer("feature_mean", th.zeros(N_NODE_FEATURES))
        self.register_buffer("feature_std", th.ones(N_NODE_FEATURES))
        self.hidden, self.rounds = hidden, rounds

    def forward(self, nodes: th.Tensor) -> th.Tensor:
        """``(B, n, F)`` node features of ``n`` chained joints -> ``(B, n)`` normalized actions."""
        h = self.encode((nodes - self.feature_mean) / self.feature_std)
        zero = th.zeros_like(h[:, :1])
        for down, up, update in zip(self.to_child, self.to_parent, self.update, strict=True):
            from_parent = th.cat([zero, down(h[:, :-1])], dim=1)  # joint i hears joint i-1 (towards the base)
            from_child = th.cat([up(h[:, 1:]), zero], dim=1)  # and joint i+1 (towards the tip)
            h = h + update(th.cat([h, from_parent, from_child], dim=-1))
        return th.tanh(self.head(h).squeeze(-1))


@dataclass
class GraphReachSkill:
    """A learned body-general reach skill: one :class:`ChainMessagePassing` for every arm.

    Saved like any agent (:func:`policies.checkpoints.save`, kind ``"graph_skill"``);
    its key is the first source arm's depth-1 AgentPointer view, the view it was
    trained in.
    """

    network: ChainMessagePassing
    source_arms: tuple[str, ...]
    train_stats: TrainStats | None = None
    kind: ClassVar[str] = "graph_skill"

    @property
    def key(self) -> TaskKey:
        return TaskKey(self.source_arms[0], 1, "AgentPointer")

    def to_checkpoint(self) -> tuple[dict, nn.Module]:
        meta = {
            "kind": self.kind,
            "env_id": self.key.env_id(),
            "source_arms": list(self.source_arms),
            "hidden": self.network.hidden,
            "rounds": self.network.rounds,
        }
        if self.train_stats is not None:
            meta["train_stats"] = self.train_stats.to_dict()
        return meta, self.network

    @classmethod
    def from_checkpoint(cls, meta: dict, env) -> GraphReachSkill:
        stats = meta.get("train_stats")
        return cls(
            ChainMessagePassing(int(meta["hidden"]), int(meta["rounds"])),
            tuple(meta["source_arms"]),
            TrainStats(**stats) if isinstance(stats, dict) else None,
        )

    def act_batch(self, arm: str, q: np.ndarray, qvel: np.ndarray, error: np.ndarray) -> np.ndarray:
        kin = kinematics(arm)
        nodes = np.stack([node_features(kin, q[i], qvel[i], error[i]) for i in range(len(q))])
        with th.inference_mode():
            return self.network(th.as_tensor(nodes)).numpy()

    def act(self, arm: str, q: np.ndarray, qvel: np.ndarray, error: np.ndarray) -> np.ndarray:
        return self.act_batch(arm, q[None], qvel[None], error[None])[0]


@dataclass
class BodyGeneralAgent(BatchPredictor):
    """A body-general skill bound to one arm's plan-driven view: the deliberative agent of the zero-shot test.

    The plan (kept by the view's wrapper) sequences the subgoals; the skill
    reaches the active one. It serves every depth of its arm's view.
    """

    skill: AnalyticReachSkill | GraphReachSkill
    key: TaskKey
    n_joints: int = field(init=False)

    def __post_init__(self) -> None:
        if self.key.view != "AgentPointer":
            raise AgentEnvMismatchError(f"a body-general skill reads the AgentPointer view (V1), not {self.key.view!r}")
        self.n_joints = kinematics(self.key.arm).n_joints

    @property
    def kind(self) -> str:
        return f"body_general_{self.skill.kind}"

    @classmethod
    def conditioning(cls, arm: str) -> dict:
        """How well conditioned the arm's end-effector Jacobian is at home: singular values, condition number,
        manipulability (product of the singular values, m^3 per rad^3)."""
        kin = kinematics(arm)
        kin.set_configuration(kin.home)
        sigma = np.linalg.svd(kin.jacobian(), compute_uv=False)
        return {
            "n_joints": kin.n_joints,
            "singular_values": sigma.tolist(),
            "condition_number": float(sigma[0] / sigma[-1]),
            "manipulability": float(np.prod(sigma)),
        }

    @property
    def train_stats(self) -> TrainStats | None:
        return self.skill.train_stats

    def check_serves(self, key: TaskKey | str) -> None:
        key = TaskKey.coerce(key)
        if key.arm != self.key.arm or key.view != self.key.view:
            raise AgentEnvMismatchError(
                f"this binding of the skill serves {self.key.arm}'s {self.key.view} view, not {key}"
            )

    def predict_batch(self, obs, state, episode_start, deterministic):
        """The skill's actions (deterministic either way: the analytic and graph skills have no noise)."""
        n = self.n_joints
        q, qvel, error = (
            obs[:, :n].astype(np.float64),
            obs[:, n : 2 * n].astype(np.float64),
            obs[:, 2 * n + 6 : 2 * n + 9].astype(np.float64),
        )
        if isinstance(self.skill, GraphReachSkill):
            actions = self.skill.act_batch(self.key.arm, q, qvel, error)
        else:
            actions = np.stack([self.skill.act(self.key.arm, q[i], qvel[i], error[i]) for i in range(len(obs))])
        return np.clip(actions, -1.0, 1.0).astype(np.float32), state


def graph_dataset(arm: str, segments: Sequence[Trajectory]) -> tuple[np.ndarray, np.ndarray]:
    """``(nodes (N, n, F), actions (N, n))`` of an arm's AgentPointer reach segments."""
    kin = kinematics(arm)
    n = kin.n_joints
    nodes, actions = [], []
    for traj in segments:
        obs = np.asarray(traj.obs[:-1], dtype=np.float64)
        for t in range(len(obs)):
            nodes.append(node_features(kin, obs[t, :n], obs[t, n : 2 * n], obs[t, 2 * n + 6 : 2 * n + 9]))
        actions.append(np.asarray(traj.acts, dtype=np.float32))
    return np.stack(nodes), np.concatenate(actions)


def train_graph_skill(
    demos_by_arm: dict[str, Sequence[Trajectory]],
    *,
    seed: int,
    config: AgentConfig | None = None,
    hidden: int = 128,
    rounds: int = 3,
    progress: bool | None = None,
) -> GraphReachSkill:
    """BC (mean squared action error) of a :class:`GraphReachSkill` on AgentPointer demos of the given arms.

    The demos' reach segments of every arm are pooled; each minibatch comes from
    one arm (so a batch is one joint count), arms taking turns in proportion to
    their samples. Budget: as many gradient steps as one source arm's skill makes
    under the shared budget (``epochs_for`` passes over one arm's mean dataset,
    that is that many passes divided by the number of arms over the pooled
    data), Adam at ``config.learning_rate``, batch ``config.batch_size``.
    """
    from policies.bc import epochs_for  # lazy: loads imitation

    config = config or AgentConfig()
    th.manual_seed(seed)
    network = ChainMessagePassing(hidden, rounds)
    data = {}
    for arm, demos in demos_by_arm.items():
        segments = [s for traj in demos for s in split_at_pointer_advances(traj)]
        nodes, actions = graph_dataset(arm, segments)
        data[arm] = (th.as_tensor(nodes), th.as_tensor(actions))
    everything = th.cat([nodes.reshape(-1, N_NODE_FEATURES) for nodes, _ in data.values()])
    network.feature_mean.copy_(everything.mean(0))
    std = everything.std(0)
    network.feature_std.copy_(th.where(std > 1e-6, std, th.ones_like(std)))
    n_samples = sum(len(a) for _, a in data.values())
    batch = config.batch_size
    per_epoch = max(1, n_samples // batch)
    n_epochs = max(1, math.ceil(epochs_for(n_samples // len(data), config) / len(data)))
    rng = np.random.default_rng(seed)
    optimizer = th.optim.Adam(network.parameters(), lr=config.learning_rate)
    arms = list(data)
    weights = np.array([len(data[a][1]) for a in arms], dtype=np.float64)
    shown = bar(n_epochs, "graph skill epochs", progress, unit="epoch")
    for _ in range(n_epochs):
        shown.update()
        for arm_index in rng.choice(len(arms), size=per_epoch, p=weights / weights.sum()):
            nodes, actions = data[arms[arm_index]]
            index = th.as_tensor(rng.integers(0, len(actions), size=min(batch, len(actions))))
            loss = ((network(nodes[index]) - actions[index]) ** 2).mean()
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
    shown.close()
    network.eval()
    n_traj = sum(len(d) for d in demos_by_arm.values())
    return GraphReachSkill(network, tuple(arms), TrainStats(n_traj, n_samples, n_epochs, n_epochs * per_epoch))


class AnalyticBaseController(BatchPredictor):
    """The base counterpart of the analytic skill: heads for the plan view's active target.

    It reads a ``Goto`` plan view (``AgentPointer``: pose, velocity, floor point,
    active target, error) and answers with :func:`policies.expert.goto_command`
    at the task's public speed limits; it serves any base.
    """

    kind: ClassVar[str] = "analytic_base"
    train_stats = None

    def __init__(self, max_speed: float = 0.5, max_turn_rate: float = 1.0):
        self.max_speed, self.max_turn_rate = max_speed, max_turn_rate

    def predict_batch(self, obs, state, episode_start, deterministic):
        """The controller's commands (it has no noise: ``deterministic`` changes nothing)."""

        actions = np.stack(
            [
                goto_command(float(o[0]), float(o[1]), float(o[2]), o[9:12], self.max_speed, self.max_turn_rate)
                for o in obs
            ]
        )
        return actions, state
