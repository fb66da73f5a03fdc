"""Either hand: per-side data mirrored from the URDF, capsules that enclose every mesh
vertex, collision roles from the kinematic tree, and honest left-hand verdicts."""

import json

import numpy as np
import pinocchio as pin
import pytest

from casadi_reachgrasp import ExactTarget, ReachProblem, solve
from casadi_reachgrasp.model.capsules import fit_capsule, fit_robot_capsules, segment_points
from casadi_reachgrasp.model.robot import load_robot
from casadi_reachgrasp.reach.parameters import MotionWeights


def outside(points, a, b, r):
    """How far each point lies outside the capsule a–b of radius r [m]."""
    ab = b - a
    s = np.clip(((points - a) @ ab) / max(ab @ ab, 1e-18), 0.0, 1.0)
    return np.linalg.norm(points - (a + s[:, None] * ab), axis=1) - r


def test_a_fitted_capsule_encloses_random_point_clouds():
    rng = np.random.default_rng(3)
    for _ in range(100):
        points = rng.normal(size=(40, 3)) * rng.uniform(0.005, 0.2, 3) + rng.uniform(-1, 1, 3)
        a, b, r = fit_capsule(points)
        assert outside(points, a, b, r).max() <= 1e-12


@pytest.mark.parametrize("side", ["right", "left"])
def test_robot_capsules_enclose_every_vertex_of_their_links(side):
    robot = load_robot("g1_with_hands", active_hand=side)
    segments = segment_points(robot)
    assert {f"{s}_{part}" for s in ("right", "left")
            for part in ("palm", "fingers", "thumb", "forearm", "upper_arm")} <= set(segments)
    for capsule in fit_robot_capsules(robot):
        frame, points = segments[capsule.name]
        assert capsule.frame == frame
        assert outside(points, capsule.a, capsule.b, capsule.radius).max() <= 1e-9, capsule.name


def test_the_left_hand_is_the_right_ones_mirror_image():
    right, left = (load_robot("g1_with_hands", active_hand=s) for s in ("right", "left"))
    np.testing.assert_allclose(left.grasp_center, right.grasp_center * [1, -1, 1])
    np.testing.assert_allclose(left.approach_axis, -right.approach_axis)
    # The grasp centres, placed on each palm at the standing posture, mirror through y = 0.
    ends = []
    for robot in (right, left):
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, robot.to_pinocchio(robot.q_default))
        ends.append(data.oMf[robot.model.getFrameId(robot.hand_frame)].translation)
    np.testing.assert_allclose(ends[1], ends[0] * [1, -1, 1], atol=1e-3)


@pytest.mark.parametrize("side, other", [("right", "left"), ("left", "right")])
def test_collision_roles_come_from_the_kinematic_tree(side, other):
    robot = load_robot("g1_with_hands", active_hand=side)
    roles = robot.segment_roles({c.name: c.frame for c in fit_robot_capsules(robot)})
    assert {n for n, r in roles.items() if r == "hand"} == {f"{side}_palm", f"{side}_fingers",
                                                            f"{side}_thumb"}
    assert {n for n, r in roles.items() if r == "arm"} == {f"{side}_forearm", f"{side}_upper_arm"}
    assert {n for n, r in roles.items() if r == "other_arm"} == {
        f"{other}_{p}" for p in ("palm", "fingers", "thumb", "forearm", "upper_arm")}
    assert {"torso", "pelvis", "left_thigh", "right_thigh"} <= {n for n, r in roles.items() if r == "body"}
    assert all(n.startswith(side) for n in robot.hand_links() if "hand" in n)


def left_hand_stick_problem(target):
    problem = ReachProblem("g1_with_hands", hand="left", steps=60, attractors=8)
    stick = problem.add_arrangement("cylinder", (0.38, 0.0, 0.52))
    MotionWeights().add_motion_costs(problem)
    problem.add_cost(ExactTarget(position=tuple(target), axis=tuple(stick.axis), weight=1e5))
    return problem


@pytest.mark.slow
def test_a_left_hand_target_inside_the_table_top_is_not_converged():
    """Once the left arm had no collision pairs and this reported converged, 19 mm deep."""
    graph = left_hand_stick_problem((0.34, 0.10, 0.40)).build()  # 2 cm below the table top
    pairs = graph.collision.pair_names()
    assert any(p.startswith("left_fingers-table") for p in pairs)
    assert any(p.startswith("left_thumb-table") for p in pairs)
    solution = solve(graph, "rprop")
    assert not solution.converged
    assert "out of reach" in solution.reason or "penetrate" in solution.reason


@pytest.mark.slow
def test_the_left_hand_reaches_the_stick():
    graph = left_hand_stick_problem((0.38, 0.0, 0.52)).build()
    solution = solve(graph, "rprop")
    assert solution.converged, solution.reason
    assert solution.hand[1, -1] == pytest.approx(0.0, abs=0.01)


def test_talos_capsules_cover_its_gripper_and_enclose_every_vertex():
    robot = load_robot("talos")
    segments = segment_points(robot)
    capsules = fit_robot_capsules(robot)
    for name, (frame, points) in segments.items():  # each vertex inside one of its capsules
        pieces = [c for c in capsules if c.name == name or c.name.rsplit("_", 1)[0] == name]
        assert len(pieces) == robot.capsule_pieces(name) and {c.frame for c in pieces} == {frame}
        gap = np.min([outside(points, c.a, c.b, c.radius) for c in pieces], axis=0)
        assert gap.max() <= 1e-9, name
    covered = {link for links in robot.capsule_segments().values() for link in links}
    geom = pin.buildGeomFromUrdf(robot.full_model, str(robot.urdf_path), pin.COLLISION,
                                 package_dirs=robot.package_dirs)
    with_geometry = {robot.full_model.frames[g.parentFrame].name for g in geom.geometryObjects}
    hand = robot.hand_links() & with_geometry
    assert {"gripper_right_fingertip_1_link", "gripper_right_fingertip_3_link"} <= hand
    assert hand <= covered  # every gripper link with collision geometry is in a capsule
    roles = robot.segment_roles({c.name: c.frame for c in capsules})
    assert {n for n, r in roles.items() if r == "hand"} == {
        "right_gripper", "right_double_finger_0", "right_double_finger_1", "right_double_finger_2",
        "right_single_finger_0", "right_single_finger_1", "right_wrist"}
    assert roles["right_forearm"] == "arm" and roles["left_forearm"] == "other_arm"
    assert roles["torso"] == "body"


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["rprop", "ipopt"])
@pytest.mark.parametrize("hand, y", [("right", -0.2), ("left", 0.2)])
def test_talos_grasps_the_stick_on_a_table_and_passes_check(capsys, tmp_path, hand, y, solver):
    from casadi_reachgrasp.apps.cli import main

    csv = tmp_path / "talos.csv"
    code = main(["solve", "cylinder_table", "--solver", solver, "--set", "robot=talos", "--set", f"hand={hand}",
                 "--set", "stick_x=0.45", "--set", f"stick_y={y}", "--set", "stick_z=0.85",
                 "--csv", str(csv), "--check", "--quiet"])
    out = capsys.readouterr().out
    if solver == "ipopt" and hand == "right":
        # Since the accelerations are priced (issue 44) IPOPT ends this reach with a finger's
        # capsule in the table: an honest refusal, with the best iterate exported (limits).
        assert code == 1 and "NOT converged" in out and "penetrate" in out, out
        return
    assert code == 0, out
    assert "converged after" in out and "NOT converged" not in out
    # What the solve took, as the sidecar records it.
    stats = json.loads(csv.with_suffix(".json").read_text())["solver_stats"]
    assert f": {stats['rollouts']} rollouts, {stats['gradients']} gradients (build" in out
    assert stats["rollouts"] >= stats["gradients"] >= 1
    assert f"SKIP grasp: no evaluator for this hand (talos, {hand})" in out
    assert "PASS collisions" in out and "PASS robot" in out
