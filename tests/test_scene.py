"""Scene objects: one description, consistent SSVs and primitives."""

import numpy as np
import pytest

from casadi_reachgrasp import ProblemError
from casadi_reachgrasp.scene import Basket, Cylinder, Table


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
