"""The viewer in a real headless browser, and the USD export read back with pxr."""

import io
import os
import socket
import threading
import time

import numpy as np
import pytest

from warp_nutbolt.assets.nut_bolt_mesh import cached_mesh
from warp_nutbolt.cli.main import main
from warp_nutbolt.config.sim import NutBoltSpec
from warp_nutbolt.io.episode_file import read_episode

CHROMIUM = "/usr/bin/chromium"
NEWTON_AIM_DELAY_S = 6.0
"""Newton's own connect callback is held this long, so its default view reaches the browser
after ours did, as it can on a loaded machine (a CI run once ended on Newton's view)."""


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    path = tmp_path_factory.mktemp("viewer") / "demo.npz"
    assert main(["record", "--scripted", "--grasps", "1", "--out", str(path)]) == 0
    return path


def test_usd_export_matches_the_episode(episode, tmp_path):
    from pxr import Usd, UsdGeom

    out = tmp_path / "demo.usda"
    assert main(["export-usd", str(episode), str(out)]) == 0
    ep = read_episode(episode)
    stage = Usd.Stage.Open(str(out))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == pytest.approx(20.0)
    nut = stage.GetPrimAtPath("/root/threaded/nut")
    assert nut.IsValid() and stage.GetPrimAtPath("/root/threaded/bolt").IsValid()
    assert len(UsdGeom.Mesh(nut).GetPointsAttr().Get()) == len(cached_mesh("nut", NutBoltSpec()).vertices)
    xf = UsdGeom.Xformable(nut)
    assert xf.GetTimeSamples() == [float(k) for k in range(ep.frames)]
    body = ep.metadata["nut_body"]
    for k in (0, ep.frames // 2, ep.frames - 1):
        m = xf.ComputeLocalToWorldTransform(Usd.TimeCode(k))
        recorded = ep["body_q"][0, k, body]
        np.testing.assert_allclose(np.array(m.ExtractTranslation()), recorded[:3], atol=1e-6)
        q = m.ExtractRotationQuat()
        quat = np.array([*q.GetImaginary(), q.GetReal()])
        assert min(np.abs(quat - recorded[3:]).max(), np.abs(quat + recorded[3:]).max()) < 1e-5
    # Newton's shapes are there too, one prim per collision shape.
    assert stage.GetPrimAtPath("/root/model/shapes").IsValid()
    static = tmp_path / "scene.usd"
    assert main(["export-usd", str(episode), str(static), "--scene-only"]) == 0
    assert UsdGeom.Xformable(Usd.Stage.Open(str(static)).GetPrimAtPath("/root/threaded/nut")).GetTimeSamples() == []
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def test_view_misuse_exits_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["view", str(tmp_path / "none.npz")])
    assert info.value.code == 2 and "no such episode file" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["export-usd", str(tmp_path / "none.npz"), str(tmp_path / "x.txt")])
    assert info.value.code == 2


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def canvas_pixels(page) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(page.locator("canvas").first.screenshot())).convert("L"), dtype=float)


def test_viewer_in_a_real_browser(episode, tmp_path, monkeypatch):
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"no chromium at {CHROMIUM}: install Debian's chromium package to run the browser test")
    from newton.viewer import ViewerViser
    from playwright.sync_api import sync_playwright

    newton_aimed = threading.Event()
    newton_connect = ViewerViser._handle_client_connect

    def late_newton_connect(self, client):
        time.sleep(NEWTON_AIM_DELAY_S)
        newton_connect(self, client)
        newton_aimed.set()

    monkeypatch.setattr(ViewerViser, "_handle_client_connect", late_newton_connect)

    from warp_nutbolt.viewer.app import EpisodeViewer

    viewer = EpisodeViewer(episode, port=free_port(), verbose=False)
    assert viewer.url.startswith("http://127.0.0.1:")  # local unless told otherwise
    server = threading.Thread(target=viewer.run, kwargs={"seconds": 120}, daemon=True)
    server.start()
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"])
            page = browser.new_page(viewport={"width": 1000, "height": 700})
            page.goto(viewer.url)
            page.wait_for_selector("canvas", timeout=60_000)
            page.wait_for_timeout(4000)
            before = canvas_pixels(page)
            assert before.std() > 10, "the 3D canvas is blank"
            # Only this app's controls: Newton's live-simulation panel is gone, the framing is ours.
            assert page.get_by_role("button", name="Step").count() == 0 and page.get_by_text("Show Cloth").count() == 0
            assert page.get_by_role("button", name="Whole arm").count() == 1
            # It opens aimed at the nut, from 0.22 m.
            ep = read_episode(episode)
            nut = ep["body_q"][0, 0, ep.metadata["nut_body"], :3] + viewer.scene.origin
            (client,) = viewer.server.get_clients().values()
            # Newton's viewer aims new browsers at its default view too, here late; ours must win.
            assert newton_aimed.wait(30)
            deadline = time.monotonic() + 15
            while not np.allclose(client.camera.look_at, nut, atol=1e-3) and time.monotonic() < deadline:
                page.wait_for_timeout(200)
            np.testing.assert_allclose(client.camera.look_at, nut, atol=1e-3)
            assert np.linalg.norm(np.asarray(client.camera.position) - nut) == pytest.approx(0.2154, abs=1e-3)
            timeline = page.get_by_role("slider").nth(1)  # speed, then the frame timeline
            assert timeline.get_attribute("aria-valuemax") == str(read_episode(episode).frames - 1)
            timeline.focus()
            timeline.press("End")
            deadline = time.monotonic() + 10
            while viewer.frame != read_episode(episode).frames - 1 and time.monotonic() < deadline:
                page.wait_for_timeout(100)
            assert viewer.frame == read_episode(episode).frames - 1
            # The browser redraws once the new transforms arrive: on a cold machine (a fresh
            # browser, first-use kernel compiles in the server) that took more than 2.5 s.
            deadline = time.monotonic() + 30
            while True:
                page.wait_for_timeout(500)
                after = canvas_pixels(page)
                if (np.abs(after - before) > 10).mean() > 0.01 or time.monotonic() > deadline:
                    break
            page.screenshot(path=str(tmp_path / "viewer.png"))
            # Play at the last frame starts the episode again.
            page.get_by_role("button", name="Play / pause").click()
            deadline = time.monotonic() + 10
            while not (viewer.playing and viewer.frame < ep.frames - 1) and time.monotonic() < deadline:
                page.wait_for_timeout(100)
            assert viewer.playing and viewer.frame < ep.frames - 1
            browser.close()
        changed = (np.abs(after - before) > 10).mean()
        assert changed > 0.01, f"only {changed:.4f} of the canvas changed after moving the timeline"
        assert (tmp_path / "viewer.png").stat().st_size > 10_000
    finally:
        viewer.stop()
