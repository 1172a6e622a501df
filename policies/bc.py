"""Behavior cloning, seeded end to end: imitation's BC loss, by a lean loop or by imitation itself.

Two engines train the same policy on the same loss (imitation's
``BehaviorCloningLossCalculator``: negative log-likelihood, entropy bonus and L2
penalty), with shuffled minibatches that drop the last partial one, as
imitation's data loader does:

* ``"lean"`` (default): the demonstrations become two tensors once, and each
  step evaluates the actor only (imitation's ``evaluate_actions`` also runs the
  critic, whose value BC discards); same values and gradients, tested.
* ``"imitation"``: imitation's ``bc.BC`` itself, the reference.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import torch as th

from policies._imitation import Trajectory, bc, rollout
from policies._imitation import logger as imit_logger
from policies.agents import BCAgent
from policies.bc_group import Member, fit_lean_group, group_shape
from policies.compute import ensure_math
from policies.config import GROUP_SIZE, AgentConfig, TrainStats, check_config, check_seed
from policies.demos import split_at_pointer_advances
from policies.network import SeqReachPolicy, build_policy
from policies.progress import bar
from policies.resume import ResumePoint, data_digest, module_digest
from policies.zoo import silent_logger
from seqreach_gym.env import SeqReachEnv
from seqreach_gym.errors import DemoMismatchError, InvalidArgumentError
from seqreach_gym.keys import TaskKey
from seqreach_gym.registration import make
from wrappers.layout import get_layout
from wrappers.table import get_wrapper_spec


def check_demos(key: TaskKey, demos: Sequence[Trajectory], env: gym.Env) -> None:
    """:class:`DemoMismatchError` unless ``demos`` are non-empty and in ``env``'s spaces."""
    if demos is None or isinstance(demos, (str, bytes, dict)) or not hasattr(demos, "__len__"):
        raise InvalidArgumentError(
            f"demos must be a list of imitation Trajectory objects (collect_demos gives one), "
            f"got {type(demos).__name__}"
        )
    wrong = next((d for d in demos if not isinstance(d, Trajectory)), None)
    if wrong is not None:
        raise InvalidArgumentError(f"demos must hold imitation Trajectory objects, got a {type(wrong).__name__}")
    if len(demos) == 0:
        raise DemoMismatchError(f"no demonstrations given for {key}")
    obs_shape, act_shape = env.observation_space.shape, env.action_space.shape
    for i, traj in enumerate(demos):
        obs = traj.obs
        if not isinstance(obs, np.ndarray) or obs.shape[1:] != obs_shape or traj.acts.shape[1:] != act_shape:
            got = getattr(obs, "shape", type(obs).__name__)
            raise DemoMismatchError(
                f"demo {i} does not match {key}: observations {got} / actions {traj.acts.shape}, expected "
                f"(T+1, *{obs_shape}) / (T, *{act_shape}); record demos with collect_demos({str(key)!r}, ...)"
            )
        if not (np.all(np.isfinite(obs)) and np.all(np.isfinite(traj.acts))):
            raise DemoMismatchError(f"demo {i} for {key} holds NaN or inf observations or actions")
    check_demos_body(key, demos, env)


FK_TOLERANCE_M = 1e-4  # float32 observations put an arm's own end effector within microns of its kinematics


def check_demos_body(key: TaskKey, demos: Sequence[Trajectory], env: gym.Env) -> None:
    """:class:`DemoMismatchError` unless each demo's first observation is of ``key``'s arm.

    Two arms with as many joints give demos of one shape (panda's and kinova_gen3's, say); what tells them apart is
    the body: the end effector a first observation states must lie where this arm's kinematics put it at that
    observation's joints (its other joints at home, as every reset leaves them). Tasks without a SeqReach arm or a
    view without ``qpos`` and ``ee_pos`` are not checked.
    """

    bare = env.unwrapped
    if not isinstance(bare, SeqReachEnv):
        return
    try:
        layout = get_layout(env)
        qpos, ee_pos = layout["qpos"], layout["ee_pos"]
    except (AttributeError, KeyError, TypeError, ValueError):
        return

    am, data = bare.arm_model, mujoco.MjData(bare.model)
    for i, traj in enumerate(demos):
        first = np.asarray(traj.obs[0], dtype=np.float64)
        data.qpos[:] = am.home_qpos
        data.qpos[bare._qpos_index] = first[qpos]
        mujoco.mj_kinematics(bare.model, data)
        gap = float(np.max(np.abs(data.site_xpos[am.ee_site_id] - first[ee_pos])))
        if gap > FK_TOLERANCE_M:
            raise DemoMismatchError(
                f"demo {i} is not of {key.arm}: its first observation's end effector lies {gap * 1000:.1f} mm from "
                f"where {key.arm}'s kinematics put it at that observation's joints (demos of another arm with as many "
                f"joints have the same shape); record demos with collect_demos({str(key)!r}, ...)"
            )


def training_trajectories(view: str, demos: Sequence[Trajectory]) -> list[Trajectory]:
    """What BC trains on: the rollouts, or for a plan-driven view their per-subgoal reach segments."""
    if get_wrapper_spec(view).plan_driven:
        return [segment for traj in demos for segment in split_at_pointer_advances(traj)]
    return list(demos)


ENGINES = ("lean", "imitation")

# Adam's multi-tensor ("foreach") update does the per-tensor loop's arithmetic, so on CPU it gives
# bit-identical weights (tested), with one dispatch per step instead of one per tensor and op.
# Torch picks it by default only on GPUs.
ADAM_FOREACH = True


def adam(parameters, lr: float) -> th.optim.Adam:
    """The optimizer every SeqReach BC trainer uses: torch's Adam, multi-tensor update."""
    return th.optim.Adam(parameters, lr=lr, foreach=ADAM_FOREACH)


def steps_per_epoch(n_samples: int, batch_size: int) -> int:
    """Minibatches per pass: the last partial one is dropped (a dataset smaller than a batch is one batch)."""
    return max(1, n_samples // min(batch_size, n_samples))


def bc_loss(policy: SeqReachPolicy, obs: th.Tensor, acts: th.Tensor, ent_weight: float, l2_weight: float) -> th.Tensor:
    """imitation's BC loss on a batch, evaluating the actor only."""
    features = policy.extract_features(obs)
    dist = policy._get_action_dist_from_latent(policy.mlp_extractor.forward_actor(features))
    loss = -dist.log_prob(acts).mean() - ent_weight * dist.entropy().mean()
    if l2_weight:
        loss = loss + l2_weight * sum(th.sum(th.square(w)) for w in policy.parameters()) / 2
    return loss


def _fit_lean(
    policy: SeqReachPolicy,
    obs: np.ndarray,
    acts: np.ndarray,
    config: AgentConfig,
    n_epochs: int,
    seed: int,
    on_epoch: Callable[[int], None] | None,
    progress: bool | None = None,
    resume: ResumePoint | None = None,
) -> int:
    obs, acts = th.tensor(obs, dtype=th.float32), th.tensor(acts, dtype=th.float32)
    n = len(obs)
    batch = min(config.batch_size, n)
    per_epoch = steps_per_epoch(n, config.batch_size)
    generator = th.Generator().manual_seed(seed)
    optimizer = adam(policy.parameters(), config.learning_rate)
    first = 0
    if resume is not None and (restored := resume.restore(policy, optimizer)) is not None:
        first, rng_state = restored
        generator.set_state(rng_state)
    policy.set_training_mode(True)
    shown = bar(n_epochs, "BC epochs", progress, unit="epoch")
    shown.update(first)
    for epoch in range(first, n_epochs):
        shown.update()
        order = th.randperm(n, generator=generator)
        for step in range(per_epoch):
            index = order[step * batch : (step + 1) * batch]
            loss = bc_loss(policy, obs[index], acts[index], config.ent_weight, config.l2_weight)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
        if on_epoch is not None:
            policy.set_training_mode(False)
            on_epoch(epoch)
            policy.set_training_mode(True)
        if resume is not None:
            resume.save_if_due(epoch + 1, policy, optimizer, generator.get_state())
    shown.close()
    if resume is not None:
        resume.clear()
    return n_epochs * per_epoch


def _fit_imitation(
    policy: SeqReachPolicy, env: gym.Env, transitions, config: AgentConfig, n_epochs: int, seed: int
) -> int:
    th.manual_seed(seed)
    trainer = bc.BC(
        observation_space=env.observation_space,
        action_space=env.action_space,
        rng=np.random.default_rng(seed),
        policy=policy,
        demonstrations=transitions,
        # imitation refuses a dataset smaller than one batch (tiny budgets, e.g. 3 rollouts)
        batch_size=min(config.batch_size, len(transitions)),
        optimizer_kwargs={"lr": config.learning_rate},
        ent_weight=config.ent_weight,
        l2_weight=config.l2_weight,
        device="cpu",
        # imitation's configure() makes an empty imitation-<time> folder in the temporary directory, even with no
        # output formats, one per training on this engine; this logger writes nothing anywhere
        custom_logger=imit_logger.HierarchicalLogger(silent_logger(), format_strs=[]),
    )
    if n_epochs > 0:  # imitation's loop fails on an empty budget
        with warnings.catch_warnings():  # imitation 1.0.0 logs its loss tensors with float(); harmless
            warnings.filterwarnings("ignore", message="Converting a tensor with requires_grad=True")
            trainer.train(n_epochs=n_epochs, progress_bar=False, log_interval=10**9)
    return n_epochs * steps_per_epoch(len(transitions), config.batch_size)


def epochs_for(n_samples: int, config: AgentConfig) -> int:
    """The epochs a dataset of ``n_samples`` trains for under the shared budget.

    ``config.n_epochs`` passes, and at least ``config.min_gradient_steps``
    minibatch steps (so a small dataset is not left with a handful of steps).
    """
    floor = math.ceil(config.min_gradient_steps / steps_per_epoch(n_samples, config.batch_size))
    return max(config.n_epochs, floor)


def fit_bc(
    policy: SeqReachPolicy,
    env: gym.Env,
    demos: Sequence[Trajectory],
    config: AgentConfig,
    *,
    seed: int,
    engine: str = "lean",
    on_epoch: Callable[[int], None] | None = None,
    progress: bool | None = None,
    resume: str | Path | None = None,
) -> TrainStats:
    """Train ``policy`` in place on ``demos``; returns what it trained on.

    The same seed gives the same minibatch order and bit-identical weights.
    ``on_epoch(epoch)`` (lean engine only) is called after each epoch.
    ``resume`` (lean engine, without ``on_epoch``): a resume file
    (:class:`policies.resume.ResumePoint`); a killed training goes on from its
    last saved epoch with the same result, and the file is deleted at the end.
    """
    if engine not in ENGINES:
        raise InvalidArgumentError(f"engine must be one of {ENGINES}, got {engine!r}")
    if resume is not None and (engine != "lean" or on_epoch is not None):
        raise InvalidArgumentError(
            "resume works with the lean engine and no on_epoch callback (the epochs "
            f"before the resume point are not run again); got engine={engine!r}, on_epoch={on_epoch!r}"
        )
    transitions = rollout.flatten_trajectories(list(demos))
    policy.encoder.fit_normalization(transitions.obs)
    n_epochs = epochs_for(len(transitions), config)
    if engine == "lean":
        point = (
            None
            if resume is None
            else ResumePoint(
                resume,
                {
                    "trainer": "bc-lean",
                    "seed": int(seed),
                    "n_epochs": n_epochs,
                    "config": config.to_dict(),
                    "data": data_digest(transitions.obs, transitions.acts),
                    "start": module_digest(policy),
                },
            )
        )
        steps = _fit_lean(policy, transitions.obs, transitions.acts, config, n_epochs, seed, on_epoch, progress, point)
    else:
        steps = _fit_imitation(policy, env, transitions, config, n_epochs, seed)
    policy.set_training_mode(False)
    return TrainStats(len(demos), len(transitions), n_epochs, steps)


def _fresh_policy(key: TaskKey | str, demos: Sequence[Trajectory], config: AgentConfig, seed: int):
    """The checked key, its env and the freshly initialized policy that BC trains on ``demos`` from ``seed``."""
    key = TaskKey.coerce(key)
    if key.view is None:
        raise DemoMismatchError(f"{key} is the bare task; train on an agent view such as {key.with_view('NoHint')}")
    env = make(key)
    check_demos(key, demos, env)
    return key, env, build_policy(env.observation_space, env.action_space, config, seed=seed)


def train_bc(
    key: TaskKey | str,
    demos: Sequence[Trajectory],
    *,
    seed: int,
    config: AgentConfig | None = None,
    engine: str = "lean",
    progress: bool | None = None,
    resume: str | Path | None = None,
) -> BCAgent:
    """Behavior-clone the agent whose view is ``key`` (a key with a view, or its env id).

    Flat views (Hint = oracle-flat, NoHint = reactive) train on whole rollouts;
    plan-driven views (AgentPointer, Token, Latent) train the deliberative
    agent's depth-1 reach skill on the rollouts' per-subgoal segments.
    ``resume``: a resume file, as for :func:`fit_bc`. With ``$SEQREACH_MATH`` set, the process's math path is
    pinned first (:func:`policies.pin_math`).
    """
    ensure_math()
    config, seed = check_config(config), check_seed(seed)
    key, env, policy = _fresh_policy(key, demos, config, seed)
    stats = fit_bc(
        policy,
        env,
        training_trajectories(key.view, demos),
        config,
        seed=seed,
        engine=engine,
        progress=progress,
        resume=resume,
    )
    env.close()
    return BCAgent(policy=policy, key=key, config=config, train_stats=stats)


def train_bc_group(
    trainings: Sequence[tuple[TaskKey | str, Sequence[Trajectory], int]],
    *,
    config: AgentConfig | None = None,
    group_size: int = GROUP_SIZE,
    on_trained: Callable[[int, BCAgent], None] | None = None,
    resume: Sequence[str | Path | None] | None = None,
) -> list[BCAgent]:
    """:func:`train_bc` of each ``(key, demos, seed)``, trained together (:mod:`policies.bc_group`): each agent has the
    weights ``train_bc(key, demos, seed=seed, config=config)`` gives it, bit for bit.

    Trainings of one shape run as stacks of up to ``group_size`` models; a training of a shape of its own runs alone
    (a stack of one). ``on_trained(i, agent)`` is called as training ``i`` ends, so a caller can save each agent
    before the rest are done. ``resume``: a resume file per training (or None); a killed group goes on from its last
    saved step, each model with the same result, and each file is deleted as its training ends. Returns the agents
    in the order given.
    """
    ensure_math()
    config = check_config(config)
    if isinstance(group_size, bool) or not isinstance(group_size, int) or group_size < 1:
        raise InvalidArgumentError(f"group_size must be an int >= 1, got {group_size!r}")
    trainings = list(trainings)
    resume = list(resume) if resume is not None else [None] * len(trainings)
    if len(resume) != len(trainings):
        raise InvalidArgumentError(
            f"resume must give one file (or None) per training: {len(resume)} for {len(trainings)}"
        )
    members, keys, points = [], [], []
    for (key, demos, seed), path in zip(trainings, resume, strict=True):
        seed = check_seed(seed)
        key, env, policy = _fresh_policy(key, demos, config, seed)
        env.close()
        trajectories = training_trajectories(key.view, demos)
        transitions = rollout.flatten_trajectories(trajectories)
        policy.encoder.fit_normalization(transitions.obs)
        n_epochs = epochs_for(len(transitions), config)
        members.append(Member(policy, transitions.obs, transitions.acts, config, n_epochs, seed))
        keys.append((key, len(trajectories)))
        fingerprint = {
            "trainer": "bc-group-member",
            "seed": int(seed),
            "n_epochs": n_epochs,
            "config": config.to_dict(),
            "data": data_digest(transitions.obs, transitions.acts),
            "start": module_digest(policy),
        }
        points.append(None if path is None else ResumePoint(path, fingerprint))
    agents: list[BCAgent | None] = [None] * len(members)

    def done(i: int) -> None:
        m = members[i]
        key, n_demos = keys[i]
        stats = TrainStats(n_demos, len(m.obs), m.n_epochs, m.steps)
        agents[i] = BCAgent(policy=m.policy, key=key, config=config, train_stats=stats)
        if on_trained is not None:
            on_trained(i, agents[i])

    shapes: dict[tuple, list[int]] = {}
    for i, member in enumerate(members):
        shapes.setdefault(group_shape(member), []).append(i)
    for indices in shapes.values():
        for start in range(0, len(indices), group_size):
            chunk = indices[start : start + group_size]
            fit_lean_group(
                [members[i] for i in chunk],
                adam,
                on_done=lambda k, chunk=chunk: done(chunk[k]),
                points=[points[i] for i in chunk],
            )
    return agents
