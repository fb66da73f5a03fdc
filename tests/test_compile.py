"""Compiled C equals the virtual machine, and depends on the structure alone: a new
placement of the scene, a new start posture or new weights compile nothing."""

import numpy as np
import pytest

from casadi_reachgrasp import SweptCollision
from casadi_reachgrasp.apps.problem_files import load_problem_module
from casadi_reachgrasp.reach.codegen import compiler
from casadi_reachgrasp.reach.motion_model import clear_models

pytestmark = pytest.mark.compile

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")


def build(module, compile_, **overrides):
    return module.make_problem(steps=30, attractors=6, **overrides).build(compile=compile_)


def libraries(cache):
    return sorted(p.name for p in cache.glob("*.so"))


@pytest.mark.slow
def test_a_new_placement_reuses_the_compiled_step_and_matches_the_virtual_machine(
        tmp_path, monkeypatch):
    monkeypatch.setenv("REACHGRASP_CACHE", str(tmp_path))
    module = load_problem_module("cylinder_table")
    first = build(module, True)
    assert first.compiled and first.compile_s > 0
    compiled_once = libraries(tmp_path)
    assert any(name.startswith("attractor_step_adjoint_") for name in compiled_once)

    moved = dict(stick_x=0.42, stick_y=-0.08, stick_yaw=0.4, w_path=0.01)
    in_process = build(module, True, **moved)
    assert in_process.model is first.model and in_process.compile_s == 0  # numbers bound, no more
    clear_models()  # as in a new process: the libraries come from the disk cache
    second = build(module, True, **moved)
    assert second.model is not first.model
    assert second.compiled and second.rollout.steps_from_cache  # not even built again
    # Nor the collision penalty: the step and the stage terms at q_T come compiled.
    assert "penalty" not in vars(second.collision) and "penalty" in vars(first.collision)
    assert libraries(tmp_path) == compiled_once  # nothing compiled for the new placement
    assert second.structure_key() == first.structure_key()
    assert build(module, False, margin_m=0.04).structure_key() != first.structure_key()

    for graph, overrides in ((first, {}), (second, moved), (in_process, moved)):
        reference = build(module, False, **overrides)
        assert not reference.compiled
        rng = np.random.default_rng(3)
        x = reference.x0 + rng.normal(0, 0.01, reference.x0.shape)
        C, g, c, hand = (np.array(v) for v in graph.cost_grad(x))
        C_vm, g_vm, c_vm, hand_vm = (np.array(v) for v in reference.cost_grad(x))
        np.testing.assert_allclose(C, C_vm, rtol=1e-9)
        np.testing.assert_allclose(g, g_vm, rtol=1e-7, atol=1e-9 * np.abs(g_vm).max())
        np.testing.assert_allclose(c, c_vm, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(hand, hand_vm, atol=1e-12)
        # What is only priced rolls out without the tape, to the same numbers.
        assert graph.rollout.tape_dim > 0 and graph.rollout.untaped.size1_out(3) == 0
        taped = graph.trajectory(x)
        assert float(graph.cost(x)) == taped[0].item()
        np.testing.assert_array_equal(np.array(graph.motion(x)[0]), np.array(taped[3]))
    # The two placements really are different problems.
    assert abs(float(first.cost(first.x0)) - float(second.cost(first.x0))) > 1e-6

    # A trajectory term (the swept paths, here through the stick the hand closes on)
    # leaves the step as it is; its seeds of the backward sweep compile with the cost.
    def swept(compile_):
        problem = module.make_problem(steps=30, attractors=6)
        problem.add_cost(SweptCollision(obstacles=("stick",)))
        return problem.build(compile=compile_)

    graph, reference = swept(True), swept(False)
    assert graph.structure_key() == first.structure_key()
    new = sorted(set(libraries(tmp_path)) - set(compiled_once))
    assert [n.split("_")[0] for n in new] == ["cost", "trajectory"], new  # cost_and_seeds, trajectory_cost
    x = reference.x0 + np.random.default_rng(4).normal(0, 0.01, reference.x0.shape)
    C, g, c, _ = (np.array(v) for v in graph.cost_grad(x))
    C_vm, g_vm, c_vm, _ = (np.array(v) for v in reference.cost_grad(x))
    assert c_vm[graph.model.term_names.index("swept_collision")] > 1e-5  # the term is in play
    np.testing.assert_allclose(C, C_vm, rtol=1e-9)
    np.testing.assert_allclose(c, c_vm, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(g, g_vm, rtol=1e-7, atol=1e-9 * np.abs(g_vm).max())


def test_gcc_alone_gets_the_flags_that_skip_its_slow_passes(tmp_path, monkeypatch):
    from casadi_reachgrasp.reach import codegen

    fake = tmp_path / "clang"
    fake.write_text("#!/bin/sh\necho 'Debian clang version 14.0.6'\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    assert codegen.default_flags() == codegen.DEFAULT_FLAGS
    monkeypatch.setenv("CC", compiler_named("gcc") or pytest.skip("no gcc on this machine"))
    assert codegen.default_flags() == codegen.GCC_FLAGS
    assert "-fno-tree-pre" in codegen.GCC_FLAGS


def compiler_named(name):
    import shutil

    return shutil.which(name)
