"""The Bullet grasp evaluator, map learning (a few evaluations) and map files."""

import gc
import json
import os
import xml.etree.ElementTree as ET
from functools import partial

import numpy as np
import pinocchio as pin
import pytest

from casadi_reachgrasp.exceptions import ProblemError
from casadi_reachgrasp.learn.evaluator import EvaluatorConfig, GraspEvaluator
from casadi_reachgrasp.learn.executors import available_cpus
from casadi_reachgrasp.learn.explorers import learn_rrt
from casadi_reachgrasp.learn.hand import hand_with_simplified_hulls, load_hand, simplified_hull
from casadi_reachgrasp.learn.replay import GraspReplay
from casadi_reachgrasp.scene.arrangements import arrangement
from casadi_reachgrasp.taskmaps.families import grasp_family
from casadi_reachgrasp.taskmaps.task_map import MapError, TaskMap, load_map

pytestmark = pytest.mark.bullet


@pytest.fixture(scope="module")
def stick_evaluator():
    evaluator = GraspEvaluator(arrangement("cylinder"), load_hand())
    yield evaluator
    evaluator.close()


def top_grasp(offset=(0.0, 0.0, 0.01)):
    """Power grasp from above: approach straight down, grasp axis along the stick (object y)."""
    approach, axis = np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0])
    R = np.column_stack([np.cross(approach, axis), approach, axis])
    from scipy.spatial.transform import Rotation

    return np.asarray(offset, float), Rotation.from_matrix(R).as_quat()


def test_power_grasp_at_the_centre_succeeds_and_10cm_off_fails(stick_evaluator):
    p, q = top_grasp()
    assert stick_evaluator.evaluate(p, q) > 0
    p_off, _ = top_grasp((0.10, 0.0, 0.01))
    assert stick_evaluator.evaluate(p_off, q) == 0.0


def test_simplified_hulls_stay_within_their_tolerance_and_the_reference_grasps_keep_outcomes(tmp_path):
    """The thinned hulls: a subset of each mesh's hull vertices, with every hull vertex
    within the tolerance of the thinned hull's facet planes, and far fewer of them. With
    them the centre grasp still holds and the grasp 10 cm off still fails."""
    import trimesh
    from scipy.spatial import ConvexHull

    hand, tolerance = load_hand(), 0.00025
    urdf = hand_with_simplified_hulls(hand, tolerance)
    assert hand_with_simplified_hulls(hand, tolerance) == urdf  # from the cache the second time
    def collision_meshes(path):
        return [m.get("filename") for c in ET.parse(path).iter("collision") for m in c.iter("mesh")]

    thinned, originals = collision_meshes(urdf), collision_meshes(hand.urdf_path)
    assert len(thinned) == len(originals) >= 7 and all(f.endswith(".stl") for f in thinned)
    for name, original in zip(thinned, originals):
        full = np.asarray(trimesh.load(original, force="mesh").vertices)
        hull = full[ConvexHull(full).vertices]
        kept = np.asarray(trimesh.load(name, force="mesh").vertices)
        assert len(kept) <= len(hull)
        assert np.abs(kept[:, None, :] - hull[None]).max(axis=2).min(axis=1).max() < 1e-6  # a subset
        planes = ConvexHull(kept).equations
        assert (hull @ planes[:, :3].T + planes[:, 3]).max(axis=1).max() <= tolerance + 1e-9
    counts = [len(simplified_hull(np.asarray(trimesh.load(f, force="mesh").vertices), tolerance))
              for f in originals]
    assert sum(counts) < 0.3 * sum(len(ConvexHull(np.asarray(trimesh.load(f, force="mesh").vertices)).vertices)
                                   for f in originals)
    evaluator = GraspEvaluator(arrangement("cylinder"), hand, EvaluatorConfig(hull_tolerance_m=tolerance))
    try:
        assert evaluator.evaluate(*top_grasp()) > 0
        assert evaluator.evaluate(*top_grasp((0.10, 0.0, 0.01))) == 0.0
    finally:
        evaluator.close()
    with pytest.raises(ProblemError, match="hull_tolerance_m"):
        EvaluatorConfig(hull_tolerance_m=float("nan"))


def test_same_grasp_gives_the_same_quality_twice(stick_evaluator):
    p, q = top_grasp((0.0, 0.05, 0.012))
    first = stick_evaluator.evaluate(p, q)
    other = stick_evaluator.evaluate(*top_grasp((0.1, 0.0, 0.0)))  # something in between
    assert stick_evaluator.evaluate(p, q) == first
    assert other == 0.0


@pytest.mark.slow
def test_a_grasp_scores_alike_first_or_after_others_on_a_compound_object():
    """The evaluator restores one saved world for every grasp. The basket is a compound
    body, whose cached contacts Bullet's restored state would keep: each quality must
    still equal that of a fresh evaluator's first evaluation."""
    from pathlib import Path

    from casadi_reachgrasp.maps import __file__ as maps_init

    task_map = load_map(Path(maps_init).parent / "basket_g1_with_hands_right.npz")
    picks = np.random.default_rng(1).choice(len(task_map), 16, replace=False)
    grasps = [(task_map.positions[i], task_map.quaternions[i]) for i in picks]
    hand = load_hand()
    one = GraspEvaluator(arrangement("basket"), hand)
    in_turn = [one.evaluate(p, q) for p, q in grasps]
    one.close()
    first = []
    for p, q in grasps:
        fresh = GraspEvaluator(arrangement("basket"), hand)
        first.append(fresh.evaluate(p, q))
        fresh.close()
    assert in_turn == first
    assert sum(q > 0 for q in first) >= 12  # map grasps: most hold


def test_perturbations_stay_within_their_bounds_in_the_hand_frame():
    from scipy.spatial.transform import Rotation

    from casadi_reachgrasp.learn.evaluator import Perturbations

    shake = Perturbations(samples=16)
    p, q = top_grasp()
    poses = shake.poses(p, q)
    assert len(poses) == 16
    R = Rotation.from_quat(q)
    for p_k, q_k in poses:
        assert np.abs(R.inv().apply(p_k - p)).max() <= shake.position_m + 1e-15
        assert np.degrees((R.inv() * Rotation.from_quat(q_k)).magnitude()) <= shake.angle_deg + 1e-9
    # The same offsets for every call: robustness is a function of the grasp.
    np.testing.assert_array_equal(poses[3][0], shake.poses(p, q)[3][0])
    assert np.abs(np.array([pk for pk, _ in poses]) - p).max() > 0.5 * shake.position_m


def test_robustness_of_a_firm_and_of_a_failing_grasp(stick_evaluator):
    from casadi_reachgrasp.learn.evaluator import Perturbations

    shake = Perturbations(samples=4)
    assert stick_evaluator.robustness(*top_grasp((0.0, 0.05, 0.012)), shake) == 1.0
    assert stick_evaluator.robustness(*top_grasp((0.0, 0.0, 0.15)), shake) == 0.0  # 15 cm above


def test_the_grasp_check_passes_a_pose_when_most_of_its_replays_hold():
    # Its own replay and 8 perturbed ones: 5 of 9 is a majority, whichever of them fail.
    replay = partial(GraspReplay, "stick", np.zeros(3), samples=8, position_m=0.002, angle_deg=2.0)
    assert replay(quality=0.0, robustness=7 / 8).passes  # the pose itself fails: 7 of 9
    assert replay(quality=0.0, robustness=5 / 8).passes
    assert replay(quality=0.75, robustness=4 / 8).passes
    assert not replay(quality=0.75, robustness=3 / 8).passes  # holds itself: 4 of 9
    assert not replay(quality=0.0, robustness=4 / 8).passes
    assert replay(quality=0.5, robustness=1.0).replays_held == 9


def test_scoring_a_map_stores_each_grasps_share_and_how(tmp_path):
    from casadi_reachgrasp.learn.evaluator import Perturbations
    from casadi_reachgrasp.learn.explorers import score_robustness

    learned = learn_rrt("cylinder", budget=6, workers=1, seed=5, quiet=True).task_map
    scored = score_robustness(learned, "cylinder", perturbations=Perturbations(samples=2), quiet=True)
    assert scored.robustness.shape == (len(learned),)
    assert set(scored.robustness) <= {0.0, 0.5, 1.0}
    assert scored.meta["robustness"]["samples"] == 2
    assert scored.meta["robustness"]["evaluations"] == 2 * len(learned)
    loaded = load_map(scored.save(tmp_path / "m.npz"))
    np.testing.assert_array_equal(loaded.robustness, scored.robustness)


def test_start_inside_object_or_table_scores_zero(stick_evaluator):
    p, q = top_grasp((0.0, 0.0, -0.04))  # the palm inside the stick
    assert stick_evaluator.evaluate(p, q) == 0.0
    p, q = top_grasp((0.0, 0.0, -0.09))  # below the table top
    assert stick_evaluator.evaluate(p, q) == 0.0
    assert stick_evaluator.evaluate(np.array([np.nan, 0, 0]), q) == 0.0


def test_bullet_hand_palm_frame_is_the_optimisers(g1, stick_evaluator):
    """Finger link frames relative to the palm: Bullet's extracted hand vs Pinocchio's G1."""
    ev = stick_evaluator
    palm_pos, palm_R = np.array([0.1, 0.2, 0.3]), np.eye(3)
    ev._reset(palm_pos, palm_R)
    full, data = g1.full_model, g1.full_model.createData()
    q = pin.neutral(full)
    for name, value in ev.hand.preshape.items():
        q[full.joints[full.getJointId(name)].idx_q] = value
    pin.framesForwardKinematics(full, data, q)
    oMpalm = data.oMf[full.getFrameId(ev.hand.palm_link)]
    pb = ev.pb
    for j, link in ev.links.items():
        state = pb.getLinkState(ev.hand_id, j, computeForwardKinematics=1, physicsClientId=ev.client)
        bullet_in_palm = np.asarray(state[4]) - palm_pos
        ref = oMpalm.actInv(data.oMf[full.getFrameId(link)]).translation
        np.testing.assert_allclose(bullet_in_palm, ref, atol=1e-6, err_msg=link)
    # ... and the map's hand frame is the optimiser's grasp centre in that palm.
    np.testing.assert_allclose(ev.hand.grasp_center, g1.spec.grasp_center)
    assert g1.hand_frame == f"{ev.hand.side}_grasp_center"


def test_rrt_is_the_same_for_one_and_two_workers():
    one = learn_rrt("cylinder", budget=10, workers=1, seed=5, quiet=True)
    two = learn_rrt("cylinder", budget=10, workers=2, seed=5, quiet=True)
    np.testing.assert_array_equal(one.task_map.positions, two.task_map.positions)
    np.testing.assert_array_equal(one.task_map.quality, two.task_map.quality)
    np.testing.assert_array_equal(one.task_map.parent, two.task_map.parent)
    assert one.evaluations == 10 and one.valid >= 2
    assert (one.task_map.parent[1:] >= 0).all() and one.task_map.parent[0] == -1


def test_frontier_exploration_steps_from_its_nodes_and_is_the_same_for_any_workers():
    from casadi_reachgrasp.learn.explorers import FRONTIER_STEP, learn_frontier

    one = learn_frontier("cylinder", budget=16, workers=1, seed=3, quiet=True)
    two = learn_frontier("cylinder", budget=16, workers=2, seed=3, quiet=True)
    np.testing.assert_array_equal(one.task_map.params, two.task_map.params)
    np.testing.assert_array_equal(one.task_map.parent, two.task_map.parent)
    m, fam = one.task_map, grasp_family(arrangement("cylinder"))
    assert one.evaluations == 16 and one.valid >= 4 and m.meta["method"] == "frontier"
    for k, parent in enumerate(m.parent):
        assert parent < k
        if parent >= 0:  # an extension: one step ε from its node
            assert fam.distance(m.params[parent], m.params[k]) == pytest.approx(m.meta["step"], rel=1e-6)
    assert m.meta["step"] == FRONTIER_STEP


def test_a_frontier_step_is_refused_where_most_of_its_nearest_tried_grasps_failed():
    from casadi_reachgrasp.learn.explorers import learn_frontier, likely_to_fail

    ok = np.array([False, True, True, False, False])  # the tried grasps: which held
    # Nearest first: a failure, then two valid grasps, then failures beyond.
    d = np.array([0.05, 0.06, 0.07, 0.30, 0.40])
    assert likely_to_fail(d, ok, 1)  # the nearest alone failed
    assert not likely_to_fail(d, ok, 3)  # outvoted by the two valid ones beside it
    assert likely_to_fail(d, ok, 5)  # three of five failed
    assert not likely_to_fail(np.array([0.30, 0.05, 0.06, 0.08, 0.50]), ok, 1)
    # Nearest to a candidate already picked (the last distance): not refused.
    assert not likely_to_fail(np.append(d, 0.01), ok, 3)
    assert likely_to_fail(np.array([0.05]), np.array([False]), 3)  # one tried grasp, failed
    # An exploration sample: refused only where the failures are near (within 2ε).
    assert likely_to_fail(d, ok, 5, within=0.2)
    assert not likely_to_fail(d + 0.15, ok, 5, within=0.2)  # the nearest 0.20 away: unexplored
    assert likely_to_fail(d + 0.149, ok, 5, within=0.2)
    with pytest.raises(ValueError, match="vote must be an integer ≥ 1"):
        learn_frontier("cylinder", budget=4, quiet=True, vote=0)


def test_grasp_family_poses_are_rotations_with_the_grasp_axis_along_the_curve():
    fam = grasp_family(arrangement("basket"))
    rng = np.random.default_rng(0)
    for _ in range(10):
        theta = fam.lower + rng.random(4) * fam.span
        theta[3] = 0.0
        p, R = fam.pose(theta)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        _, t, _ = fam.curve(theta[0])
        np.testing.assert_allclose(R[:, 2], t, atol=1e-12)


# -- map files ---------------------------------------------------------------
def small_map(n=4):
    rng = np.random.default_rng(0)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    meta = {"object": "cylinder", "hand": "g1_with_hands_right", "method": "rrt", "seed": 0,
            "evaluations": 10, "date": "2026-12-14"}
    return TaskMap(rng.normal(size=(n, 3)), q, rng.random(n), np.array([-1, 0, 1, 1][:n]), meta)


def test_map_round_trip(tmp_path):
    m = small_map()
    path = m.save(tmp_path / "m.npz")
    loaded = load_map(path)
    np.testing.assert_array_equal(loaded.positions, m.positions)
    assert loaded.meta == m.meta and loaded.hull_tolerance_m == 0.0  # no evaluator settings: the meshes


def write_raw(path, **arrays):
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("defect, message", [
    ("shape", "positions must have shape"),
    ("nan", "NaN"),
    ("quaternion", "not 1"),
    ("meta", "lacks ['meta']"),
    ("meta_keys", "meta lacks"),
    ("robustness", "robustness must be shares in [0, 1]"),
    ("robustness_shape", "robustness must hold one number per grasp"),
    ("hulls", "meta['evaluator']['hull_tolerance_m'] must be a number ≥ 0 [m]; got -0.001"),
])
def test_bad_map_files_give_clear_errors(tmp_path, defect, message):
    m = small_map()
    arrays = dict(positions=m.positions, quaternions=m.quaternions, quality=m.quality,
                  parent=m.parent, meta=np.array(json.dumps(m.meta)))
    if defect == "shape":
        arrays["positions"] = m.positions[:, :2]
    elif defect == "nan":
        arrays["positions"] = m.positions.copy()
        arrays["positions"][2, 1] = np.nan
    elif defect == "quaternion":
        arrays["quaternions"] = 2 * m.quaternions
    elif defect == "meta":
        del arrays["meta"]
    elif defect == "meta_keys":
        arrays["meta"] = np.array(json.dumps({"object": "cylinder"}))
    elif defect == "robustness":
        arrays["robustness"] = np.array([1.0, np.nan, 0.5, 0.0])
    elif defect == "robustness_shape":
        arrays["robustness"] = np.ones(3)
    elif defect == "hulls":
        arrays["meta"] = np.array(json.dumps({**m.meta, "evaluator": {"hull_tolerance_m": -0.001}}))
    path = write_raw(tmp_path / "bad.npz", **arrays)
    with pytest.raises(MapError) as err:
        load_map(path)
    assert message in str(err.value)


def test_not_a_map_file(tmp_path):
    import zipfile

    bad = tmp_path / "x.npz"
    bad.write_text("hello")
    with pytest.raises(MapError, match="is not a map file"):
        load_map(bad)
    with zipfile.ZipFile(bad, "w") as z:  # a zip archive, but not a map
        z.writestr("positions.npy", b"garbage")
    with pytest.raises(MapError, match="lacks .'quaternions', 'quality', 'parent', 'meta'."):
        load_map(bad)


def test_a_replay_simulates_the_hand_as_the_maps_grasps_were(monkeypatch):
    """`check` (and `solve`'s replay) build the evaluator with the sidecar's hull tolerance:
    a map learned with thinned hulls is judged by the evaluator that learned it."""
    from casadi_reachgrasp.apps.problem_files import load_problem_module
    from casadi_reachgrasp.learn import replay as replay_module
    from casadi_reachgrasp.learn.replay import replay_grasp
    from casadi_reachgrasp.scene.objects import describe

    built = []

    class Recording(GraspEvaluator):
        def evaluate(self, g_pos, g_quat):
            built.append(self.config.hull_tolerance_m)
            return 0.0

    monkeypatch.setattr(replay_module, "GraspEvaluator", Recording)
    problem = load_problem_module("cylinder_table").make_problem(steps=20)
    meta = {"robot": problem.robot.name, "target_object": problem.target_object,
            "objects": [describe(o) for o in problem.scene.objects.values()]}
    for hulls in (0.0, 0.00025):
        replay = replay_grasp(problem.robot, problem.q0, {**meta, "hull_tolerance_m": hulls})
        assert replay.quality == 0.0 and built[-1] == hulls and replay.hull_tolerance_m == hulls
    replay_grasp(problem.robot, problem.q0, meta)  # an older sidecar: the URDF's meshes
    assert built[-1] == 0.0


class _Finalised:
    """Garbage in a reference cycle, so that only a garbage collector frees it; freeing
    it writes the pid of the process that did."""

    def __init__(self, path: str) -> None:
        self.path, self.me = path, self

    def __del__(self) -> None:
        with open(self.path, "a") as f:
            f.write(f"{os.getpid()}\n")


def _collect_in_worker(_) -> int:
    gc.collect()
    return os.getpid()


@pytest.mark.skipif(available_cpus() < 2, reason="a worker pool needs two CPUs")
def test_a_forked_worker_never_finalises_what_it_inherited(tmp_path):
    """After the Ray executor had run in a process, the local workers forked from it
    segfaulted in Ray's library: their garbage collector finalised Ray's objects they had
    inherited. The parent's objects are frozen while it forks, and only it frees them."""
    from casadi_reachgrasp.learn.executors import Evaluations

    log = tmp_path / "finalised.txt"
    gc.disable()  # the cycle stays uncollected until the workers are up
    try:
        _Finalised(str(log))
        with Evaluations("cylinder", 2, EvaluatorConfig(), tasks=2) as evaluate:
            assert evaluate.pool is not None
            workers = set(evaluate.pool.map(_collect_in_worker, range(8)))
    finally:
        gc.enable()
    gc.collect()
    assert os.getpid() not in workers
    assert log.read_text().split() == [str(os.getpid())]
