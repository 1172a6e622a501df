"""The arm table: every per-robot fact the task needs, as data.

Task code never names a robot; it reads an :class:`ArmSpec`. Each spec points at a
MuJoCo Menagerie model (loaded through the ``mujoco-menagerie`` package) and says
which joints the agent drives, where the end effector is and which configuration
is home. Grippers are either absent (a no-hand entry) or held at their home
command for the whole episode.
"""

from __future__ import annotations

from dataclasses import dataclass

from seqreach_gym.errors import InvalidArgumentError, UnknownArmError


@dataclass(frozen=True)
class ArmSpec:
    """One fixed-base arm of the suite.

    Attributes:
        name: Short name used in env ids (``SeqReach-<name>-K<n>-v0``).
        menagerie: Robot name in the Menagerie registry.
        entry: Entry point (robot XML) of that robot to load.
        joints: The driven arm joints, base to tip; each has a position actuator.
        ee_site: Site marking the end effector, or None to use ``ee_body``.
        ee_body: Body whose origin is the end effector when the model has no site.
        home_key: Keyframe holding the home configuration, or None.
        home_qpos: Home configuration of ``joints`` when there is no keyframe.
        contact_excludes: Body pairs whose contacts are ignored (permanent
            self-contacts at home that would only slow the physics down).
        group: ``source`` (the paper's six source arms), ``unseen`` (the thirteen
            zero-shot arms) or ``humanoid`` (an arm of a humanoid body).
        workspace_spread: Half-width (rad) of the joint box around home that
            targets are sampled from.
        fixed_base_joint: A free joint of the model to remove, fixing its body to
            the world (a humanoid's floating base), or None.
        floor_contacts: Whether the floor collides with the robot (a standing
            humanoid's feet rest on it, so its floor is visual only).
    """

    name: str
    menagerie: str
    entry: str
    joints: tuple[str, ...]
    ee_site: str | None = None
    ee_body: str | None = None
    home_key: str | None = "home"
    home_qpos: tuple[float, ...] | None = None
    contact_excludes: tuple[tuple[str, str], ...] = ()
    group: str = "unseen"
    workspace_spread: float = 0.6
    fixed_base_joint: str | None = None
    floor_contacts: bool = True

    def __post_init__(self) -> None:
        if (self.ee_site is None) == (self.ee_body is None):
            raise InvalidArgumentError(f"{self.name}: give exactly one of ee_site or ee_body")
        if (self.home_key is None) == (self.home_qpos is None):
            raise InvalidArgumentError(f"{self.name}: give exactly one of home_key or home_qpos")
        if self.home_qpos is not None and len(self.home_qpos) != len(self.joints):
            raise InvalidArgumentError(f"{self.name}: home_qpos must have one entry per joint")

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def source(self) -> bool:
        return self.group == "source"


def _numbered(prefix: str, n: int, start: int = 1) -> tuple[str, ...]:
    return tuple(f"{prefix}{i}" for i in range(start, start + n))


_UR_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
_TROSSEN_JOINTS = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate")

_SPECS: tuple[ArmSpec, ...] = (
    # The paper's six source arms.
    ArmSpec(
        "panda", "franka_emika_panda", "panda_nohand", _numbered("joint", 7), ee_site="attachment_site", group="source"
    ),
    ArmSpec(
        "kinova_gen3",
        "kinova_gen3",
        "gen3",
        _numbered("joint_", 7),
        ee_site="pinch_site",
        group="source",
        contact_excludes=(("base_link", "shoulder_link"),),
    ),
    ArmSpec(
        "sawyer",
        "rethink_robotics_sawyer",
        "sawyer",
        _numbered("right_j", 7, start=0),
        ee_site="attachment_site",
        group="source",
    ),
    ArmSpec("kuka_iiwa_14", "kuka_iiwa_14", "iiwa14", _numbered("joint", 7), ee_site="attachment_site", group="source"),
    ArmSpec(
        "ur10e",
        "universal_robots_ur10e",
        "ur10e",
        _UR_JOINTS,
        ee_site="attachment_site",
        group="source",
        contact_excludes=(("world", "shoulder_link"),),
    ),
    ArmSpec("franka_fr3", "franka_fr3", "fr3", _numbered("fr3_joint", 7), ee_site="attachment_site", group="source"),
    # Every other arm of the offline Menagerie copy: unseen arms, not sources.
    ArmSpec("ur5e", "universal_robots_ur5e", "ur5e", _UR_JOINTS, ee_site="attachment_site"),
    ArmSpec(
        "piper", "agilex_piper", "piper", _numbered("joint", 6), ee_body="link6", contact_excludes=(("link7", "link8"),)
    ),
    ArmSpec("arx_l5", "arx_l5", "arx_l5", _numbered("joint", 6), ee_body="link6"),
    ArmSpec(
        "dynamixel_2r", "dynamixel_2r", "dynamixel_2r", ("R1", "R2"), ee_site="end", home_key=None, home_qpos=(0.4, 0.8)
    ),
    ArmSpec(
        "yam",
        "i2rt_yam",
        "yam",
        _numbered("joint", 6),
        ee_site="tcp_site",
        contact_excludes=(("lf_down", "rf_down"), ("lf_rot", "rf_rot")),
    ),
    ArmSpec(
        "low_cost_robot_arm",
        "low_cost_robot_arm",
        "low_cost_robot_arm",
        ("base_rotation", "pitch", "elbow", "wrist_pitch", "wrist_roll"),
        ee_body="gripper_static_finger",
    ),
    ArmSpec(
        "so101",
        "robotstudio_so101",
        "so101",
        ("shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll"),
        ee_site="gripperframe",
        home_key=None,
        home_qpos=(0.0, -0.8, 0.8, 0.6, 0.0),
    ),
    ArmSpec("vx300s", "trossen_vx300s", "vx300s", _TROSSEN_JOINTS, ee_site="pinch"),
    ArmSpec("wx250s", "trossen_wx250s", "wx250s", _TROSSEN_JOINTS, ee_body="wx250s/gripper_link"),
    ArmSpec(
        "so_arm100",
        "trs_so_arm100",
        "so_arm100",
        ("Rotation", "Pitch", "Elbow", "Wrist_Pitch", "Wrist_Roll"),
        ee_body="Fixed_Jaw",
    ),
    ArmSpec(
        "lite6",
        "ufactory_lite6",
        "lite6",
        _numbered("joint", 6),
        ee_site="attachment_site",
        contact_excludes=(("link4", "link6"),),
    ),
    ArmSpec("xarm7", "ufactory_xarm7", "xarm7_nohand", _numbered("joint", 7), ee_site="attachment_site"),
    ArmSpec("z1", "unitree_z1", "z1", _numbered("joint", 6), ee_body="link06"),
    # The right arm of the Unitree G1 humanoid, its floating base fixed at the standing pose.
    ArmSpec(
        "g1_right_arm",
        "unitree_g1",
        "g1",
        tuple(
            f"right_{j}_joint"
            for j in (
                "shoulder_pitch",
                "shoulder_roll",
                "shoulder_yaw",
                "elbow",
                "wrist_roll",
                "wrist_pitch",
                "wrist_yaw",
            )
        ),
        ee_body="right_wrist_yaw_link",
        home_key="stand",
        group="humanoid",
        fixed_base_joint="floating_base_joint",
        floor_contacts=False,
    ),
)

ARMS: dict[str, ArmSpec] = {spec.name: spec for spec in _SPECS}
SOURCE_ARMS: tuple[str, ...] = tuple(s.name for s in _SPECS if s.group == "source")
UNSEEN_ARMS: tuple[str, ...] = tuple(s.name for s in _SPECS if s.group == "unseen")


def get_arm(name: str) -> ArmSpec:
    """The spec of arm ``name``; raises :class:`UnknownArmError` listing the known arms."""
    try:
        return ARMS[name]
    except (KeyError, TypeError):
        raise UnknownArmError(name, ARMS) from None
