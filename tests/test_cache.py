"""The capsule cache: a second build reads the fitted capsules, and a changed URDF
or mesh is fitted again."""

import os
import shutil

import numpy as np

from casadi_reachgrasp.collision import capsule_cache_key, fit_robot_capsules
from casadi_reachgrasp.robot import example_robot_files, load_robot


def test_cached_capsules_equal_the_fitted_ones(tmp_path, monkeypatch):
    monkeypatch.setenv("REACHGRASP_CACHE", str(tmp_path))
    robot = load_robot("talos")
    fitted = fit_robot_capsules(robot, cache=False)
    first = fit_robot_capsules(robot)
    assert len(list(tmp_path.glob("capsules_talos_*.json"))) == 1
    again = fit_robot_capsules(load_robot("talos"))
    for capsules in (first, again):
        for c, f in zip(capsules, fitted, strict=True):
            assert (c.name, c.frame, c.radius) == (f.name, f.frame, f.radius)
            np.testing.assert_array_equal(c.a, f.a)
            np.testing.assert_array_equal(c.b, f.b)


def test_the_cache_is_invalidated_when_the_urdf_changes(tmp_path, monkeypatch):
    monkeypatch.setenv("REACHGRASP_CACHE", str(tmp_path / "cache"))
    urdf, _ = example_robot_files("talos")
    share = next(p for p in urdf.parents if (p / "example-robot-data").is_dir())
    # A copy of the URDF whose package:// meshes still resolve: the package folder is
    # linked next to it.
    root = tmp_path / "share"
    root.mkdir()
    os.symlink(share / "example-robot-data", root / "example-robot-data")
    copy = root / "talos.urdf"
    shutil.copy(urdf, copy)
    before = load_robot(str(copy))
    old = {c.name: c for c in fit_robot_capsules(before)}
    text = copy.read_text()
    wrist = '<cylinder length="0.0157" radius="0.0225"/>'
    assert text.count(wrist) == 4  # visual and collision, of both wrists
    copy.write_text(text.replace(wrist, '<cylinder length="0.0157" radius="0.09"/>'))
    after = load_robot(str(copy))
    assert capsule_cache_key(after) != capsule_cache_key(before)
    new = {c.name: c for c in fit_robot_capsules(after)}
    assert new["right_wrist"].radius > old["right_wrist"].radius + 0.02
    assert new["torso"].radius == old["torso"].radius
    assert len(list((tmp_path / "cache").glob("capsules_talos_*.json"))) == 2
