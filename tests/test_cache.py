"""The capsule cache: a second build reads the fitted capsules, and a changed URDF
or mesh is fitted again."""

import os
from pathlib import Path

import numpy as np
import pytest

from casadi_reachgrasp.apps.problem_files import load_problem_module
from casadi_reachgrasp.model.capsules import capsule_cache_key, fit_robot_capsules
from casadi_reachgrasp.model.robot import load_robot
from casadi_reachgrasp.model.robot_files import example_robot_files, files_hash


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


def talos_copies(tmp_path):
    """Paths of two copies of Talos's URDF, the second with wider wrist cylinders,
    whose package:// meshes still resolve (the package folder is linked above them)."""
    urdf, _ = example_robot_files("talos")
    share = next(p for p in urdf.parents if (p / "example-robot-data").is_dir())
    root = tmp_path / "share"
    root.mkdir()
    os.symlink(share / "example-robot-data", root / "example-robot-data")
    text = urdf.read_text()
    wrist = '<cylinder length="0.0157" radius="0.0225"/>'
    assert text.count(wrist) == 4  # visual and collision, of both wrists
    paths = []
    for folder, content in (("same", text), ("wider", text.replace(wrist, wrist.replace("0.0225", "0.09")))):
        (root / folder).mkdir()
        paths.append(root / folder / "talos.urdf")
        paths[-1].write_text(content)
    return paths


def test_the_cache_is_invalidated_when_the_urdf_changes(tmp_path, monkeypatch):
    monkeypatch.setenv("REACHGRASP_CACHE", str(tmp_path / "cache"))
    before, after = (load_robot(str(p)) for p in talos_copies(tmp_path))
    old = {c.name: c for c in fit_robot_capsules(before)}
    assert capsule_cache_key(after) != capsule_cache_key(before)
    new = {c.name: c for c in fit_robot_capsules(after)}
    assert new["right_wrist"].radius > old["right_wrist"].radius + 0.02
    assert new["torso"].radius == old["torso"].radius
    assert len(list((tmp_path / "cache").glob("capsules_talos_*.json"))) == 2


@pytest.mark.slow
def test_the_compiled_structure_is_keyed_by_the_urdf(tmp_path, monkeypatch):
    """A changed URDF gives another structure key, so its compiled step is not reused;
    the same URDF loaded twice gives the same key."""
    monkeypatch.setenv("REACHGRASP_CACHE", str(tmp_path / "cache"))
    same, wider = talos_copies(tmp_path)
    module = load_problem_module("cylinder_table")
    place = dict(stick_x=0.45, stick_y=-0.2, stick_z=0.85, map_seeds=1)

    def key(path):
        robot = load_robot(str(path))
        return module.make_problem(robot=robot, **place).build(compile=False).structure_key()

    first = key(same)
    assert key(same) == first
    assert key(wider) != first


def test_the_file_hash_is_remembered_until_a_mesh_is_rewritten(tmp_path, monkeypatch):
    """The URDF's content hash (every cache's key) is read from the memo while the meshes'
    sizes and times are unchanged, and computed again when one was rewritten."""
    monkeypatch.setenv("REACHGRASP_CACHE", str(tmp_path / "cache"))
    (tmp_path / "meshes").mkdir()
    mesh = tmp_path / "meshes" / "link.stl"
    mesh.write_bytes(b"solid a\nendsolid a\n")
    urdf = b'<robot name="r"><link name="l"><visual><geometry><mesh filename="meshes/link.stl"/>' \
           b'</geometry></visual></link></robot>'
    first = files_hash(urdf, [tmp_path])
    assert (tmp_path / "cache" / "file_hashes.json").is_file()

    with monkeypatch.context() as m:  # from the memo: no mesh is read
        m.setattr(Path, "read_bytes", lambda self: pytest.fail(f"read {self}"))
        assert files_hash(urdf, [tmp_path]) == first

    stat = mesh.stat()
    mesh.write_bytes(b"solid b\nendsolid b\n")  # the same size, another content
    os.utime(mesh, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))
    rewritten = files_hash(urdf, [tmp_path])
    assert rewritten != first
    monkeypatch.setenv("REACHGRASP_CACHE", str(tmp_path / "empty"))
    assert files_hash(urdf, [tmp_path]) == rewritten  # what a cold hash gives


def test_the_code_fingerprint_reads_every_stage_of_the_package():
    """A compiled library is keyed by the whole package's source: a change to the kinematics
    (model/) or the costs (reach/) must not load a library built from the old code."""
    from casadi_reachgrasp.reach.codegen import source_files

    stages = {path.parent.name for path in source_files()}
    assert {"model", "scene", "reach", "taskmaps"} <= stages
