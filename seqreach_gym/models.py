"""Compiling an arm's task model from its Menagerie entry, once per process.

The task model is the arm's robot XML plus what the task adds uniformly to every
arm: a floor, a light, an end-effector site where the model has none, the spec's
contact excludes, and gravity compensation on every body (the arms' vendor
controllers compensate gravity, so a zero joint-delta action holds the pose).
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass

import mujoco
import numpy as np

from seqreach_gym.arms import ArmSpec, get_arm
from seqreach_gym.bases import get_base
from seqreach_gym.errors import ModelCompileError, ModelNotFoundError

EE_SITE_NAME = "seqreach_ee"
RENDER_SIZE = (480, 480)  # (width, height) of rgb_array frames; Gymnasium reads it off the model


@dataclass(frozen=True)
class ArmModel:
    """A compiled task model and the indices the task needs into it.

    Arrays are per driven joint (length ``n``) unless noted.

    Attributes:
        spec: The arm's spec.
        model: The compiled model; shared read-only by every env of this arm.
        qpos_adr: Addresses of the driven joints in ``qpos``.
        dof_adr: Addresses of the driven joints in ``qvel``.
        actuator_ids: The position actuator driving each joint.
        ee_site_id: Site whose position is the end effector.
        home_qpos: Full home ``qpos`` (length ``nq``).
        home_ctrl: Full home ``ctrl`` (length ``nu``); grippers stay at theirs.
        ctrl_low, ctrl_high: Command limits of the driven actuators (inf where unlimited).
        joint_low, joint_high: Joint limits of the driven joints (inf where unlimited).
    """

    spec: ArmSpec
    model: mujoco.MjModel
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuator_ids: np.ndarray
    ee_site_id: int
    home_qpos: np.ndarray
    home_ctrl: np.ndarray
    ctrl_low: np.ndarray
    ctrl_high: np.ndarray
    joint_low: np.ndarray
    joint_high: np.ndarray

    @property
    def n_joints(self) -> int:
        return len(self.qpos_adr)


def _where() -> str:
    root = os.environ.get("MENAGERIE_ROOT")
    return f"MENAGERIE_ROOT={root}" if root else "the mujoco-menagerie download cache"


def _not_found(spec: ArmSpec, exc: Exception) -> ModelNotFoundError:
    return ModelNotFoundError(
        f"cannot load Menagerie model {spec.menagerie!r} (entry {spec.entry!r}) for arm "
        f"{spec.name!r} from {_where()}: {exc}. On a machine with internet, unset "
        "MENAGERIE_ROOT and mujoco-menagerie downloads it; offline, point MENAGERIE_ROOT "
        "at a folder holding <robot>/<entry>.xml and its assets (e.g. MENAGERIE_ROOT=../shared/menagerie)."
    )


def _load_menagerie_spec(spec: ArmSpec) -> mujoco.MjSpec:
    import mujoco_menagerie  # lazy: loads the Menagerie package

    try:
        robot = mujoco_menagerie.get(spec.menagerie)
        return robot.spec(spec.entry)
    except (mujoco_menagerie.MenagerieError, OSError, ValueError) as exc:
        xml = _entry_file(robot, spec) if isinstance(exc, ValueError) and "robot" in locals() else None
        if xml is not None:  # the file is there, so downloading it again is not the advice: it does not parse
            raise ModelCompileError(
                f"Menagerie model {spec.menagerie!r} for arm {spec.name!r}: {xml} is there but does not "
                f"parse ({exc}); the file is corrupt or cut short, so restore it"
            ) from exc
        raise _not_found(spec, exc) from exc


def _entry_file(robot, spec: ArmSpec):
    """The entry's XML path where it exists as a file (without downloading anything), else None."""
    import mujoco_menagerie  # lazy: loads the Menagerie package

    if not os.environ.get("MENAGERIE_ROOT"):
        return None
    try:
        path = robot.xml(spec.entry)
    except (mujoco_menagerie.MenagerieError, OSError, ValueError):
        return None
    return path if path.is_file() else None


def _compile(mj_spec: mujoco.MjSpec, spec: ArmSpec) -> mujoco.MjModel:
    try:
        return mj_spec.compile()
    except ValueError as exc:
        if "open" in str(exc).lower() or "resource" in str(exc).lower():  # a mesh or texture file is missing
            raise _not_found(spec, exc) from exc
        raise ModelCompileError(
            f"Menagerie model {spec.menagerie!r} for arm {spec.name!r} ({_where()}) does not compile: {exc}"
        ) from exc


def fix_free_joint(mj_spec: mujoco.MjSpec, joint_name: str) -> None:
    """Remove a free joint (its body is then welded to the world where it stands) and trim the keyframes."""
    joint = mj_spec.joint(joint_name)
    if joint is None:
        raise KeyError(f"no joint {joint_name!r} to fix")
    mj_spec.delete(joint)
    for key in mj_spec.keys:
        key.qpos = list(key.qpos)[7:]
        key.qvel = list(key.qvel)[6:]


def add_floor_and_light(mj_spec: mujoco.MjSpec, *, collides: bool = True) -> None:
    """The floor and light every task model gets; a floor that does not collide is only drawn."""
    mj_spec.visual.global_.offwidth, mj_spec.visual.global_.offheight = RENDER_SIZE
    world = mj_spec.worldbody
    world.add_geom(
        name="seqreach_floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 0.05],
        rgba=[0.82, 0.84, 0.86, 1],
        contype=1 if collides else 0,
        conaffinity=1 if collides else 0,
    )
    world.add_light(
        name="seqreach_light", pos=[0, 0, 3], dir=[0, 0, -1], type=int(mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    )


def _add_task_elements(mj_spec: mujoco.MjSpec, spec: ArmSpec) -> None:
    if spec.fixed_base_joint is not None:
        fix_free_joint(mj_spec, spec.fixed_base_joint)
    add_floor_and_light(mj_spec, collides=spec.floor_contacts)
    if spec.ee_body is not None:
        mj_spec.body(spec.ee_body).add_site(name=EE_SITE_NAME, size=[0.01, 0.01, 0.01])
    for body1, body2 in spec.contact_excludes:
        mj_spec.add_exclude(bodyname1=body1, bodyname2=body2)
    for body in mj_spec.bodies:
        body.gravcomp = 1.0


def _named_id(model: mujoco.MjModel, kind: str, name: str, spec: ArmSpec) -> int:
    try:
        return getattr(model, kind)(name).id
    except KeyError:
        raise ModelCompileError(
            f"arm {spec.name!r}: the model {spec.menagerie!r}/{spec.entry!r} from {_where()} has no {kind} {name!r}, "
            "which the arm table names (is that copy of the model another version?)"
        ) from None


def _index_model(spec: ArmSpec, model: mujoco.MjModel) -> ArmModel:
    joint_ids = [_named_id(model, "joint", name, spec) for name in spec.joints]
    actuator_ids = []
    for name, jid in zip(spec.joints, joint_ids, strict=True):
        matches = [
            a
            for a in range(model.nu)
            if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)
            and int(model.actuator_trnid[a, 0]) == jid
        ]
        if len(matches) != 1:
            raise ModelCompileError(
                f"arm {spec.name!r}: joint {name!r} needs exactly one actuator, found {len(matches)}"
            )
        actuator_ids.append(matches[0])
    actuator_ids = np.asarray(actuator_ids)

    ee_site_id = _named_id(model, "site", spec.ee_site or EE_SITE_NAME, spec)

    data = mujoco.MjData(model)
    if spec.home_key is not None:
        mujoco.mj_resetDataKeyframe(model, data, _named_id(model, "key", spec.home_key, spec))
    qpos_adr = model.jnt_qposadr[joint_ids].copy()
    if spec.home_qpos is not None:
        data.qpos[qpos_adr] = spec.home_qpos
    home_ctrl = data.ctrl.copy()
    home_ctrl[actuator_ids] = data.qpos[qpos_adr]

    ctrl_limited = model.actuator_ctrllimited[actuator_ids].astype(bool)
    ctrl_range = model.actuator_ctrlrange[actuator_ids]
    jnt_limited = model.jnt_limited[joint_ids].astype(bool)
    jnt_range = model.jnt_range[joint_ids]
    return ArmModel(
        spec=spec,
        model=model,
        qpos_adr=qpos_adr,
        dof_adr=model.jnt_dofadr[joint_ids].copy(),
        actuator_ids=actuator_ids,
        ee_site_id=ee_site_id,
        home_qpos=data.qpos.copy(),
        home_ctrl=home_ctrl,
        ctrl_low=np.where(ctrl_limited, ctrl_range[:, 0], -np.inf),
        ctrl_high=np.where(ctrl_limited, ctrl_range[:, 1], np.inf),
        joint_low=np.where(jnt_limited, jnt_range[:, 0], -np.inf),
        joint_high=np.where(jnt_limited, jnt_range[:, 1], np.inf),
    )


@functools.cache
def load_arm_model(arm: str) -> ArmModel:
    """The compiled task model of ``arm``, built once per process and then shared."""
    spec = get_arm(arm)
    mj_spec = _load_menagerie_spec(spec)
    try:
        _add_task_elements(mj_spec, spec)
    except (KeyError, ValueError, AttributeError) as exc:  # e.g. the ee_body or an excluded body is missing
        raise ModelCompileError(
            f"arm {spec.name!r}: cannot add the task elements to {spec.menagerie!r} ({_where()}): {exc}"
        ) from exc
    return _index_model(spec, _compile(mj_spec, spec))


@dataclass(frozen=True)
class BaseModel:
    """A mobile body's compiled model, its free joint and its standing pose.

    Attributes:
        spec: The body's base-table spec.
        model: The compiled model (floor drawn, not colliding; gravity compensated).
        free_qpos_adr: Address of the free joint's 7 qpos entries (position, quaternion).
        free_dof_adr: Address of its 6 dofs.
        stand_qpos: Full standing ``qpos`` (the base at the origin, facing +x).
        stand_ctrl: Actuator commands that hold the standing pose.
    """

    spec: object
    model: mujoco.MjModel
    free_qpos_adr: int
    free_dof_adr: int
    stand_qpos: np.ndarray
    stand_ctrl: np.ndarray


@functools.cache
def load_base_model(name: str) -> BaseModel:
    """The compiled model of base ``name`` (see :mod:`seqreach_gym.bases`), built once per process."""

    spec = get_base(name)
    mj_spec = _load_menagerie_spec(spec)
    add_floor_and_light(mj_spec, collides=False)
    if spec.arm is not None:  # the end-effector site of the arm this body reaches with, as its arm task has it
        arm = get_arm(spec.arm)
        if arm.ee_body is not None:
            mj_spec.body(arm.ee_body).add_site(name=EE_SITE_NAME, size=[0.01, 0.01, 0.01])
    for body in mj_spec.bodies:
        body.gravcomp = 1.0
    model = _compile(mj_spec, spec)
    free = [j for j in range(model.njnt) if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)]
    if len(free) != 1:
        raise ModelCompileError(f"base {name!r}: needs exactly one free joint, found {len(free)}")
    data = mujoco.MjData(model)
    if spec.stand_key is not None:
        mujoco.mj_resetDataKeyframe(model, data, _named_id(model, "key", spec.stand_key, spec))
    for joint, angle in spec.stand_joints:
        data.qpos[model.jnt_qposadr[_named_id(model, "joint", joint, spec)]] = angle
    adr = int(model.jnt_qposadr[free[0]])
    data.qpos[adr : adr + 2] = 0.0
    data.qpos[adr + 3 : adr + 7] = (1.0, 0.0, 0.0, 0.0)
    ctrl = np.zeros(model.nu)
    for a in range(model.nu):  # position servos hold their joint; torque motors get no command
        if int(model.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_AFFINE) and int(
            model.actuator_trntype[a]
        ) == int(mujoco.mjtTrn.mjTRN_JOINT):
            ctrl[a] = data.qpos[model.jnt_qposadr[model.actuator_trnid[a, 0]]]
    return BaseModel(spec, model, adr, int(model.jnt_dofadr[free[0]]), data.qpos.copy(), ctrl)
