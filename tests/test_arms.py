import mujoco
import numpy as np
import pytest

from seqreach_gym import ARMS, SOURCE_ARMS, get_arm, load_arm_model
from seqreach_gym.errors import UnknownArmError
from seqreach_gym.workspace import TargetSampler


def test_source_arms_are_the_papers_six():
    assert SOURCE_ARMS == ("panda", "kinova_gen3", "sawyer", "kuka_iiwa_14", "ur10e", "franka_fr3")
    assert len(ARMS) == 20 and ARMS["g1_right_arm"].group == "humanoid"


def test_unknown_arm_lists_known_arms():
    with pytest.raises(UnknownArmError, match="known arms: panda, kinova_gen3"):
        get_arm("pandaa")


@pytest.mark.parametrize("arm", list(ARMS))
def test_spec_matches_model(arm):
    spec = get_arm(arm)
    am = load_arm_model(arm)
    model = am.model
    assert am is load_arm_model(arm), "models are loaded once per process"
    for name, actuator in zip(spec.joints, am.actuator_ids, strict=True):
        joint = model.joint(name)
        assert int(model.jnt_type[joint.id]) == int(mujoco.mjtJoint.mjJNT_HINGE)
        # a position servo: fixed gain kp and bias -kp * qpos
        assert int(model.actuator_gaintype[actuator]) == int(mujoco.mjtGain.mjGAIN_FIXED)
        assert int(model.actuator_biastype[actuator]) == int(mujoco.mjtBias.mjBIAS_AFFINE)
        assert model.actuator_biasprm[actuator, 1] == pytest.approx(-model.actuator_gainprm[actuator, 0])
    if spec.home_key is not None:
        assert model.key(spec.home_key).id >= 0
    home = am.home_qpos[am.qpos_adr]
    assert np.all(home >= am.joint_low - 1e-9) and np.all(home <= am.joint_high + 1e-9)

    data = mujoco.MjData(model)
    data.qpos[:] = am.home_qpos
    mujoco.mj_forward(model, data)
    assert data.ncon == 0, "home must be free of contacts (add contact_excludes for permanent ones)"

    targets = TargetSampler(am).sample(np.random.default_rng(0), 4, data.site_xpos[am.ee_site_id])
    assert targets.shape == (4, 3) and np.all(targets[:, 2] >= 0.05)
