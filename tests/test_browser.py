"""The MeshCat animation: exported HTML drawn in real headless Chromium, and the live server.

Chromium is Debian's (/usr/bin/chromium, driven by Playwright; no browser download). Without
it the browser tests are skipped, unless the environment variable CI is set: then they fail.
"""

from __future__ import annotations

import dataclasses
import io
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import urllib.request
import warnings
from pathlib import Path

import numpy as np
import pytest

from replearn.errors import ReplearnWarning
from replearn.runs.api import run
from replearn.viz import build_scene, export_html, robot_geometry, serve

#: a thesis reproduction, a notebook or a browser: run by CI, left out of `-m "not slow"`.
pytestmark = pytest.mark.slow

CHROMIUM = Path("/usr/bin/chromium")
# Tried here: WebGL draws with all of these (the swiftshader ones are what make it work
# without a GPU on other machines); the rest keep the browser off the network.
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
]
VIEWPORT = {"width": 800, "height": 600}


def _browser_missing() -> str | None:
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the playwright package is not installed (pip install -e '.[test]')"
    if not CHROMIUM.exists() and shutil.which("chromium") is None:
        return "chromium is not installed (apt-get install chromium)"
    return None


@pytest.fixture(scope="module")
def browser():
    reason = _browser_missing()
    if reason:
        if os.environ.get("CI"):
            pytest.fail(f"CI is set but {reason}")
        pytest.skip(reason)
    from playwright.sync_api import sync_playwright

    executable = str(CHROMIUM) if CHROMIUM.exists() else shutil.which("chromium")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=executable, args=CHROMIUM_FLAGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def arm_history():
    return run("two_link_ch4", trials=3, duration=0.5, keep="all")  # three trials to animate


@pytest.fixture(scope="module")
def panda_history():
    return run("panda", trials=2, duration=0.5)


@pytest.fixture(scope="module")
def arm_html(arm_history, tmp_path_factory):
    return export_html(arm_history, tmp_path_factory.mktemp("arm") / "arm.html")


@pytest.fixture(scope="module")
def panda_html(panda_history, tmp_path_factory):
    return export_html(panda_history, tmp_path_factory.mktemp("panda") / "panda.html")


class _Page:
    """A page of the exported file, opened with every non-local request refused."""

    def __init__(self, browser, url: str) -> None:
        self.page = browser.new_page(viewport=VIEWPORT)
        self.remote: list[str] = []
        self.errors: list[str] = []

        def route(r):
            if r.request.url.startswith(("file:", "data:")) or "127.0.0.1" in r.request.url:
                r.continue_()
            else:
                self.remote.append(r.request.url)
                r.abort()

        self.page.route("**/*", route)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.goto(url)

    def ready(self) -> None:
        self.page.wait_for_function("window.replearnReady === true", timeout=120_000)
        self.page.evaluate("viewer.animator.pause(); viewer.animator.seek(0); viewer.set_dirty()")
        # The translucent ghost covers the robot where it tracks well, and the world axes'
        # x line is orange too: look at the robot alone.
        self.set_visible(GHOST, False)
        self.set_visible(["Axes"], False)

    def pixels(self) -> np.ndarray:
        from PIL import Image

        # Two animation frames so that the renderer has drawn what was set.
        self.page.evaluate(
            "new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"
        )
        png = self.page.screenshot()
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)

    def set_visible(self, path: list[str], visible: bool) -> None:
        self.page.evaluate(
            "([p, v]) => { viewer.scene_tree.find(p).object.visible = v; viewer.set_dirty(); }",
            [path, visible],
        )

    def close(self) -> None:
        self.page.close()


def _orange(rgb: np.ndarray) -> np.ndarray:
    """Pixels of the thesis arms' links (rgba 0.95 0.55 0.1, shaded): red high, blue low."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return (r > 150) & (b < 90) & (r - b > 110) & (g > 0.35 * r) & (g < 0.85 * r)


ROBOT = ["meshcat", "robot"]
GHOST = ["meshcat", "ghost"]


def test_exported_html_needs_no_network(arm_html):
    text = arm_html.read_text()
    assert not re.search(r"<script[^>]*\bsrc\s*=", text, re.I)
    assert not re.search(r"""(src|href)\s*=\s*["']?https?://""", text, re.I)
    assert "MeshCat.Viewer" in text


def test_thesis_arm_is_drawn_in_chromium(browser, arm_html):
    page = _Page(browser, arm_html.as_uri())
    try:
        page.ready()
        shown = page.pixels()
        page.set_visible(ROBOT, False)
        hidden = page.pixels()
    finally:
        page.close()
    assert page.errors == [] and page.remote == []
    orange = int(_orange(shown).sum())
    # The two 0.5 m links at this zoom cover thousands of pixels; with the robot hidden
    # (paths, label, grid stay) nearly none of them are orange.
    assert orange > 1000, orange
    assert int(_orange(hidden).sum()) < orange / 20
    assert shown.std() > 10  # not a blank canvas


def test_panda_is_drawn_in_chromium(browser, panda_html):
    page = _Page(browser, panda_html.as_uri())
    try:
        page.ready()
        shown = page.pixels()
        page.set_visible(ROBOT, False)
        hidden = page.pixels()
        meshes = page.page.evaluate(
            """() => { let n = 0; viewer.scene_tree.find(["meshcat", "robot"]).object
                 .traverse(o => { if (o.isMesh) n += o.geometry.attributes.position.count; });
               return n; }"""
        )
    finally:
        page.close()
    assert page.errors == [] and page.remote == []
    changed = int((np.abs(shown - hidden).sum(axis=2) > 60).sum())
    # The Panda's meshes cover a good part of the 800 x 600 view (about 5 % here).
    assert changed > 0.02 * shown.shape[0] * shown.shape[1], changed
    assert meshes > 10_000  # its Collada meshes were loaded, not stand-in shapes


def test_animation_plays_the_trials_one_after_another(browser, arm_html, arm_history):
    page = _Page(browser, arm_html.as_uri())
    try:
        page.ready()
        duration = arm_history.duration
        slot = duration + 0.5  # trial, then the hold
        states = page.page.evaluate(
            """(times) => times.map(t => {
                 viewer.animator.seek(t);
                 const label = k => viewer.scene_tree.find(
                     ["meshcat", "labels", "trial" + k]).object.visible;
                 const link = viewer.scene_tree.find(
                     ["meshcat", "robot", "visuals", "link2_0"]).object.position.toArray();
                 return {labels: [label(1), label(2), label(3)], link: link};
               })""",
            [0.0, 0.5 * duration, slot + 0.1, 2 * slot + 0.1, slot - 0.05],
        )
        total = page.page.evaluate("viewer.animator.duration")
    finally:
        page.close()
    assert [s["labels"] for s in states[:4]] == [
        [True, False, False],
        [True, False, False],
        [False, True, False],
        [False, False, True],
    ]
    assert np.linalg.norm(np.subtract(states[0]["link"], states[1]["link"])) > 0.05  # it moves
    assert total == pytest.approx(3 * slot, abs=0.05)
    # The pose held at the end of trial 1 is the one trial 1 ended in. (The scene is shifted
    # so that the camera looks at the centre of the motion: compare displacements.)
    start = _link2_world(arm_history, arm_history[0].q[0])
    end = _link2_world(arm_history, arm_history[0].q[-1])
    np.testing.assert_allclose(
        np.subtract(states[4]["link"], states[0]["link"]), end - start, atol=1e-6
    )


def _link2_world(history, q):
    import pinocchio as pin

    robot = history.true_robot
    geometry = robot_geometry(robot)
    data = geometry.model.createData()
    pin.forwardKinematics(geometry.model, data, robot.configuration(q))
    obj = geometry.visual.geometryObjects[geometry.visual.getGeometryId("link2_0")]
    return (data.oMi[obj.parentJoint] * obj.placement).translation


def test_live_server_on_localhost_draws_the_robot(browser, arm_history):
    view = serve(arm_history)
    try:
        assert re.match(r"^http://127\.0\.0\.1:\d+/static/$", view.url), view.url
        page = _Page(browser, view.url)
        try:
            page.page.wait_for_function(
                """() => typeof viewer !== "undefined" && viewer.scene_tree.find(
                     ["meshcat", "robot", "visuals", "link1_0"]).object.children.length > 0""",
                timeout=60_000,
            )
            page.page.evaluate("viewer.animator.pause(); viewer.set_dirty()")
            shown = page.pixels()
        finally:
            page.close()
    finally:
        proc = view.visualizer.window.server_proc
        view.close()
    assert proc.poll() is not None  # the server is stopped
    assert int(_orange(shown).sum()) > 1000


def test_cli_view_prints_a_localhost_url_and_stops_on_ctrl_c():
    proc = subprocess.Popen(
        [sys.executable, "-m", "replearn.cli", "run", "--trials", "1", "--duration", "0.3",
         "--quiet", "--view"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        url = None
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and url is None:
            line = proc.stdout.readline()
            if not line:
                break
            m = re.search(r"(http://\S+)", line)
            url = m.group(1) if m else None
        assert url is not None and url.startswith("http://127.0.0.1:"), proc.stderr.read()
        with urllib.request.urlopen(url, timeout=10) as response:  # the local server answers
            assert b"meshcat" in response.read().lower()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0
        with pytest.raises(OSError):  # and is gone with the command
            urllib.request.urlopen(url, timeout=5)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_missing_mesh_is_skipped_with_a_warning(tmp_path):
    urdf = tmp_path / "mesh_arm.urdf"
    urdf.write_text(
        """<?xml version="1.0"?>
<robot name="mesh_arm">
  <link name="base"/>
  <link name="link1">
    <inertial><origin xyz="0.2 0 0"/><mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="package://nowhere/meshes/link1.dae"/></geometry></visual>
    <visual><origin xyz="0.2 0 0"/><geometry><box size="0.4 0.05 0.05"/></geometry></visual>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/>
    <axis xyz="0 0 1"/><limit effort="50" velocity="5" lower="-3" upper="3"/></joint>
</robot>
"""
    )
    history = run(str(urdf), trials=1, duration=0.2)
    with pytest.warns(ReplearnWarning, match="link1.dae"):
        path = export_html(history, tmp_path / "mesh_arm.html")
    with pytest.warns(ReplearnWarning, match="not drawn"):
        geometry = robot_geometry(history.true_robot)
    kinds = [type(g.geometry).__name__ for g in geometry.visual.geometryObjects]
    assert kinds == ["Box"]  # the box stays
    assert path.stat().st_size > 100_000


def test_robot_made_in_python_is_drawn_as_a_stick_figure(tmp_path):
    from replearn.model.planar_arm import planar_arm

    history = run(planar_arm([1.0, 1.0], [0.5, 0.4]), trials=1, duration=0.2)
    geometry = robot_geometry(history.true_robot)
    assert geometry.skeleton
    # a sphere per joint (with the base) and a rod per link and to the tool frame
    assert geometry.visual.ngeoms == 3 + 2
    assert export_html(history, tmp_path / "stick.html").stat().st_size > 100_000


def _animation(vis):
    (message,) = [m for m in vis.window.messages if m["type"] == "set_animation"]
    return {a["path"]: a["clip"] for a in message["animations"]}


def _track(clip, name):
    (track,) = [t for t in clip["tracks"] if t["name"] == name]
    return track["keys"]


def test_force_arrows_at_the_end_effector(arm_history):
    trials = []
    for k, trial in enumerate(arm_history.trials):
        n = trial.t.size
        force = np.column_stack([np.linspace(0, 10 + k, n), np.zeros(n), -np.linspace(0, 5, n)])
        desired = np.tile([10.0, 0.0, 0.0], (n, 1))
        trials.append(dataclasses.replace(trial, force=force, force_desired=desired))
    history = dataclasses.replace(arm_history, trials=trials)
    vis = build_scene(history, fps=20, force_scale=0.01)
    clips = _animation(vis)
    measured = clips["/meshcat/forces/measured"]
    scales = _track(measured, ".scale")
    positions = _track(measured, ".position")
    # Trial 1's keyframes: every 50th sample at dt = 1 ms and 20 frames per second.
    trial = history[0]
    robot = history.true_robot
    for key_s, key_p in zip(scales[1:10], positions[1:10], strict=True):
        i = int(round(key_s["time"] / 20 / history.dt))
        assert key_s["value"][1] == pytest.approx(0.01 * np.linalg.norm(trial.force[i]))
        np.testing.assert_allclose(key_p["value"], robot.frame_position(trial.q[i]), atol=1e-9)


def test_force_with_one_component_needs_its_direction(arm_history):
    trials = [
        dataclasses.replace(t, force=np.full((t.t.size, 1), 4.0)) for t in arm_history.trials[:1]
    ]
    history = dataclasses.replace(arm_history, trials=trials)
    with pytest.warns(ReplearnWarning, match="force_axes"):
        vis = build_scene(history)
    assert "/meshcat/forces/measured" not in _animation(vis)
    resolved = dataclasses.replace(history.resolved, force_axes=np.array([[0.0, 0.0, -1.0]]))
    history = dataclasses.replace(history, resolved=resolved)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ReplearnWarning)
        vis = build_scene(history)
    assert "/meshcat/forces/measured" in _animation(vis)
