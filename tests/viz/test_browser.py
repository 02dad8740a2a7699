"""The viewer in a real browser: headless Chromium renders the exported page and the live server.

Both tests check that the page built a WebGL scene, that the arms are in the
picture (the screenshot changes when the arms are hidden), that the page's
animation lasts as long as the result, and that the page's pose of the
two-link payload at a key frame is the closed-form forward kinematics of the
result. The exported file is opened from disk with every non-loopback
connection sent to a dead proxy, so it renders only if it needs no network.

In CI (environment variable ``CI`` set) a missing browser is a failure;
elsewhere the tests are skipped with the reason. With
``FSMC_PIN_SAVE_SCREENSHOT=DIR`` the exported page's screenshot is saved as
``DIR/viewer_two_link.png`` (docs/img/viewer_two_link.png comes from there).
"""

from __future__ import annotations

import io
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from fsmc_pin.viz import Viewer
from tests.support.paths import DATA, load_script

pytestmark = pytest.mark.browser

DURATION = 2.0  # simulated seconds: enough motion, keeps the tests fast
FPS = 30
SEEK = 1.0  # a key frame (frame 30 at 30 fps), so the page shows it without interpolation


def _find(name: str, default: str) -> str | None:
    found = shutil.which(name)
    if found:
        return found
    return default if os.path.exists(default) else None


def _missing(reason: str):
    if os.environ.get("CI"):
        pytest.fail(f"CI: {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def driver():
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        _missing("selenium is not installed")
    chromium = _find("chromium", "/usr/bin/chromium")
    chromedriver = _find("chromedriver", "/usr/bin/chromedriver")
    if chromium is None or chromedriver is None:
        _missing("headless Chromium not found (apt-get install chromium chromium-driver)")
    profile = tempfile.mkdtemp(prefix="fsmc-pin-chromium-")
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--disable-dev-shm-usage",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--window-size=1200,800",
        # Every connection except to loopback goes to a closed port: a page
        # that needed the network would not render.
        "--proxy-server=http://127.0.0.1:9",
        f"--user-data-dir={profile}",
    ):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    drv = webdriver.Chrome(service=Service(executable_path=chromedriver), options=options)
    drv.set_page_load_timeout(60)
    yield drv
    drv.quit()
    shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture(scope="module")
def results():
    from fsmc_pin.studies.scenarios import load_scenario

    scenario = load_scenario("paper_two_link")
    return [scenario.run(label, duration=DURATION) for label in ("fsmc", "smc")]


def two_link_tip(q):
    """Closed-form tip of the paper's two-link arm (l1 = l2 = 1 m, angles from +x about -y)."""
    return np.array([np.cos(q[0]) + np.cos(q[0] + q[1]), 0.0, np.sin(q[0]) + np.sin(q[0] + q[1])])


_WAIT_JS = """
if (typeof viewer === 'undefined' || !viewer.animator) return null;
return viewer.animator.duration;
"""

_POSE_JS = """
const [label, geom] = arguments;
viewer.scene.updateMatrixWorld(true);
const root = viewer.scene_tree.find(['meshcat', label]).object;
const node = viewer.scene_tree.find(['meshcat', label, 'arm', 'visuals', geom]).object;
const inv = root.matrixWorld.clone();
if (inv.invert) { inv.invert(); } else { inv.getInverse(root.matrixWorld); }
return inv.multiply(node.matrixWorld).elements;
"""

_VISIBLE_JS = """
const [labels, visible] = arguments;
for (const label of labels) {
  viewer.scene_tree.find(['meshcat', label, 'arm']).object.visible = visible;
}
viewer.set_dirty();
"""


def _wait_for_scene(driver, timeout=60.0) -> float:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        duration = driver.execute_script(_WAIT_JS)
        if duration:
            return float(duration)
        time.sleep(0.1)
    raise AssertionError(f"the meshcat scene did not load within {timeout:g} s")


def _screenshot(driver) -> np.ndarray:
    from PIL import Image

    time.sleep(0.4)  # let the render loop draw the change
    png = driver.get_screenshot_as_png()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def _check_page(driver, results, labels) -> np.ndarray:
    """The checks shared by the file and the live page; returns the screenshot with the arms."""
    duration = _wait_for_scene(driver)
    assert duration == pytest.approx(results[0].duration, abs=1e-6)
    assert driver.execute_script(
        "const c = document.querySelector('canvas');"
        "return !!c && !!(c.getContext('webgl2') || c.getContext('webgl'));"
    ), "no WebGL canvas"
    driver.execute_script("viewer.animator.pause(); viewer.animator.seek(arguments[0]);", SEEK)
    # The pose the page shows at SEEK is the result's, by closed-form kinematics.
    for result, label in zip(results, labels):
        m = np.array(driver.execute_script(_POSE_JS, label, "mass_payload_joint"))
        pos = m.reshape(4, 4, order="F")[:3, 3]
        q = np.array([np.interp(SEEK, result.t, result.q[:, j]) for j in range(2)])
        np.testing.assert_allclose(pos, two_link_tip(q), atol=1e-4)
    with_arms = _screenshot(driver)
    driver.execute_script(_VISIBLE_JS, labels, False)
    without_arms = _screenshot(driver)
    driver.execute_script(_VISIBLE_JS, labels, True)
    changed = np.any(np.abs(with_arms - without_arms) > 24, axis=2)
    # Two 2 m arms at this camera distance cover well over 1 % of the window.
    assert changed.mean() > 0.01, f"only {changed.mean():.2%} of the pixels show the arms"
    severe = [
        e
        for e in driver.get_log("browser")
        if e["level"] == "SEVERE" and "favicon" not in e["message"]
    ]
    assert not severe, severe
    return with_arms


@pytest.mark.slow
def test_exported_html_renders_offline(driver, results, tmp_path):
    viewer = Viewer()
    labels = [viewer.add_result(r) for r in results]
    assert labels == ["fsmc", "smc"]
    path = viewer.write_html(tmp_path / "two_link.html", fps=FPS)
    driver.get(path.resolve().as_uri())
    image = _check_page(driver, results, labels)
    fetched = driver.execute_script(
        "return performance.getEntriesByType('resource').map(e => e.name);"
    )
    assert not [u for u in fetched if u.startswith(("http:", "https:"))], fetched
    out = os.environ.get("FSMC_PIN_SAVE_SCREENSHOT")
    if out:
        from PIL import Image

        Path(out).mkdir(parents=True, exist_ok=True)
        Image.fromarray(image.astype(np.uint8)).save(Path(out) / "viewer_two_link.png")


@pytest.mark.slow
def test_live_server_renders(driver, results):
    with Viewer() as viewer:
        labels = [viewer.add_result(r) for r in results]
        url = viewer.play(fps=FPS)
        assert url.startswith("http://127.0.0.1:")
        driver.get(url)
        _check_page(driver, results, labels)
    # the server is gone once the viewer is closed
    assert viewer.url is None


_MESH_JS = """
const [label, geom] = arguments;
viewer.scene.updateMatrixWorld(true);
const root = viewer.scene_tree.find(['meshcat', label]).object;
const mesh = viewer.scene_tree.find(['meshcat', label, 'arm', 'visuals', geom, '<object>']).object;
const inv = root.matrixWorld.clone();
if (inv.invert) { inv.invert(); } else { inv.getInverse(root.matrixWorld); }
const e = inv.multiply(mesh.matrixWorld).elements;
const pos = mesh.geometry.attributes.position;
const k = pos.normalized ? 1 / 32767 : 1;
const sum = [0, 0, 0];
for (let i = 0; i < pos.count; i++) {
  const x = pos.array[3 * i] * k, y = pos.array[3 * i + 1] * k, z = pos.array[3 * i + 2] * k;
  for (let r = 0; r < 3; r++) { sum[r] += e[r] * x + e[4 + r] * y + e[8 + r] * z + e[12 + r]; }
}
return {count: pos.count, normals: mesh.geometry.attributes.normal.count,
        centre: sum.map(s => s / pos.count)};
"""


def _chain_origins_and_axes(q):
    """Link origins and z axes of tests/data/make_chain_arm.py's chain at q (closed form)."""
    rot, pos, out = np.eye(3), np.zeros(3), []
    for i, qi in enumerate(q):
        pos = pos + rot @ np.array([0.0, 0.0, 0.0 if i == 0 else 0.1])
        c, s = np.cos(qi), np.sin(qi)
        if i % 2 == 0:
            step = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        else:
            step = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
        rot = rot @ step
        out.append((pos, rot[:, 2]))
    return out


@pytest.mark.slow
def test_shared_meshes_render_in_every_run(driver, tmp_path):
    from fsmc_pin import load_robot

    chain = load_script(DATA / "make_chain_arm.py")
    robot = load_robot(chain.write_chain_arm(tmp_path, joints=6, subdivisions=3))
    t = np.arange(0.0, DURATION + 1e-9, 1e-3)
    q = np.column_stack([0.4 * np.sin((1 + 0.3 * k) * t) for k in range(6)])
    viewer = Viewer()
    viewer.add(robot, t, q, q, label="a")
    viewer.add(robot, t, -q, q, label="b")  # drawn from the arrays of run a
    driver.get(viewer.write_html(tmp_path / "chain.html", fps=FPS).resolve().as_uri())
    assert _wait_for_scene(driver) == pytest.approx(DURATION, abs=1e-6)
    driver.execute_script("viewer.animator.pause(); viewer.animator.seek(arguments[0]);", SEEK)
    for label, qq in (("a", q), ("b", -q)):
        theta = [np.interp(SEEK, t, qq[:, j]) for j in range(6)]
        for i, (origin, z_axis) in enumerate(_chain_origins_and_axes(theta)):
            got = driver.execute_script(_MESH_JS, label, f"l{i}_0")
            assert got["count"] == 642 and got["normals"] == 642  # computed by the page
            # the ellipsoid's centre is 0.05 m along the link's z axis
            np.testing.assert_allclose(got["centre"], origin + 0.05 * z_axis, atol=1e-4)
    with_arms = _screenshot(driver)
    for label in ("a", "b"):
        driver.execute_script(_VISIBLE_JS, [label], False)
        without = _screenshot(driver)
        driver.execute_script(_VISIBLE_JS, [label], True)
        changed = np.any(np.abs(with_arms - without) > 24, axis=2)
        assert changed.mean() > 0.002, f"run {label}: {changed.mean():.2%} of the pixels"
    severe = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert not [e for e in severe if "favicon" not in e["message"]], severe
