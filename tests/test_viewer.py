"""`reachgrasp view`: the self-contained page, opened in a real headless browser."""

import shutil
import subprocess
import urllib.request

import numpy as np
import pytest
from PIL import Image

from casadi_reachgrasp.apps.cli import main

pytestmark = pytest.mark.browser

SMALL = ["--set", "steps=20", "--set", "attractors=4"]
BROWSER = next((b for b in ("chromium", "chromium-browser", "google-chrome") if shutil.which(b)), None)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    csv = tmp_path_factory.mktemp("view") / "reach.csv"
    assert main(["solve", "--quiet", "--no-compile", "--csv", str(csv), *SMALL]) in (0, 1)
    return csv


def screenshot(page, t: float, out) -> np.ndarray:
    subprocess.run([BROWSER, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                    "--window-size=920,720", "--virtual-time-budget=3000", f"--screenshot={out}",
                    f"file://{page}#t={t}&play=0"], check=True, capture_output=True, timeout=120)
    return np.asarray(Image.open(out).convert("L"), dtype=float)


@pytest.mark.skipif(BROWSER is None, reason="no Chromium on this machine (.ci/run installs it)")
def test_the_page_draws_the_robot_and_moves_it_in_a_real_browser(exported, tmp_path, capsys):
    page = tmp_path / "view.html"
    assert main(["view", str(exported), "--html", str(page)]) == 0
    assert "self-contained" in capsys.readouterr().out
    text = page.read_text()
    assert "<script src" not in text and "http" not in text.split("<script>")[1]  # offline
    start, end = screenshot(page, 0.0, tmp_path / "a.png"), screenshot(page, 2.0, tmp_path / "b.png")
    canvas = (slice(40, 680), slice(0, 900))  # below the control bar
    for shot in (start, end):
        drawn = shot[canvas] < 245  # the canvas is white where nothing is drawn
        assert 0.05 < drawn.mean() < 0.8, drawn.mean()  # the robot and the scene, not a blank
    moved = np.abs(start[canvas] - end[canvas]) > 30
    assert 0.002 < moved.mean() < 0.3  # the arm moved between the two times


@pytest.mark.slow
def test_view_serves_the_page_on_localhost(exported):
    import sys
    import time

    code = "import sys; from casadi_reachgrasp.apps.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen([sys.executable, "-c", code, "view", str(exported), "--port", "0"],
                            stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert "http://127.0.0.1:" in line
        url = line.split(" at ")[1].split()[0]
        for _ in range(50):
            try:
                body = urllib.request.urlopen(url, timeout=5).read().decode()
                break
            except OSError:
                time.sleep(0.1)
        assert "<canvas" in body and "const D =" in body
    finally:
        proc.terminate()
        proc.wait(timeout=10)


@pytest.mark.slow
def test_the_page_carries_the_task_maps_grasps_and_the_chosen_one(tmp_path):
    from casadi_reachgrasp.taskmaps.task_map import load_map, maps_dir
    from casadi_reachgrasp.viz.viewer import viewer_data

    csv = tmp_path / "map.csv"
    assert main(["solve", "--quiet", "--no-compile", "--csv", str(csv), "--set", "goal=map",
                 "--set", "map_seeds=4", *SMALL]) in (0, 1)
    data = viewer_data(csv)
    grasps = np.array(data["grasps"])
    assert len(grasps) == len(load_map(maps_dir() / "cylinder_g1_with_hands_right.npz"))
    # the chosen grasp is one of the map's, all of them around the stick (world frame)
    assert np.min(np.linalg.norm(grasps - np.array(data["grasp"]), axis=1)) < 1e-4
    assert np.all(np.abs(grasps[:, 0] - 0.38) < 0.15) and np.all(np.abs(grasps[:, 2] - 0.52) < 0.15)
