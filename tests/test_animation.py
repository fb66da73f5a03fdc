"""`reachgrasp animate`: the robot's URDF meshes over an exported motion, as a GIF."""

import numpy as np
import pytest
from PIL import Image

from casadi_reachgrasp.apps.cli import main
from casadi_reachgrasp.apps.cli_common import EXIT_BAD_INPUT
from casadi_reachgrasp.viz.animation import decimated

SMALL = ["--set", "steps=20", "--set", "attractors=4"]


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    csv = tmp_path_factory.mktemp("animate") / "reach.csv"
    assert main(["solve", "--quiet", "--no-compile", "--csv", str(csv), *SMALL]) in (0, 1)
    return csv


@pytest.mark.slow
def test_animate_writes_a_gif_whose_frames_show_the_motion(exported, capsys):
    gif = exported.with_name("reach.gif")
    assert main(["animate", str(exported), "--out", str(gif), "--frames", "3"]) == 0
    assert "3 frames" in capsys.readouterr().out
    image = Image.open(gif)
    assert image.n_frames == 3
    frames = []
    for k in (0, 2):
        image.seek(k)
        frames.append(np.asarray(image.convert("L"), dtype=float))
    first, last = frames
    assert first.std() > 10  # something is drawn: not one flat colour
    moved = np.abs(first - last) > 20
    assert 0.001 < moved.mean() < 0.5  # the arm moved; the rest of the picture did not


def test_animate_refuses_bad_input(exported, tmp_path, capsys):
    assert main(["animate", str(exported), "--out", str(tmp_path / "x.mp4")]) == EXIT_BAD_INPUT
    assert ".gif" in capsys.readouterr().err
    assert main(["animate", str(tmp_path / "none.csv"), "--out", str(tmp_path / "x.gif")]) == EXIT_BAD_INPUT
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "x.gif").exists()


def test_decimation_keeps_the_surface_within_a_cell():
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.1)
    v, f = decimated(np.asarray(sphere.vertices), np.asarray(sphere.faces), 0.02)
    assert 20 < len(f) < len(sphere.faces) / 4
    radii = np.linalg.norm(v, axis=1)
    assert np.all(np.abs(radii - 0.1) < 0.02 * np.sqrt(3))  # a cell's mean stays near the surface
