"""Swept-sphere distances in CasADi against python-fcl, the reference."""

import casadi as ca
import fcl
import numpy as np
import pytest

from casadi_reachgrasp.model.ssv import (
    Capsule,
    Rss,
    Sphere,
    capsule_distance,
    proximity_penalty,
    segment_rectangle_distance,
)

TOL = 1e-6
rng = np.random.default_rng(11)


def random_rotation():
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def fcl_capsule(a, b, r):
    """fcl.Capsule is centred on the origin along z: place it between a and b."""
    axis = b - a
    length = np.linalg.norm(axis)
    z = axis / length
    x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    return fcl.CollisionObject(fcl.Capsule(r, length), fcl.Transform(R, 0.5 * (a + b)))


def fcl_distance(o1, o2):
    request = fcl.DistanceRequest(enable_nearest_points=True)
    return fcl.distance(o1, o2, request, fcl.DistanceResult())


def random_capsule(scale=0.3):
    c = rng.uniform(-scale, scale, 3)
    d = rng.normal(size=3)
    d *= rng.uniform(0.05, 0.3) / np.linalg.norm(d)
    return c - d, c + d, rng.uniform(0.01, 0.05)


def test_capsule_capsule_matches_fcl():
    checked = 0
    while checked < 30:
        a1, b1, r1 = random_capsule()
        a2, b2, r2 = random_capsule()
        d_ref = fcl_distance(fcl_capsule(a1, b1, r1), fcl_capsule(a2, b2, r2))
        if d_ref <= 1e-3:  # fcl reports penetration as 0 or a negative depth estimate
            continue
        d = float(capsule_distance(ca.DM(a1), ca.DM(b1), r1, Capsule(a2, b2, r2)))
        assert abs(d - d_ref) < TOL
        checked += 1


def test_sphere_capsule_matches_fcl():
    for _ in range(20):
        a, b, r = random_capsule()
        c = rng.uniform(-0.5, 0.5, 3)
        rs = rng.uniform(0.01, 0.05)
        d_ref = fcl_distance(fcl_capsule(a, b, r), fcl.CollisionObject(fcl.Sphere(rs), fcl.Transform(c)))
        if d_ref <= 1e-3:
            continue
        d = float(capsule_distance(ca.DM(a), ca.DM(b), r, Sphere(c, rs)))
        assert abs(d - d_ref) < TOL


def fcl_triangles(vertices, triangles):
    mesh = fcl.BVHModel()
    mesh.beginModel(len(vertices), len(triangles))
    mesh.addSubModel(np.asarray(vertices, float), np.asarray(triangles))
    mesh.endModel()
    return fcl.CollisionObject(mesh, fcl.Transform())


def test_capsule_rectangle_matches_fcl():
    """FCL's capsule-box distance runs GJK to about 1e-5 m only, but its
    triangle-triangle distance is exact: the rectangle core is two triangles and
    the capsule core a needle-thin triangle, and the SSV distance is the core
    distance minus both radii."""
    checked = 0
    while checked < 40:
        R = random_rotation()
        hu, hv = rng.uniform(0.05, 0.3, 2)
        rect = Rss(rng.uniform(-0.1, 0.1, 3), R[:, 0], R[:, 1], hu, hv, rng.uniform(0.0, 0.03))
        a, b, r = random_capsule(0.5)
        needle = b + 1e-10 * R[:, 2]
        core_ref = fcl_distance(fcl_triangles(rect.corners(), [[0, 1, 2], [0, 2, 3]]),
                                fcl_triangles([a, b, needle], [[0, 1, 2]]))
        if core_ref <= 1e-4:
            continue
        d = float(capsule_distance(ca.DM(a), ca.DM(b), r, rect))
        assert abs(d - (core_ref - r - rect.radius)) < TOL
        checked += 1


def test_sphere_box_face_matches_fcl():
    """Above a box's top face, the table's RSS (core at mid-thickness, radius
    half the thickness) and FCL's box agree; FCL's sphere-box distance is exact."""
    thickness = 0.04
    rect = Rss(np.array([0.5, 0.0, 0.48]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]),
               0.2 - thickness / 2, 0.5 - thickness / 2, thickness / 2)
    box = fcl.CollisionObject(fcl.Box(0.4, 1.0, thickness), fcl.Transform(np.array([0.5, 0.0, 0.48])))
    for _ in range(20):
        c = np.array([rng.uniform(0.33, 0.67), rng.uniform(-0.45, 0.45), rng.uniform(0.52, 0.8)])
        d_ref = fcl_distance(fcl.CollisionObject(fcl.Sphere(0.02), fcl.Transform(c)), box)
        d = float(capsule_distance(ca.DM(c), ca.DM(c), 0.02, rect))
        assert abs(d - d_ref) < TOL


def test_piercing_segment_has_zero_core_distance():
    rect = Rss(np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), 0.2, 0.2, 0.0)
    d = float(segment_rectangle_distance(ca.DM([0.05, 0.05, -0.1]), ca.DM([0.0, 0.0, 0.1]), rect))
    assert d == pytest.approx(0.0, abs=1e-5)


def test_penalty_is_zero_beyond_margin_and_c1_through_contact():
    d = ca.SX.sym("d")
    f = ca.Function("p", [d], [proximity_penalty(d, 0.03), ca.gradient(proximity_penalty(d, 0.03), d)])
    assert float(f(0.05)[0]) == 0.0 and float(f(0.03)[0]) == 0.0
    assert float(f(0.01)[0]) == pytest.approx(0.02 ** 2)
    below, above = f(-1e-9), f(1e-9)
    assert float(below[0]) == pytest.approx(float(above[0]), abs=1e-9)
    assert float(below[1]) == pytest.approx(float(above[1]), abs=1e-6)
    assert float(f(-0.01)[1]) < 0  # penetration still pushes outward


@pytest.mark.parametrize("kind", ["self", "Capsule", "Rss"])
@pytest.mark.parametrize("layout", ["mixed", "all far"])
def test_gated_penalties_equal_the_full_ones_with_their_derivatives(kind, layout):
    """The gate skips a pair only where its penalty is exactly zero: values, gradients
    and Hessian-vector products (the adjoint of the avoidance gradient) are unchanged,
    for pairs spread from overlapping to far, and where every pair is far (the switch
    that skips the whole block)."""
    from casadi_reachgrasp.model.collision import _pair_function, gated_penalty

    n = 24
    size = {"self": 7, "Capsule": 7, "Rss": 12}[kind]
    A = rng.uniform(-0.1, 0.1, (3, n))
    A[2, ::2] += 0.2  # every other pair lifted away
    if layout == "all far":
        A[2, :] += 0.5
    B = A + rng.uniform(-0.1, 0.1, (3, n))
    r = rng.uniform(0.01, 0.05, (1, n))
    margin = np.full((1, n), 0.03)
    if kind == "Rss":
        other = np.tile(np.r_[0, 0, 0, 1, 0, 0, 0, 1, 0, 0.15, 0.1, 0.01][:, None], (1, n))
    else:
        other = np.tile(np.r_[-0.1, 0, 0, 0.1, 0, 0, 0.02][:, None], (1, n))
    assert other.shape[0] == size
    syms = [ca.MX.sym(k, *x.shape) for k, x in zip("ABrom", (A, B, r, other, margin))]
    ends = ca.vertcat(ca.vec(syms[0]), ca.vec(syms[1]))
    v = ca.MX.sym("v", ends.numel())

    def value_grad_hessvec(total):
        g = ca.gradient(total, ends)
        return ca.Function("f", [*syms, v], [total, g, ca.jtimes(g, ends, v, True)])

    gated = value_grad_hessvec(gated_penalty(kind, *syms))
    full = value_grad_hessvec(ca.sum2(_pair_function(kind).map(n)(*syms)[1]))
    d = np.array(_pair_function(kind).map(n)(A, B, r, other, margin)[0]).ravel()
    if layout == "mixed":
        assert (d < 0.03).sum() >= 3 and (d > 0.03).sum() >= 3  # both near and far pairs
    else:
        assert (d > 0.1).all()
    seed = rng.normal(size=ends.numel())
    for got, want in zip(gated(A, B, r, other, margin, seed), full(A, B, r, other, margin, seed)):
        np.testing.assert_allclose(np.array(got), np.array(want), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("kind", ["self", "Capsule", "Rss", "Sphere"])
def test_a_pair_block_carries_derivatives_only_through_what_moves_with_q(kind):
    """The reverse sweeps of a gated block, first and second order (the avoidance
    gradient and its adjoint), compute adjoints for the capsule ends, and for the other
    SSV only where it is another robot capsule: none for the radius, the margin, the
    near mask or a scene SSV's numbers, which are constants of a motion."""
    from casadi_reachgrasp.model.collision import _gated_penalties

    n = 5
    first = _gated_penalties(kind, n).reverse(1)
    second = first.reverse(1)
    for fn, prefix in ((first, "adj_"), (second, "adj2_")):
        nnz = {fn.name_out(i): fn.sparsity_out(i).nnz() for i in range(fn.n_out())}
        assert nnz[prefix + "A"] == nnz[prefix + "B"] == 3 * n
        assert nnz[prefix + "other"] == (7 * n if kind == "self" else 0)
        assert nnz[prefix + "r"] == nnz[prefix + "margin"] == nnz.get(prefix + "near", 0) == 0


@pytest.mark.parametrize("kind", ["self", "Capsule", "Rss", "Sphere"])
def test_gated_distances_are_exact_within_the_gate_and_lower_bounds_beyond(kind):
    """The verdict's gated distances: exact (bit for bit) where flagged, which is
    wherever the distance is below the gate; elsewhere a lower bound of at least the
    gate, so that no penetration and no close pair is ever hidden. Spheres: all exact."""
    from casadi_reachgrasp.model.collision import _gated_distances, _pair_function

    n = 40
    A = rng.uniform(-0.1, 0.1, (3, n))
    A[2, ::2] += rng.uniform(0.05, 0.6, n // 2)  # every other pair lifted away, by up to 0.6 m
    B = A + rng.uniform(-0.15, 0.15, (3, n))
    r = rng.uniform(0.01, 0.05, (1, n))
    gate = np.full((1, n), 0.1)
    other = {"Rss": np.r_[0, 0, 0, 1, 0, 0, 0, 1, 0, 0.15, 0.1, 0.01], "Sphere": np.r_[0.05, 0, 0, 0.04]}.get(
        kind, np.r_[-0.1, 0, 0, 0.1, 0, 0, 0.02])
    other = np.tile(other[:, None], (1, n))
    d = np.array(_pair_function(kind).map(n)(A, B, r, other, gate)[0]).ravel()
    assert (d < 0).sum() >= 2 and (d > 0.2).sum() >= 5  # penetrating, near and far pairs
    got, exact = (np.array(v).ravel() for v in _gated_distances(kind, n)(A, B, r, other, gate))
    assert np.array_equal(got[exact == 1], d[exact == 1])
    assert (exact[d < 0.1] == 1).all()
    assert (got[exact == 0] >= 0.1).all() and (got <= d + 1e-12).all()
    assert exact.sum() == n if kind == "Sphere" else (exact == 0).sum() >= 5  # the gate skipped some
    far = A + np.array([[0], [0], [2.0]])  # every pair beyond the gate: the whole block skipped
    got, exact = (np.array(v).ravel() for v in _gated_distances(kind, n)(far, far + (B - A), r, other, gate))
    d = np.array(_pair_function(kind).map(n)(far, far + (B - A), r, other, gate)[0]).ravel()
    assert (got <= d + 1e-12).all() and (got >= 0.1).all()


def _segment_distance_by_sampling(p0, p1, a, b, n=4001):
    """The least distance between segments p0–p1 and a–b, by dense sampling (the reference)."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    path, core = p0 + s * (p1 - p0), a + s * (b - a)
    best = np.inf
    for chunk in np.array_split(path, 40):
        best = min(best, np.linalg.norm(chunk[:, None, :] - core[None, :, :], axis=2).min())
    return best


def test_a_thin_post_crossed_between_two_poses_is_seen_by_the_swept_paths(g1, g1_tree):
    """Both poses clear a thin post that stands between them; the paths the palm sweeps
    from one to the other go through it. The swept penetration is the sampled reference's,
    and its gradient (with which a descent goes around the post) is the central
    differences'."""
    from casadi_reachgrasp.model.capsules import fit_robot_capsules
    from casadi_reachgrasp.model.collision import CollisionModel, CollisionPair
    from casadi_reachgrasp.scene.objects import Bottle

    capsules = fit_robot_capsules(g1)
    palm = next(c for c in capsules if "palm" in c.name and "right" in c.name)
    q = g1.q_default.copy()
    q_next = q.copy()
    q_next[g1.joint_index("right_shoulder_pitch_joint")] -= 1.0  # the palm moves about 0.4 m
    probe = CollisionModel(g1_tree, capsules, {}, [])
    E0, E1 = np.array(probe.world_capsules(q)), np.array(probe.world_capsules(q_next))
    i = 2 * [c.name for c in capsules].index(palm.name)
    mid0, mid1 = 0.5 * (E0[:, i] + E0[:, i + 1]), 0.5 * (E1[:, i] + E1[:, i + 1])
    post = Bottle("post", position=tuple(0.5 * (mid0 + mid1) - [0, 0, 0.15]), radius=0.01, height=0.3)
    ssv = post.ssvs()["post"]
    model = CollisionModel(g1_tree, capsules, post.ssvs(), [CollisionPair(palm.name, "post", 0.01)])
    env = np.concatenate([ssv.a, ssv.b, [ssv.radius]])
    assert min(float(model.distances(q, env)[0]), float(model.distances(q_next, env)[0])) > 0

    swept = model.swept_penetration([palm.name], ["post"])
    value = float(swept(q, q_next, env))
    want = 0.0
    for w in (0.0, 0.5, 1.0):
        p0, p1 = (1 - w) * E0[:, i] + w * E0[:, i + 1], (1 - w) * E1[:, i] + w * E1[:, i + 1]
        d = _segment_distance_by_sampling(p0, p1, ssv.a, ssv.b) - palm.radius - ssv.radius
        want += min(d, 0.0) ** 2
    assert value > 1e-4
    assert value == pytest.approx(want, rel=1e-3)

    x = ca.MX.sym("q_next", q.size)
    grad = ca.Function("g", [x], [ca.gradient(swept(q, x, env), x)])
    got = np.array(grad(q_next)).ravel()
    h, fd = 1e-6, np.zeros(q.size)
    for k in range(q.size):
        e = np.zeros(q.size)
        e[k] = h
        fd[k] = (float(swept(q, q_next + e, env)) - float(swept(q, q_next - e, env))) / (2 * h)
    assert np.abs(got).max() > 1e-3
    np.testing.assert_allclose(got, fd, rtol=1e-4, atol=1e-7)
    with pytest.raises(Exception, match="no scene SSV named"):
        model.swept_penetration([palm.name], ["bottle"])


@pytest.mark.slow
def test_the_reach_gradient_with_the_swept_paths_matches_finite_differences():
    """The swept term takes the scene as an input of the trajectory cost; through the
    whole reach its gradient is still exact (the seed's straight reach crosses the bottle)."""
    from casadi_reachgrasp.apps.problem_files import load_problem_module

    graph = load_problem_module("basket").make_problem(
        placement=1, bottle=0.34, map_seeds=1, map_seed="turned", steps=40, attractors=6).build()
    A = graph.x0
    swept = graph.term_values(A).values["swept_collision"]
    assert swept > 1e-5
    e = np.array(graph.final_embedding(A)).ravel()
    d = graph.placed_map.nearest_k(e, 2)[0]
    assert d[1] - d[0] > 1e-4  # the nearest grasp stays the same within ±h
    g = np.array(graph.cost_grad(A)[1])
    for v in rng.normal(size=(3, *A.shape)):  # directional derivatives, by central differences
        h = 1e-6
        fd = (float(graph.cost(A + h * v)) - float(graph.cost(A - h * v))) / (2 * h)
        assert float(np.sum(g * v)) == pytest.approx(fd, rel=1e-5)
    without = load_problem_module("basket").make_problem(bottle=0.34, w_swept=0)
    assert "swept_collision" not in [t.name for t in without.costs.terms]


@pytest.mark.parametrize("side", ["right", "left"])
def test_every_link_from_the_elbow_to_the_fingertips_is_in_a_capsule(side):
    """The links nearest what a reach touches are all enclosed: a wrist link left out of
    every capsule cut a stick and a basket while the capsules stayed clear (issue 43's
    benchmark). The links from the elbow down that have a collision mesh are checked."""
    import pinocchio as pin

    from casadi_reachgrasp.model.robot import load_robot

    robot = load_robot("g1_with_hands", active_hand=side)
    full = robot.full_model
    geom = pin.buildGeomFromUrdf(full, str(robot.urdf_path), pin.COLLISION, package_dirs=robot.package_dirs)
    elbow = full.getJointId(f"{side}_elbow_joint")
    below = robot.subtree(full, elbow)
    meshed = {full.frames[g.parentFrame].name for g in geom.geometryObjects
              if full.frames[g.parentFrame].parentJoint in below}
    covered = {link for links in robot.capsule_segments().values() for link in links}
    assert len(meshed) > 5 and meshed <= covered, sorted(meshed - covered)
