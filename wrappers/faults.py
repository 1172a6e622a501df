"""Injected failures for the diagnosis experiment (paper §4.8), in three classes.

* ``deliberation``: the plan hands the skill a wrong subgoal. ``skip`` jumps the
  pointer past the active subgoal at the onset, ``stale`` freezes the pointer
  from the onset (a reached subgoal is never ticked off), ``wrong`` replaces the
  active subgoal's target by another subgoal's (or a point nearby at K = 1).
* ``grounding``: the plan is right but the active target reaches the skill
  displaced: ``offset`` (a constant vector from the onset) or ``noise`` (fresh
  Gaussian noise every step). The skill reaches the wrong place.
* ``environmental``: the physics changes. Arms: ``push`` (an impulse on the end
  effector), ``payload`` (a constant downward force on it), ``lock`` (a joint
  seizes), ``damp`` (a joint drags). Mobile bases: ``push`` (the base is
  shoved), ``slow`` (it moves at a third of the commanded speed), ``drift`` (a
  constant sideways drift), ``lock`` (it cannot move forward).

Every fault starts at a random onset and has a random magnitude and direction
drawn from its own seed, so no single feature gives the class away.
:class:`FaultInjection` wraps a plan view and applies one fault; the plan's
own (possibly faulty) pointer and target are what a monitor of the interface
sees, recorded per step in ``info``.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import mujoco
import numpy as np

from seqreach_gym.pybullet_reach import PANDA_EE_LINK
from wrappers.plan import ReachSubgoal
from wrappers.skill import PlanObservation

CLASSES = ("deliberation", "grounding", "environmental")
VARIANTS = {
    "deliberation": ("skip", "stale", "wrong"),
    "grounding": ("offset", "noise"),
    "environmental_arm": ("push", "payload", "lock", "damp"),
    "environmental_base": ("push", "slow", "drift", "lock"),
}


@dataclass(frozen=True)
class Fault:
    """One injected failure: its class, variant, onset (control step), magnitude (0..1 of its range) and seed."""

    kind: str
    variant: str
    onset: int
    magnitude: float
    seed: int

    @classmethod
    def draw(cls, kind: str, rng: np.random.Generator, *, body: str, horizon: int) -> Fault:
        """A random fault of class ``kind`` for a body of type ``arm`` or ``base``, starting within
        ``horizon`` steps."""
        pool = VARIANTS[f"environmental_{body}"] if kind == "environmental" else VARIANTS[kind]
        return cls(
            kind,
            str(rng.choice(pool)),
            int(rng.integers(2, max(3, horizon))),
            float(rng.uniform()),
            int(rng.integers(2**31)),
        )


def _plan_view(env: gym.Env) -> PlanObservation:
    while not isinstance(env, PlanObservation):
        env = env.env
    return env


class FaultInjection(gym.Wrapper):
    """Apply ``fault`` (None: a nominal episode) to a plan view and record what the interface shows.

    ``info["monitor"]`` holds, each step, the plan's pointer, the distance from
    the achieved point to the plan's active target, and whether the fault is on.
    """

    def __init__(self, env: gym.Env, fault: Fault | None):
        super().__init__(env)
        self.fault = fault
        self.view = _plan_view(env)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.t = 0
        self.rng = np.random.default_rng(None if self.fault is None else self.fault.seed)
        self._offset = None
        self._held = None
        self.view.target_transform = None
        self.view.frozen = False
        info["monitor"] = self._monitor(False)
        return obs, info

    # ----------------------------------------------------------- monitor
    def _monitor(self, active: bool) -> dict:
        bare = self.env.unwrapped
        point = bare._achieved(self.view.plan.active_index)
        return {
            "pointer": self.view.plan.active_index,
            "distance": float(np.linalg.norm(point - self.view.plan.active_target)),
            "fault_on": bool(active),
        }

    # ----------------------------------------------------------- faults
    def _start(self) -> None:
        f, plan = self.fault, self.view.plan
        if f.kind == "deliberation":
            if f.variant == "skip" and not plan.done:
                plan.completed = min(plan.completed + 1, plan.depth)
            elif f.variant == "stale":
                self.view.frozen = True
            elif f.variant == "wrong":
                k = plan.active_index
                others = [s.target for i, s in enumerate(plan.subgoals) if i != k]
                target = (
                    others[self.rng.integers(len(others))] if others else plan.active_target + self._direction() * 0.25
                )

                subgoals = list(plan.subgoals)
                subgoals[k] = ReachSubgoal(np.array(target, dtype=np.float64), subgoals[k].threshold)
                plan.subgoals = tuple(subgoals)
        elif f.kind == "grounding":
            scale = self._scale()
            if f.variant == "offset":
                self._offset = self._direction() * scale * (1.6 + 1.4 * f.magnitude)
                self.view.target_transform = lambda target: target + self._offset
            else:
                sigma = scale * (0.6 + 0.8 * f.magnitude)
                self.view.target_transform = lambda target: target + self.rng.normal(0.0, sigma, 3) * self._planar()
        else:
            self._disturber().start()

    def _scale(self) -> float:
        return (
            float(self.view.success_threshold) * 2.0
        )  # faults sized to the task's own tolerance (0.1 m arm, 0.3 m base)

    def _planar(self) -> np.ndarray:
        return np.array([1.0, 1.0, 0.0]) if self._is_base() else np.ones(3)

    def _direction(self) -> np.ndarray:
        d = self.rng.normal(size=3) * self._planar()
        return d / np.linalg.norm(d)

    def _is_base(self) -> bool:
        return hasattr(self.env.unwrapped, "mover")

    def _disturber(self):
        if not hasattr(self, "_env_fault"):
            bare = self.env.unwrapped
            kind = (
                BaseDisturbance
                if self._is_base()
                else (PyBulletDisturbance if hasattr(bare, "client") else ArmDisturbance)
            )
            self._env_fault = kind(bare, self.fault, self.rng)
        return self._env_fault

    def step(self, action):
        active = self.fault is not None and self.t >= self.fault.onset
        if self.fault is not None and self.t == self.fault.onset:
            if hasattr(self, "_env_fault"):
                del self._env_fault
            self._start()
        if active and self.fault.kind == "environmental":
            action = self._disturber().before_step(np.asarray(action, dtype=np.float32))
        obs, reward, terminated, truncated, info = self.env.step(action)
        if active and self.fault.kind == "environmental":
            self._disturber().after_step()
            obs = self.view._observe(self.env.unwrapped._get_obs())
        self.t += 1
        info["monitor"] = self._monitor(active)
        return obs, reward, terminated, truncated, info


class ArmDisturbance:
    """Physics faults on a MuJoCo arm, through the env's own ``MjData`` (the shared model is never edited)."""

    def __init__(self, env, fault: Fault, rng: np.random.Generator):
        self.env, self.fault, self.rng = env, fault, rng
        am = env.arm_model
        self.joint = int(rng.integers(am.n_joints))
        self.body = int(env.model.site_bodyid[am.ee_site_id])
        self.held = None
        self.kicks = 0

    def start(self) -> None:
        f, data = self.fault, self.env.data
        if f.variant == "lock":
            self.held = float(data.qpos[self.env.arm_model.qpos_adr[self.joint]])
        if f.variant == "push":
            self.kicks = 3
            direction = self.rng.normal(size=3)
            self.force = direction / np.linalg.norm(direction) * (30.0 + 50.0 * f.magnitude)

    def before_step(self, action: np.ndarray) -> np.ndarray:
        f, data = self.fault, self.env.data
        data.xfrc_applied[self.body, :3] = 0.0
        if f.variant == "push" and self.kicks > 0:
            data.xfrc_applied[self.body, :3] = self.force
            self.kicks -= 1
        elif f.variant == "payload":
            data.xfrc_applied[self.body, 2] = -(15.0 + 25.0 * f.magnitude)
        elif f.variant == "damp":
            action = action.copy()
            action[self.joint] *= 0.15 * (1.0 - f.magnitude)
        return action

    def after_step(self) -> None:
        if self.fault.variant == "lock":
            am, data = self.env.arm_model, self.env.data
            data.qpos[am.qpos_adr[self.joint]] = self.held
            data.qvel[am.dof_adr[self.joint]] = 0.0
            mujoco.mj_kinematics(self.env.model, data)


class PyBulletDisturbance:
    """The same physics faults on the PyBullet arm, through its own physics client."""

    def __init__(self, env, fault: Fault, rng: np.random.Generator):
        self.env, self.fault, self.rng = env, fault, rng
        self.joint = int(rng.integers(7))
        self.kicks = 0

    def start(self) -> None:
        f = self.fault
        if f.variant == "lock":
            self.held = float(self.env.joint_state()[0][self.joint])
        if f.variant == "push":
            self.kicks = 3
            direction = self.rng.normal(size=3)
            self.force = direction / np.linalg.norm(direction) * (30.0 + 50.0 * f.magnitude)

    def before_step(self, action: np.ndarray) -> np.ndarray:
        f, env = self.fault, self.env

        force = None
        if f.variant == "push" and self.kicks > 0:
            force, self.kicks = self.force, self.kicks - 1
        elif f.variant == "payload":
            force = np.array([0.0, 0.0, -(15.0 + 25.0 * f.magnitude)])
        if force is not None:  # PyBullet clears external forces after each step: applied on every substep
            env._pending_force = force
            original = env._apply_action

            def apply_with_force(a, original=original):
                q, _ = env.joint_state()
                env._hold(np.clip(q + a * env.max_joint_delta, env.joint_low, env.joint_high))
                for _ in range(10):
                    env.p.applyExternalForce(
                        env.robot,
                        PANDA_EE_LINK,
                        list(map(float, force)),
                        [0, 0, 0],
                        env.p.WORLD_FRAME,
                        physicsClientId=env.client,
                    )
                    env.p.stepSimulation(physicsClientId=env.client)

            env._apply_action = apply_with_force
            self._restore = original
        if f.variant == "damp":
            action = action.copy()
            action[self.joint] *= 0.15 * (1.0 - f.magnitude)
        return action

    def after_step(self) -> None:
        env = self.env
        if hasattr(self, "_restore"):
            env._apply_action = self._restore
            del self._restore
        if self.fault.variant == "lock":
            q, qd = env.joint_state()
            q[self.joint], qd[self.joint] = self.held, 0.0
            env.set_configuration(q, qd)


class BaseDisturbance:
    """Physics faults on a kinematic base: shoved, slowed, drifting, or unable to go forward."""

    def __init__(self, env, fault: Fault, rng: np.random.Generator):
        self.env, self.fault, self.rng = env, fault, rng

    def start(self) -> None:
        if self.fault.variant == "push":
            direction = self.rng.normal(size=2)
            shove = direction / np.linalg.norm(direction) * (0.25 + 0.35 * self.fault.magnitude)
            a = self.env.base.free_qpos_adr
            self.env.data.qpos[a : a + 2] += shove
            mujoco.mj_kinematics(self.env.model, self.env.data)
        self.drift = self.rng.choice([-1.0, 1.0]) * (0.25 + 0.35 * self.fault.magnitude)

    def before_step(self, action: np.ndarray) -> np.ndarray:
        action = action.copy()
        if self.fault.variant == "slow":
            action[:2] *= 0.33 * (1.0 - 0.5 * self.fault.magnitude)
        elif self.fault.variant == "lock":
            action[0] = 0.0
        elif self.fault.variant == "drift":
            action[1] = np.clip(action[1] + self.drift, -1.0, 1.0)
        return action

    def after_step(self) -> None:
        pass
