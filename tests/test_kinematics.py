"""The CasADi kinematic tree against Pinocchio, the reference."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from conftest import random_configurations

from casadi_reachgrasp.exceptions import UnknownNameError
from casadi_reachgrasp.model.kinematics import KinematicTree
from casadi_reachgrasp.model.robot import load_robot

TOL = 1e-9
ROBOTS = ["g1_with_hands", "talos"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot_and_tree(request):
    robot = load_robot(request.param)
    return robot, KinematicTree(robot)


def base_velocity_map(q):
    """d(v_pin)/d(q̇_ours) for the base: v_lin = Rᵀ ṗ, ω_local = Rᵀ E(rpy) rpẏ."""
    R = pin.rpy.rpyToMatrix(*q[3:6])
    E = pin.rpy.computeRpyJacobian(q[3:6], pin.WORLD)
    T = np.zeros((6, 6))
    T[:3, :3] = R.T
    T[3:, 3:] = R.T @ E
    return T


def test_all_frame_poses_match_pinocchio(robot_and_tree):
    robot, tree = robot_and_tree
    frames = robot.frame_names
    poses = [tree.frame_pose_expr(f) for f in frames]
    fk_all = ca.Function("fk_all", [tree.q], [ca.horzcat(*[p for p, _ in poses]),
                                             ca.horzcat(*[R for _, R in poses])])
    data = robot.model.createData()
    for q in random_configurations(robot, 10, seed=1):
        pin.framesForwardKinematics(robot.model, data, robot.to_pinocchio(q))
        P, R = (np.array(v) for v in fk_all(q))
        for i, f in enumerate(frames):
            ref = data.oMf[robot.model.getFrameId(f)]
            np.testing.assert_allclose(P[:, i], ref.translation, atol=TOL, rtol=0, err_msg=f)
            np.testing.assert_allclose(R[:, 3 * i:3 * i + 3], ref.rotation, atol=TOL, rtol=0, err_msg=f)


def test_frame_jacobians_match_pinocchio(robot_and_tree):
    robot, tree = robot_and_tree
    frames = [robot.hand_frame, *robot.feet_frames, *robot.spec.hand_frames.values()]
    data = robot.model.createData()
    for q in random_configurations(robot, 10, seed=2):
        q_pin = robot.to_pinocchio(q)
        pin.computeJointJacobians(robot.model, data, q_pin)
        pin.framesForwardKinematics(robot.model, data, q_pin)
        T = base_velocity_map(q)
        for f in frames:
            J = np.array(tree.frame_jacobian(f)(q))
            J_pin = pin.getFrameJacobian(robot.model, data, robot.model.getFrameId(f),
                                         pin.LOCAL_WORLD_ALIGNED)
            J_ref = np.hstack([J_pin[:, :6] @ T, J_pin[:, 6:]])
            np.testing.assert_allclose(J, J_ref, atol=TOL, rtol=0, err_msg=f)


def test_centre_of_mass_matches_pinocchio(robot_and_tree):
    robot, tree = robot_and_tree
    data = robot.model.createData()
    for q in random_configurations(robot, 10, seed=3):
        c_ref = pin.centerOfMass(robot.model, data, robot.to_pinocchio(q))
        np.testing.assert_allclose(np.array(tree.com()(q)).ravel(), c_ref, atol=TOL, rtol=0)


def test_locked_fingers_keep_the_full_models_mass_and_palm(robot_and_tree):
    """Locking the fingers merges their inertia into the palm and moves no frame."""
    robot, tree = robot_and_tree
    full, data_full = robot.full_model, robot.full_model.createData()
    q = robot.q_default
    q_full = pin.neutral(full)
    q_full[:7] = robot.to_pinocchio(q)[:7]
    for name in robot.joint_names:
        q_full[full.joints[full.getJointId(name)].idx_q] = q[robot.joint_index(name)]
    for name in robot.locked_joint_names:
        j = full.joints[full.getJointId(name)]
        q_full[j.idx_q] = np.clip(robot.spec.preshape.get(name, 0.0),
                                  full.lowerPositionLimit[j.idx_q], full.upperPositionLimit[j.idx_q])
    pin.framesForwardKinematics(full, data_full, q_full)
    p, R = tree.frame_pose(robot.palm_frame)(q)
    ref = data_full.oMf[full.getFrameId(robot.palm_frame)]
    np.testing.assert_allclose(np.array(p).ravel(), ref.translation, atol=TOL)
    np.testing.assert_allclose(np.array(tree.com()(q)).ravel(),
                               pin.centerOfMass(full, data_full, q_full), atol=TOL)


def test_task_jacobians_match_central_differences(g1, g1_tree):
    """The polar-angle task's AD Jacobian against central differences."""
    polar = g1_tree.polar_axis_task(g1.hand_frame, g1.grasp_axis, np.eye(3)[[2, 1, 0]])
    J_fn = ca.Function("J", [g1_tree.q], [ca.jacobian(polar(g1_tree.q), g1_tree.q)])
    h = 1e-6
    for q in random_configurations(g1, 5, seed=4):
        J = np.array(J_fn(q))
        J_fd = np.column_stack([
            (np.array(polar(q + h * e)) - np.array(polar(q - h * e))).ravel() / (2 * h)
            for e in np.eye(g1.nq)])
        np.testing.assert_allclose(J, J_fd, atol=2 * np.sqrt(h) * 1e-2, rtol=1e-5)


def test_unknown_frame_lists_valid_frames(g1, g1_tree):
    with pytest.raises(UnknownNameError) as err:
        g1_tree.frame_pose("right_palm")
    message = str(err.value)
    assert 'frame "right_palm" not found' in message
    assert "right_hand_palm_link" in message


def test_unknown_robot_and_joint_list_valid_names(g1):
    with pytest.raises(UnknownNameError, match="g1_with_hands"):
        load_robot("g1_with_hand")
    with pytest.raises(UnknownNameError, match="right_elbow_joint"):
        g1.joint_index("right_elbow")


def test_pinocchio_configuration_round_trip(g1):
    for q in random_configurations(g1, 5, seed=5):
        np.testing.assert_allclose(g1.from_pinocchio(g1.to_pinocchio(q)), q, atol=1e-12)
