"""Scene objects: one description, consistent SSVs and primitives."""

import numpy as np
import pytest

from casadi_reachgrasp import ProblemError
from casadi_reachgrasp.scene.objects import Basket, Cylinder, Table


def test_basket_handle_is_a_continuous_capsule_chain_over_the_rim():
    basket = Basket("basket", position=(0.5, -0.1, 0.6), yaw=0.3)
    ssvs = basket.ssvs()
    handle = [ssvs[f"basket_handle{i}"] for i in range(basket.handle_links)]
    for a, b in zip(handle[:-1], handle[1:]):
        np.testing.assert_allclose(a.b, b.a, atol=1e-12)
    apex = basket.to_world(basket.handle_point(np.pi / 2))
    assert apex[2] == pytest.approx(0.6 + basket.height + basket.handle_radius)
    ends = [basket.to_world(basket.handle_point(u)) for u in (0.0, np.pi)]
    for end in ends:  # the handle meets the rim
        assert end[2] == pytest.approx(0.6 + basket.height)
    kinds = [p.kind for p in basket.primitives()]
    assert kinds.count("capsule") == basket.handle_links and kinds.count("box") == 5


def test_cylinder_ssv_spans_its_length_along_the_object_y_axis():
    stick = Cylinder("stick", position=(0.3, -0.2, 0.52), yaw=np.pi / 2, radius=0.02, length=0.4)
    cap = stick.ssvs()["stick"]
    np.testing.assert_allclose(np.linalg.norm(cap.b - cap.a) + 2 * cap.radius, 0.4)
    np.testing.assert_allclose((cap.b - cap.a) / np.linalg.norm(cap.b - cap.a), stick.axis, atol=1e-12)


def test_table_top_surface_is_at_its_position():
    table = Table("table", position=(0.5, 0.0, 0.5), thickness=0.04)
    rss = table.ssvs()["table"]
    assert rss.center[2] + rss.radius == pytest.approx(0.5)


def test_bad_sizes_are_rejected():
    with pytest.raises(ProblemError, match="positive"):
        Cylinder("stick", position=(0, 0, 0), radius=-0.01)
    with pytest.raises(ProblemError, match="handle_links"):
        Basket("b", position=(0, 0, 0), handle_links=1)


def test_a_load_inside_the_grasped_object_is_carried_not_a_fixture_of_its_replay():
    """A bottle standing in the basket is left out of the Bullet replay's fixtures (held
    fixed it would stop the lift); the table under the basket and a block beside it stay."""
    from casadi_reachgrasp.scene.arrangements import arrangement_around, stands_inside
    from casadi_reachgrasp.scene.objects import Block

    basket = Basket("basket", position=(0.42, -0.22, 0.40), yaw=np.pi / 2)
    table = Table("table", position=tuple(basket.to_world([0.0, -0.12, 0.0])), yaw=np.pi / 2)
    bottle = Block("bottle", position=tuple(basket.to_world([0.0, 0.05, 0.005])), yaw=np.pi / 2)
    beside = Block("beside", position=tuple(basket.to_world([0.0, 0.2, 0.005])), yaw=np.pi / 2)
    under = Table("under", position=tuple(basket.to_world([0.0, 0.0, 0.0])), yaw=np.pi / 2)
    assert stands_inside(bottle, basket)
    assert not any(stands_inside(o, basket) for o in (table, beside, under))
    fixtures = arrangement_around(basket, [table, bottle, beside, under]).fixtures
    assert [f.name for f in fixtures] == ["table", "beside", "under"]
    np.testing.assert_allclose(fixtures[1].position, [0.0, 0.2, 0.005], atol=1e-12)
    assert not stands_inside(bottle, Cylinder("stick", position=(0.42, -0.22, 0.45)))  # no boxes


def test_distances_within_keep_every_contact_and_the_closest_pair(g1):
    """The check's pruned distances (bounding spheres first) give the same closest pair and
    contacts as every pair's exact distance, at postures near and in the scene."""
    from casadi_reachgrasp.scene.arrangements import arrangement
    from casadi_reachgrasp.scene.robot_contacts import MeshScene

    obj, fixtures = arrangement("basket").placed((0.42, -0.22, 0.40), np.pi / 2)
    meshes = MeshScene(g1, [obj, *fixtures], target=obj.name)
    rng = np.random.default_rng(3)
    touching = 0
    for k in range(6):
        q = g1.q_default.copy()
        q[0] += 0.05 * k  # the robot walks toward the table, and into it
        q[6:] += rng.normal(0, 0.2, q.size - 6)
        q[6:] = np.clip(q[6:], g1.lower[6:], g1.upper[6:])
        every = meshes.distances(q)
        pruned = meshes.distances_within(q, 0.05)
        closest = min(every)
        if closest[0] <= 0.05:
            assert min(pruned)[0] == pytest.approx(closest[0])
        assert {(a, b) for d, a, b in every if d <= 0} == {(a, b) for d, a, b in pruned if d <= 0}
        assert len(pruned) < len(every)
        touching += any(d <= 0 for d, _, _ in every)
    assert 0 < touching < 6  # postures clear of the scene and in it
