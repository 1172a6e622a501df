"""The base table: every legged body the navigation tasks move, as data (the arm table's counterpart).

The navigation phase is a kinematic planar base mover (the paper's §4.7): the
body's free joint follows a commanded planar velocity, integrated by MuJoCo
(``mj_integratePos``), while the legs hold a standing pose; nothing walks. So
a base is described by its model, its standing pose and, for the humanoid, the
arm it can also reach with.
"""

from __future__ import annotations

from dataclasses import dataclass

from seqreach_gym.errors import UnknownArmError


@dataclass(frozen=True)
class BaseSpec:
    """One mobile body.

    Attributes:
        name: Short name used in env ids (``Goto-<name>-K<n>-v0``).
        menagerie: Robot name in the Menagerie registry.
        entry: Entry point (robot XML) to load.
        stand_key: Keyframe holding the standing pose, or None.
        stand_joints: Leg joint angles (rad) of the standing pose when there is no keyframe.
        group: ``quadruped`` or ``humanoid``.
        arm: The arm-table entry of the arm this body reaches with (``WalkReach``), or None.
    """

    name: str
    menagerie: str
    entry: str
    stand_key: str | None = None
    stand_joints: tuple[tuple[str, float], ...] = ()
    group: str = "quadruped"
    arm: str | None = None


_LEG_BEND = 0.6  # rad at the hip, twice that at the knee: a standing crouch for legs defined straight at zero

_SPECS = (
    BaseSpec("go2", "unitree_go2", "go2", stand_key="home"),
    BaseSpec(
        "anymal_c",
        "anybotics_anymal_c",
        "anymal_c",
        stand_joints=tuple(
            (f"{leg}_{j}", sign * angle)
            for leg, sign in (("LF", 1), ("RF", 1), ("LH", -1), ("RH", -1))
            for j, angle in (("HFE", _LEG_BEND), ("KFE", -2 * _LEG_BEND))
        ),
    ),
    BaseSpec("g1", "unitree_g1", "g1", stand_key="stand", group="humanoid", arm="g1_right_arm"),
)

BASES: dict[str, BaseSpec] = {spec.name: spec for spec in _SPECS}
QUADRUPEDS: tuple[str, ...] = tuple(s.name for s in _SPECS if s.group == "quadruped")


def get_base(name: str) -> BaseSpec:
    try:
        return BASES[name]
    except (KeyError, TypeError):
        raise UnknownArmError(name, BASES) from None
