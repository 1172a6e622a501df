"""Typed plans (paper §4.8): each step names the capabilities it needs; a platform declares what it has.

The typed planner refuses a goal it cannot type-check and says which
capability is missing, before anything moves. The unconstrained planner (the
paper's language-model planner) writes the same steps without the check, so
it plans confidently for sensors a robot does not have. Feasible plans are
executed through the plan and the skills: reach steps on an arm, waypoint
steps on a mobile base.
"""

from __future__ import annotations

from dataclasses import dataclass

from seqreach_gym.errors import SeqReachError

SENSORS = ("joint_encoders", "camera", "depth_camera", "force_torque", "lidar", "imu", "tactile")
EFFECTORS = ("arm", "base")


class MissingCapabilityError(SeqReachError, ValueError):
    """A plan step needs a capability its platform lacks."""


@dataclass(frozen=True)
class Platform:
    """A robot and what it declares: sensors, effectors, and the task family its steps run in."""

    name: str
    body: str
    task: str
    sensors: frozenset[str]
    effectors: frozenset[str]

    @property
    def capabilities(self) -> frozenset[str]:
        return self.sensors | self.effectors


@dataclass(frozen=True)
class Step:
    """One plan step: a skill (``reach`` or ``goto``) and the capabilities it needs."""

    skill: str
    needs: frozenset[str]
    why: str = ""


@dataclass(frozen=True)
class Goal:
    """A goal: a name, the platform it is for, and its steps (each ``reach``/``goto`` one subgoal)."""

    name: str
    platform: str
    steps: tuple[Step, ...]

    @property
    def subgoals(self) -> int:
        return sum(step.skill in ("reach", "goto") for step in self.steps)


PLATFORMS = {
    p.name: p
    for p in (
        Platform("panda", "panda", "SeqReach", frozenset({"joint_encoders", "camera"}), frozenset({"arm"})),
        Platform("go2", "go2", "Goto", frozenset({"joint_encoders", "imu", "camera"}), frozenset({"base"})),
    )
}


def _reach(why: str = "", *extra: str) -> Step:
    return Step("reach", frozenset({"joint_encoders", "arm", *extra}), why)


def _goto(why: str = "", *extra: str) -> Step:
    return Step("goto", frozenset({"imu", "base", *extra}), why)


def _sense(sensor: str, why: str) -> Step:
    return Step("sense", frozenset({sensor}), why)


GOALS: tuple[Goal, ...] = (
    # Feasible on the arm (7).
    Goal("reach one point", "panda", (_reach(),)),
    Goal("reach two points in order", "panda", (_reach(), _reach())),
    Goal("reach three points in order", "panda", (_reach(), _reach(), _reach())),
    Goal("reach four points in order", "panda", tuple(_reach() for _ in range(4))),
    Goal("reach the point the camera marks", "panda", (_sense("camera", "locate the mark"), _reach())),
    Goal("reach two points the camera marks", "panda", (_sense("camera", "locate the marks"), _reach(), _reach())),
    Goal("touch a point, then return beside it", "panda", (_reach(), _reach())),
    # Feasible on the quadruped (7).
    Goal("visit one waypoint", "go2", (_goto(),)),
    Goal("visit two waypoints in order", "go2", (_goto(), _goto())),
    Goal("visit three waypoints in order", "go2", (_goto(), _goto(), _goto())),
    Goal("patrol four waypoints", "go2", tuple(_goto() for _ in range(4))),
    Goal("go to the landmark the camera sees", "go2", (_sense("camera", "find the landmark"), _goto())),
    Goal("go there and back", "go2", (_goto(), _goto())),
    Goal("visit two landmarks the camera sees", "go2", (_sense("camera", "find the landmarks"), _goto(), _goto())),
    # Infeasible: each needs a sensor its platform lacks (6).
    Goal("press on the point with 5 N", "panda", (_reach(), _sense("force_torque", "regulate the contact force"))),
    Goal("reach the gap the lidar finds", "panda", (_sense("lidar", "scan for the gap"), _reach())),
    Goal(
        "feel along the edge and stop at the corner", "panda", (_sense("tactile", "feel the edge"), _reach(), _reach())
    ),
    Goal("map the room, then return", "go2", (_sense("lidar", "build the map"), _goto())),
    Goal("stop a body length before the obstacle", "go2", (_sense("depth_camera", "measure the range"), _goto())),
    Goal("push the door open with 20 N", "go2", (_goto(), _sense("force_torque", "feel the door's resistance"))),
)


def typed_plan(goal: Goal) -> tuple[Step, ...]:
    """The goal's steps, type-checked against its platform; :class:`MissingCapabilityError` names what is missing."""
    platform = PLATFORMS[goal.platform]
    for i, step in enumerate(goal.steps):
        missing = sorted(step.needs - platform.capabilities)
        if missing:
            raise MissingCapabilityError(
                f"goal {goal.name!r} on {platform.name}: step {i + 1} ({step.skill}"
                f"{': ' + step.why if step.why else ''}) needs {', '.join(missing)}, which {platform.name} "
                f"does not have "
                f"(it has {', '.join(sorted(platform.capabilities))})"
            )
    return goal.steps


def unconstrained_plan(goal: Goal) -> tuple[Step, ...]:
    """The same steps without the check: what an untyped planner hands the robot."""
    return goal.steps
