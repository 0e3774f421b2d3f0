"""The URDF, read by Pinocchio and by yourdfpy, is the controller's robot: the same
joints and limits, the same mass, and the same forward kinematics at random
configurations (within 1e-6)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from gateway.robot import BY_JOINT, HOME, mjcf
from gateway.robot.parts import Tool
from gateway.robot.urdf import FrameTree, urdf
from schemas import JOINT_NAMES

CHAIN = [
    "shank", "thigh", "torso_link", "chest", "neck", "head",
    *(f"{s}_{b}" for s in ("left", "right") for b in (
        "shoulder_pitch", "shoulder_roll", "upper_arm", "forearm", "wrist_yaw",
        "wrist_pitch", "flange")),
]  # fmt: skip
FRAMES = ["torso", "left_ft", "right_ft", "left_tcp", "right_tcp", "left_eye", "right_eye"]
#: on the base, which the controller's model has not: checked against MuJoCo's model
BASE_FRAMES = ["imu_chassis_link", "laser_forward_link", "laser_back_link"]


def controller_model(tools: tuple[Tool, Tool]) -> pin.Model:
    """What the controller's Kinematics loads: the 20 joints, tools rigid, base fixed."""
    import tempfile

    with tempfile.NamedTemporaryFile("w", suffix=".xml", delete=False) as f:
        f.write(mjcf(tools=tools, rigid=True))
    try:
        return pin.buildModelFromMJCF(f.name)
    finally:
        Path(f.name).unlink()


def placement(model: pin.Model, data: pin.Data, name: str) -> np.ndarray:
    return np.asarray(data.oMf[model.getFrameId(name)].homogeneous)


@pytest.mark.parametrize("tools", [("hand", "hand"), ("gripper", "gripper"), ("hand", "gripper")])
def test_urdf_is_the_controllers_robot(tools: tuple[Tool, Tool], tmp_path: Path) -> None:
    tree = FrameTree(tools)
    text = urdf(tree=tree)
    path = tmp_path / "robot.urdf"
    path.write_text(text)
    ref = controller_model(tools)
    ref_data = ref.createData()
    mine = pin.buildModelFromXML(text)
    mine_data = mine.createData()
    yd = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)

    # joints: the 20 exactly as the document names them; the tools' prefixed, all unique
    movable = [j.name for j in tree.movable]
    assert len(set(movable)) == len(movable)
    assert [n for n in movable if n in JOINT_NAMES] == list(JOINT_NAMES)
    others = [n for n in movable if n not in JOINT_NAMES]
    assert others and all(n.startswith(("left_", "right_")) for n in others)
    assert set(yd.joint_names) >= set(movable)
    for n in JOINT_NAMES:  # limits: the description's
        jid = mine.getJointId(n)
        i, v = mine.idx_qs[jid], mine.idx_vs[jid]
        lk = BY_JOINT[n]
        assert (mine.lowerPositionLimit[i], mine.upperPositionLimit[i]) == pytest.approx(lk.range)
        assert mine.velocityLimit[v] == pytest.approx(lk.velocity)
        assert mine.effortLimit[v] == pytest.approx(lk.effort)
    # inertias: the same total mass and, at home, the same centre of mass
    assert pin.computeTotalMass(mine) == pytest.approx(pin.computeTotalMass(ref), rel=1e-9)

    rng = np.random.default_rng(7)
    for k in range(20):
        q_named = {n: (HOME[n] if k == 0 else rng.uniform(*BY_JOINT[n].range)) for n in JOINT_NAMES}
        q_ref = pin.neutral(ref)
        for n, x in q_named.items():
            q_ref[ref.idx_qs[ref.getJointId(n)]] = x
        q_mine = pin.neutral(mine)
        for n, x in q_named.items():
            q_mine[mine.idx_qs[mine.getJointId(n)]] = x
        pin.framesForwardKinematics(ref, ref_data, q_ref)
        pin.framesForwardKinematics(mine, mine_data, q_mine)
        yd.update_cfg({n: q_named.get(n, 0.0) for n in yd.actuated_joint_names})
        if k == 0:
            assert pin.centerOfMass(mine, mine_data, q_mine) == pytest.approx(
                pin.centerOfMass(ref, ref_data, q_ref), abs=1e-9
            )
        for name in [*CHAIN, *FRAMES]:
            want = placement(ref, ref_data, name)
            assert np.allclose(placement(mine, mine_data, name), want, atol=1e-6), name
            got = yd.get_transform(frame_to=name, frame_from="base_footprint")
            assert np.allclose(got, want, atol=1e-6), name
    sim = mujoco.MjModel.from_xml_string(mjcf(tools=tools))
    sd = mujoco.MjData(sim)
    mujoco.mj_kinematics(sim, sd)
    for name in BASE_FRAMES:
        s_id = mujoco.mj_name2id(sim, mujoco.mjtObj.mjOBJ_SITE, name)
        want = np.eye(4)
        want[:3, :3] = sd.site_xmat[s_id].reshape(3, 3)
        want[:3, 3] = sd.site_xpos[s_id]
        assert np.allclose(placement(mine, mine_data, name), want, atol=1e-6), name
        got = yd.get_transform(frame_to=name, frame_from="base_footprint")
        assert np.allclose(got, want, atol=1e-6), name


def test_frame_tree_transforms_match_pinocchio() -> None:
    """What tf publishes (each joint's transform) chains up to the same placements."""
    tree = FrameTree()
    mine = pin.buildModelFromXML(urdf(tree=tree))
    data = mine.createData()
    rng = np.random.default_rng(3)
    q = {n: rng.uniform(*BY_JOINT[n].range) for n in JOINT_NAMES}
    qv = pin.neutral(mine)
    for n, x in q.items():
        qv[mine.idx_qs[mine.getJointId(n)]] = x
    pin.framesForwardKinematics(mine, data, qv)
    world: dict[str, pin.SE3] = {"base_footprint": pin.SE3.Identity()}
    for j in tree.joints:  # parents come before children
        t, xyzw = tree.transform(j, q.get(j.name, 0.0))
        rot = pin.Quaternion(xyzw[3], xyzw[0], xyzw[1], xyzw[2]).toRotationMatrix()
        world[j.child] = world[j.parent] * pin.SE3(rot, t)
    for name in [*CHAIN, *FRAMES, *BASE_FRAMES]:
        assert np.allclose(
            world[name].homogeneous, data.oMf[mine.getFrameId(name)].homogeneous, atol=1e-9
        ), name
