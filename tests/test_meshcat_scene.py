"""The task's Meshcat scene: world mapping, the published values, and the recording rendered
in headless Chromium."""

import math
import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from _meshcat import RecordingMeshcat
from pydrake.geometry import Meshcat
from pydrake.multibody.plant import MultibodyPlant

from mpfc_drake.admittance import ForceDirection
from mpfc_drake.cli import main
from mpfc_drake.config import load_scenario
from mpfc_drake.paths import make_path
from mpfc_drake.robot import TOOL_FRAME, RobotModel, add_robot
from mpfc_drake.systems.meshcat_scene import PREFIX, TaskScene, plane_to_world

SCENE_PATHS = ("path", "updated_path", "environment", "force", "prediction")
CHROMIUM = "/usr/bin/chromium"


def test_plane_to_world_is_the_plants_tool_position():
    """(y1, y2) -> world agrees with the MultibodyPlant's tool_tip frame."""
    robot = RobotModel(tool_length=0.06)
    plant = MultibodyPlant(0.0)
    add_robot(plant, 0.06)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    for q in ([0.3, 0.9], [-0.7, 1.4], [1.1, -0.4]):
        plant.SetPositions(context, q)
        p_W = plant.GetFrameByName(TOOL_FRAME).CalcPoseInWorld(context).translation()
        np.testing.assert_allclose(plane_to_world(robot, robot.tool_position(q))[0], p_W,
                                   atol=1e-12)


def test_scene_publishes_updated_path_force_and_prediction():
    s = load_scenario("circle_force")
    path = make_path(s.path)
    direction = ForceDirection(path, "normal")
    robot = RobotModel()
    mc = RecordingMeshcat()
    N1, nx = 4, 8
    scene = TaskScene(mc, robot, path, 0.03, (1.0, lambda theta: 0.0), direction, (N1, nx),
                      force_scale_m_per_N=0.01, pieces=12)
    context = scene.CreateDefaultContext()
    q = robot.inverse_kinematics(path.position(-6.0))
    theta, gamma = -6.0, 2e-3
    f = np.array([-3.0, 4.0])  # 5 N on the tool
    X = np.zeros((N1, nx))
    X[:, :2] = q + 0.01 * np.arange(N1)[:, None]
    scene.GetInputPort("tool_position").FixValue(context, robot.tool_position(q))
    scene.GetInputPort("force").FixValue(context, f)
    scene.GetInputPort("reference").FixValue(context, [theta, 0.1, gamma, 0.0])
    scene.GetInputPort("predicted_trajectory").FixValue(context, X.ravel())
    scene.ForcedPublish(context)

    assert {f"{PREFIX}/path", f"{PREFIX}/environment", f"{PREFIX}/force/shaft"} <= mc.objects
    # updated path: every piece moved by gamma d(theta_mid) (4.39), in the x-z plane
    piece_theta = np.linspace(path.theta_min, path.theta_max, 49)[2:-1:4]
    for i, th in enumerate(piece_theta):
        shift = mc.transforms[f"{PREFIX}/updated_path/piece_{i:03d}"].translation()
        np.testing.assert_allclose(shift, np.insert(gamma * direction(th), 1, 0.0), atol=1e-15)
    ref = mc.transforms[f"{PREFIX}/updated_path/reference"].translation()
    np.testing.assert_allclose(ref, plane_to_world(robot, path.offset(theta, gamma))[0])
    # force arrow: from the tool, along f, 0.01 m/N * 5 N long
    X_force = mc.transforms[f"{PREFIX}/force"]
    np.testing.assert_allclose(X_force.translation(),
                               plane_to_world(robot, robot.tool_position(q))[0], atol=1e-12)
    np.testing.assert_allclose(X_force.rotation().col(2), [-0.6, 0.0, 0.8], atol=1e-12)
    assert mc.properties[(f"{PREFIX}/force/shaft", "scale")] == pytest.approx([1, 1, 0.05])
    np.testing.assert_allclose(mc.transforms[f"{PREFIX}/force/head"].translation(),
                               [0, 0, 0.05])
    # prediction: the tool at each planned q
    for j in range(N1):
        np.testing.assert_allclose(
            mc.transforms[f"{PREFIX}/prediction/node_{j:03d}"].translation(),
            plane_to_world(robot, robot.tool_position(X[j, :2]))[0], atol=1e-12)
    assert mc.properties[(f"{PREFIX}/prediction", "visible")] is True
    # the camera looks along +y at the path's centre
    camera, target = mc.camera
    np.testing.assert_allclose(target[[0, 2]], robot.origin[[0, 2]] + s.path.center, atol=1e-3)
    assert camera[1] < target[1] and math.isclose(camera[0], target[0])


def test_live_session_has_the_scene_paths():
    """A live Meshcat (no recording file) gets the /mpfc scene too."""
    from mpfc_drake.diagram import make_diagram
    from mpfc_drake.simulate import simulate

    s = load_scenario("circle_force")
    meshcat = Meshcat()
    parts = make_diagram(s, meshcat=meshcat)
    simulate(s, duration=0.03, meshcat=meshcat, parts=parts)
    for name in SCENE_PATHS:
        assert meshcat.HasPath(f"{PREFIX}/{name}"), name
    assert meshcat.HasPath("/drake/visualizer")


def _colour_fractions(png: Path) -> dict[str, float]:
    from matplotlib.image import imread

    img = (255 * imread(png)[..., :3]).astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return {
        "path": float(np.mean((b > 150) & (b - r > 80) & (b - g > 40))),  # PATH_RGBA blue
        "arm": float(np.mean((r > 170) & (r - b > 70) & (g > 70) & (g < 200))),  # URDF orange
        "force": float(np.mean((r > 150) & (r - g > 90) & (r - b > 90))),  # FORCE_RGBA red
        "std": float(img.std()),
    }


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    """DIR of `simulate circle_force --duration 0.3 --meshcat --out DIR`."""
    out = tmp_path_factory.mktemp("meshcat") / "run"
    assert main(["simulate", "circle_force", "--duration", "0.3", "--meshcat",
                 "--out", str(out)]) == 0
    return out


def test_recording_animates_the_scene(recording):
    """The animation in meshcat.html (Drake's msgpack commands) moves the updated path, the
    force arrow and the prediction over the run, and ends on the logged force."""
    import base64
    import re

    msgpack = pytest.importorskip("msgpack")
    page = (recording / "meshcat.html").read_text()
    commands = [msgpack.unpackb(base64.b64decode(b)) for b in re.findall(
        r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"', page)]
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    tracks = {(a["path"], t["name"]): t["keys"] for a in animation["animations"]
              for t in a["clip"]["tracks"]}
    for key in ((f"{PREFIX}/updated_path/piece_000", ".position"),
                (f"{PREFIX}/updated_path/reference", ".position"),
                (f"{PREFIX}/force", ".position"), (f"{PREFIX}/force/shaft", ".scale"),
                (f"{PREFIX}/prediction/node_000", ".position")):
        values = np.array([k["value"] for k in tracks[key]])
        assert len(values) >= 8 and np.ptp(values, axis=0).max() > 1e-5, key  # it moves
    with np.load(recording / "log.npz") as log:
        f_last = np.linalg.norm(log["f_measured"][-1])
        gamma_last = log["gamma"][-1]
    assert tracks[(f"{PREFIX}/force/shaft", ".scale")][-1]["value"][2] == pytest.approx(
        0.005 * f_last, rel=0.05)  # 5 mm per N; the last publish is within a few periods
    shift = np.linalg.norm(tracks[(f"{PREFIX}/updated_path/piece_000", ".position")][-1]
                           ["value"])
    assert shift == pytest.approx(abs(gamma_last), rel=0.05)


def _screenshot(page: Path, shot: Path, tmp_path: Path, timeout_s: float) -> bool:
    """One headless Chromium screenshot of ``page`` into ``shot``; False if it hung unrendered.

    Chromium runs in its own process group, killed whole on a timeout, so no renderer or
    zygote outlives the test."""
    profile = tempfile.mkdtemp(prefix="chromium-", dir=tmp_path)
    proc = subprocess.Popen(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
         "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", f"--user-data-dir={profile}",
         f"--screenshot={shot}", "--window-size=800,600", "--virtual-time-budget=5000",
         page.as_uri()],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    finally:
        shutil.rmtree(profile, ignore_errors=True)
    return shot.exists() and shot.stat().st_size > 0  # rendered, even if it then hung on exit


@pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="needs /usr/bin/chromium (.ci/run)")
def test_recording_renders_path_and_arm_in_headless_chromium(recording, tmp_path):
    shot = tmp_path / "shot.png"
    # A freshly installed Chromium has hung before rendering on its first launches (no
    # screenshot after 90 s, the next launch 6 s): three launches, each with a fresh profile.
    attempts = 3
    if not any(_screenshot(recording / "meshcat.html", shot, tmp_path, 60.0)
               for _ in range(attempts)):
        pytest.skip(f"headless Chromium hung {attempts} times without rendering the page")
    c = _colour_fractions(shot)
    assert c["std"] > 20, c  # not a blank page
    assert c["path"] > 2e-4, c  # the blue path tube (~0.14 % of the pixels)
    assert c["arm"] > 5e-3, c  # the arm's orange links (~2.8 %; 0.2 % seen from afar)
    assert c["force"] > 2e-5, c  # the red force arrow (~0.03 %)
