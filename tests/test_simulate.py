"""The motion executed on the whole robot in MuJoCo (``reachgrasp simulate``).

The known good motion is the basket's placement 1 as the package solves it; the motions
that must fail are it, edited: driven down through the table, or ending 5 cm short of
the handle."""
import json
import shutil

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from conftest import random_configurations
from test_user_robot import ROMEO

from casadi_reachgrasp.apps.cli import main
from casadi_reachgrasp.io.export import trajectory_table, write_solution
from casadi_reachgrasp.io.exported import read_exported
from casadi_reachgrasp.model.robot import load_robot
from casadi_reachgrasp.sim.execute import Continuation
from casadi_reachgrasp.sim.report import simulate
from casadi_reachgrasp.sim.world import build_world, new_data, set_robot_state


def test_mujoco_kinematics_are_pinocchio_s(g1):
    """MuJoCo's robot, compiled from the URDF with a free root, puts every link where
    Pinocchio does, at random postures and base poses."""
    world = build_world(g1, [], None, {}, np.array([0, 0, 0.75, 1, 0, 0, 0]))
    data, d = g1.full_model.createData(), new_data(world)
    for q in random_configurations(g1, 5, seed=3):
        R = pin.rpy.rpyToMatrix(*q[3:6])
        x, y, z, w = pin.Quaternion(R).coeffs()
        set_robot_state(world, d, np.array([*q[:3], w, x, y, z]), dict(zip(g1.joint_names, q[6:])))
        mujoco.mj_kinematics(world.model, d)
        q_full = pin.neutral(g1.full_model)
        q_full[:7] = g1.to_pinocchio(q)[:7]
        for name in g1.joint_names:
            q_full[g1.full_model.joints[g1.full_model.getJointId(name)].idx_q] = q[g1.joint_index(name)]
        pin.framesForwardKinematics(g1.full_model, data, q_full)
        for link in ("right_hand_palm_link", "left_ankle_roll_link", "torso_link", "left_wrist_yaw_link"):
            b = world.model.body(link).id
            M = data.oMf[g1.full_model.getFrameId(link)]
            assert np.allclose(d.xpos[b], M.translation, atol=1e-9)
            assert np.allclose(d.xmat[b].reshape(3, 3), M.rotation, atol=1e-9)


def test_every_joint_has_a_motor_limited_to_the_urdf_effort(g1):
    world = build_world(g1, [], None, {}, np.array([0, 0, 0.75, 1, 0, 0, 0]))
    m = world.model
    assert len(world.joint_names) == 43 and m.nu == 43  # the G1 with its Dex3 hands
    assert m.body_jntadr[world.root_body] >= 0 and m.jnt_type[m.body_jntadr[world.root_body]] == 0  # free
    knee = world.joint_names.index("left_knee_joint")
    finger = world.joint_names.index("right_hand_index_0_joint")
    assert tuple(m.actuator_forcerange[knee]) == (-139.0, 139.0)
    assert tuple(m.actuator_forcerange[finger]) == (-1.4, 1.4)


@pytest.mark.parametrize("content", [None, "t,base_x\n1,nan\n"])
def test_a_missing_or_corrupt_csv_is_one_line_and_exit_2(tmp_path, capsys, content):
    path = tmp_path / "motion.csv"
    if content is not None:
        path.write_text(content)
        shutil.copy(tmp_path / "motion.csv", tmp_path / "other.csv")
        (tmp_path / "motion.json").write_text('{"robot": "g1_with_hands", "dt_s": 0.02}')
    assert main(["simulate", str(path), "--json", str(tmp_path / "out.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and str(path) in err[0]
    assert not (tmp_path / "out.json").exists()


@pytest.fixture(scope="module")
def basket_motion(tmp_path_factory):
    """The basket's placement 1, solved by the package and exported."""
    from casadi_reachgrasp import solve
    from casadi_reachgrasp.apps.problem_files import load_problem_module

    graph = load_problem_module("basket").make_problem(placement=1).build()
    solution = solve(graph, "rprop")
    assert solution.converged
    path, _ = write_solution(tmp_path_factory.mktemp("basket") / "placement1.csv", solution, graph, "basket")
    return path


def edited(path, out, shift_m, steps: int = 25, without: str | None = None):
    """The motion at ``path`` continued by the whole-body controller: the hand moved by
    ``shift_m`` [m] in ``steps`` more rows, written to ``out`` with its sidecar; ``without``
    takes that object out of the scene."""
    meta, robot, Q, dt = read_exported(path)
    if without:
        meta["objects"] = [o for o in meta["objects"] if o["name"] != without]
        meta["target_object"] = None
    extra = Continuation(robot, Q[:, 0], len(meta["attractor_rows"])).moved(Q[:, -1], np.asarray(shift_m), steps)
    Q = np.column_stack([Q, extra])
    data = robot.model.createData()
    hand = []
    for q in Q.T:
        pin.framesForwardKinematics(robot.model, data, robot.to_pinocchio(q))
        hand.append(data.oMf[robot.model.getFrameId(robot.hand_frame)].translation)
    hand = np.column_stack([np.array(hand).T, np.zeros((len(meta["attractor_rows"]) - 3, Q.shape[1]))])
    out.write_text(trajectory_table(robot.names, dt, Q, hand))
    meta["steps"] = Q.shape[1] - 1
    out.with_suffix(".json").write_text(json.dumps(meta))
    return out


@pytest.mark.slow
def test_a_known_good_motion_executes(basket_motion, tmp_path, capsys):
    report = tmp_path / "report.json"
    assert main(["simulate", str(basket_motion), "--json", str(report)]) == 0
    assert "SUCCESS" in capsys.readouterr().out
    result = json.loads(report.read_text())
    for key in ("success", "standing", "base_tilt_max_deg", "hand_error_max_m", "unplanned_contacts",
                "object_lift_m", "object_held"):
        assert key in result
    assert result["success"] and result["standing"] and result["object_held"]
    assert result["base_tilt_max_deg"] <= 5 and result["unplanned_contacts"] == []
    assert result["object_lift_m"] >= 0.05
    assert result["hand_error_max_m"] < 0.03 and result["feet_slip_max_m"] < 0.02
    assert [p["phase"] for p in result["phases"]] == ["settle", "follow", "approach", "close", "lift", "hold"]


@pytest.mark.slow
def test_a_hand_driven_through_the_table_reports_that_contact(basket_motion, tmp_path, capsys):
    # The basket taken away, the hand 25 cm down from its grasp, through the table's top.
    path = edited(basket_motion, tmp_path / "through_table.csv", [0.0, 0.0, -0.25], steps=50, without="basket")
    result, _ = simulate(path)
    assert not result.success
    hits = [c for c in result.unplanned_contacts if c["object"] == "table"]
    assert hits and any("hand" in c["link"] or "wrist" in c["link"] for c in hits), result.unplanned_contacts
    assert any("unplanned contact" in r and "table" in r for r in result.reasons)
    assert main(["simulate", str(path)]) == 1
    out = capsys.readouterr().out
    assert "failed: unplanned contact" in out and "table" in out


@pytest.mark.slow
def test_a_hand_that_ends_5_cm_short_does_not_hold_the_object(basket_motion, tmp_path):
    meta, robot, Q, _ = read_exported(basket_motion)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.to_pinocchio(Q[:, -1]))
    approach = data.oMf[robot.model.getFrameId(robot.hand_frame)].rotation @ robot.approach_axis
    path = edited(basket_motion, tmp_path / "short.csv", -0.05 * approach, steps=10)
    result, _ = simulate(path)
    assert result.object_held is False and not result.success
    assert result.hand_to_object_m > 0.005
    assert any("not held" in r and "away from the basket" in r for r in result.reasons)


@pytest.mark.parametrize("name", ["g1_with_hands", "talos", "romeo"])
def test_standing_still_with_nothing_to_grasp_is_the_reach_alone(tmp_path, name):
    """No object: the grasp phases are skipped, and a robot that stands still succeeds. Talos:
    its grippers' hulls touch its wrists, neighbours the simulation leaves out. Romeo, a user's
    robot (test_user_robot's spec): Collada meshes, and hand joints without an effort limit."""
    robot = load_robot(name, spec=ROMEO) if name == "romeo" else load_robot(name)
    Q = np.repeat(robot.q_default[:, None], 26, axis=1)
    (tmp_path / "still.csv").write_text(trajectory_table(robot.names, 0.02, Q, np.zeros((6, 26))))
    (tmp_path / "still.json").write_text(json.dumps({
        "robot": name, "robot_source": robot.source, "robot_spec": robot.spec.to_dict(), "dt_s": 0.02,
        "steps": 25}))
    result, _ = simulate(tmp_path / "still.csv")
    assert result.success and not result.grasp and result.object_held is None
    assert [p["phase"] for p in result.phases] == ["settle", "follow", "hold"]
    assert result.base_tilt_max_deg < 1 and result.feet_slip_max_m < 0.002
    assert result.joint_error_max_rad < 0.02
