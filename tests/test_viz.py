"""Meshcat: the animation's content, the HTML export, and what a real browser shows.

The browser tests run Debian's headless Chromium on the exported HTML file and on
the live Meshcat page, and look at the screenshot's pixels: the robot's colours
(blue links, red end-tip, dark motors, grey base) must appear, and vanish when
the robot is hidden, with the end-tip drawn above the base as in the scene. They
skip only when Chromium is absent and FLEXCTRL_REQUIRE_BROWSER is unset (CI sets
it).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pinocchio as pin
import pytest

import flexctrl as fc
from flexctrl.paper.scenarios import VSStudy, paper_initial_configuration
from flexctrl.views.meshcat import MeshcatView, export_html

CHROMIUM = next((shutil.which(c) for c in ("chromium", "chromium-browser", "google-chrome")
                 if shutil.which(c)), None)
needs_browser = pytest.mark.skipif(
    CHROMIUM is None and not os.environ.get("FLEXCTRL_REQUIRE_BROWSER"),
    reason="headless Chromium not installed (set FLEXCTRL_REQUIRE_BROWSER to fail instead)")


def screenshot(target: str, out: Path, budget_ms: int = 3000, size=(800, 600)) -> np.ndarray:
    """Render ``target`` (URL or file) in headless Chromium; the PNG as RGB floats."""
    assert CHROMIUM is not None, "FLEXCTRL_REQUIRE_BROWSER is set but Chromium is missing"
    # One more try, with a fresh profile, if Chromium hangs: a headless Chromium on a loaded
    # machine has hung past 120 s once in CI (the page renders in 10-20 s here); a page
    # that does not draw still fails, in the pixel checks, on both tries.
    for attempt in (1, 2):
        profile = out.parent / f"chrome-{out.stem}-{attempt}"
        cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
               "--no-first-run", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", f"--user-data-dir={profile}",
               f"--window-size={size[0]},{size[1]}", f"--virtual-time-budget={budget_ms}",
               f"--screenshot={out}", target]
        try:
            subprocess.run(cmd, check=True, capture_output=True, timeout=120)
            break
        except subprocess.TimeoutExpired:
            if attempt == 2:
                raise
    return mpimg.imread(out)[..., :3]


def robot_pixels(img: np.ndarray) -> dict[str, np.ndarray]:
    """Masks of the robot's colours (URDF materials, as lit by Meshcat)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return {
        "link": (b > 0.55) & (b - r > 0.3) & (b - g > 0.15),
        "tip": (r > 0.6) & (g < 0.4) & (b < 0.4),
        "motor": (r < 0.25) & (g < 0.25) & (b < 0.25) & (np.abs(r - b) < 0.1),
        "base": (np.abs(r - g) < 0.05) & (np.abs(g - b) < 0.08) & (r > 0.4) & (r < 0.7),
    }


def assert_robot_drawn(img: np.ndarray) -> None:
    masks = robot_pixels(img)
    counts = {k: int(m.sum()) for k, m in masks.items()}
    assert counts["link"] > 800 and counts["tip"] > 40 and counts["motor"] > 150, counts
    assert counts["base"] > 1500, counts
    rows = {k: np.nonzero(m)[0].mean() for k, m in masks.items()}
    assert rows["tip"] < rows["base"]  # the end-tip (y = 0.24 m) above the base (y = 0)
    # the links connect the two: their pixels span the rows between
    link_rows = np.nonzero(masks["link"])[0]
    assert link_rows.min() < rows["tip"] + 40 and link_rows.max() > rows["tip"] + 60


@pytest.fixture(scope="module")
def robot_view():
    robot = fc.paper.paper_robot()
    view = MeshcatView(robot)
    yield view
    view.close()


@pytest.fixture(scope="module")
def pfvs_run():
    return VSStudy("PFVS", duration=2.0).run()


def test_animation_follows_the_trajectory(robot_view, pfvs_run):
    # Every frame places each geometry where Pinocchio puts it for the sampled
    # configuration, with the base deflection exaggerated.
    anim = robot_view.animate(pfvs_run, exaggeration=10.0, fps=20.0, play=False)
    robot = robot_view.robot
    tip_node = next(p for p in anim.clips if str(p.lower()).endswith("end_tip_0"))
    clip = anim.clips[tip_node]
    positions = clip.tracks["position"]
    assert len(positions.frames) == 41  # 2 s at 20 frames per second, both ends
    data = robot.model.createData()
    for frame, value in zip(positions.frames[::8], positions.values[::8], strict=True):
        i = int(np.searchsorted(pfvs_run.t, frame / 20.0 - 1e-12))
        q = pfvs_run.q[i].copy()
        q[0] *= 10.0
        pin.framesForwardKinematics(robot.model, data, q)
        np.testing.assert_allclose(value, data.oMf[robot.end_tip_frame_id].translation,
                                   atol=1e-9)
    # the force arrow is visible exactly while the push acts (1.00 to 1.05 s)
    arrow = next(c for p, c in anim.clips.items() if str(p.lower()).endswith("overlay/force"))
    visible = dict(zip(arrow.tracks["visible"].frames, arrow.tracks["visible"].values,
                       strict=True))
    assert visible[20] is True and visible[19] is False and visible[22] is False


def test_bad_viz_input(robot_view, pfvs_run, tmp_path):
    with pytest.raises(fc.InputError, match="exaggeration"):
        robot_view.animate(pfvs_run, exaggeration=0.0)
    with pytest.raises(fc.InputError, match="does not exist"):
        robot_view.animate(tmp_path / "missing.npz")
    with pytest.raises(fc.InputError, match=r"shape \(N, 3\)"):
        robot_view.draw_path("p", [[0.0, 0.0], [1.0, 1.0]])


def test_saved_runs_animate_from_npz(robot_view, pfvs_run, tmp_path):
    path = pfvs_run.save(tmp_path / "run.npz")
    anim = robot_view.animate(path, fps=10.0, play=False)
    assert len(next(iter(anim.clips.values())).tracks["position"].frames) == 21


@needs_browser
def test_exported_html_draws_the_robot_and_plays(tmp_path, pfvs_run):
    html = export_html(pfvs_run, tmp_path / "pfvs.html", exaggeration=10.0)
    assert html.stat().st_size > 500_000  # three.js and the scene, inline: no server
    # Before 1 s of animation the arm has not moved (the push comes at 1 s, and the still
    # scene is the first frame); 6 s after loading the 2 s run has played to its end,
    # where PFVS has let the end-tip drift 4 cm along x.
    early = screenshot(html.resolve().as_uri(), tmp_path / "early.png", budget_ms=500)
    late = screenshot(html.resolve().as_uri(), tmp_path / "late.png", budget_ms=6000)
    assert_robot_drawn(early)
    assert_robot_drawn(late)
    moved = robot_pixels(early)["link"] ^ robot_pixels(late)["link"]
    assert moved.sum() > 500


@needs_browser
def test_live_meshcat_page_draws_the_robot(tmp_path, robot_view):
    q0 = paper_initial_configuration(robot_view.robot)
    robot_view.clear()
    robot_view.show(q0)
    img = screenshot(robot_view.url, tmp_path / "live.png", budget_ms=4000)
    assert_robot_drawn(img)
    # Hide the robot: its colours leave the page.
    robot_view.viewer[robot_view.root].set_property("visible", False)
    try:
        hidden = robot_pixels(screenshot(robot_view.url, tmp_path / "hidden.png",
                                         budget_ms=4000))
    finally:
        robot_view.viewer[robot_view.root].set_property("visible", True)
    assert hidden["link"].sum() < 20 and hidden["tip"].sum() < 5
