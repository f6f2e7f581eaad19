"""`hsi-sim view` in headless Chromium: type an instruction, press Run, watch the character move and grasp.

Chromium draws Studio's web viewer with software WebGL (SwiftShader), a few frames a second on
this machine, so every step waits in real time on the session's status file (``--status``)
rather than on the page. Screenshots go to ``out/view_test/`` (looked at by whoever changes the
viewer). Skipped, with the reason, where Chromium, its driver or selenium is missing (the
bootstrap installs them when root); the API-level test of the session runs everywhere
(tests/test_live.py)."""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SHOTS = ROOT / "out" / "view_test"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver") or ("/usr/bin/chromedriver" if Path("/usr/bin/chromedriver").exists() else None)
TEXT = "pick up the cup"


def _missing() -> str | None:
    if CHROMIUM is None:
        return "Debian's chromium is not installed (scripts/bootstrap.sh installs it when run as root)"
    if DRIVER is None:
        return "chromium-driver is not installed (scripts/bootstrap.sh installs it when run as root)"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[dev]')"
    return None


pytestmark = pytest.mark.skipif(_missing() is not None, reason=str(_missing()))


def _listening(port: int) -> list[str]:
    """Local addresses of the LISTEN sockets on ``port`` (from /proc/net/tcp and tcp6)."""
    found = []
    for name in ("tcp", "tcp6"):
        path = Path("/proc/net") / name
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            cols = line.split()
            local, state = cols[1], cols[3]
            addr, p = local.rsplit(":", 1)
            if state == "0A" and int(p, 16) == port:
                raw = bytes.fromhex(addr)
                if len(raw) == 4:
                    found.append(socket.inet_ntop(socket.AF_INET, raw[::-1]))
                else:
                    words = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
                    found.append(socket.inet_ntop(socket.AF_INET6, words))
    return found


class Status:
    def __init__(self, path: Path, proc: subprocess.Popen) -> None:
        self.path, self.proc = path, proc

    def read(self) -> dict:
        try:
            return json.loads(self.path.read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            return {}

    def wait(self, what: str, ok, timeout: float) -> dict:
        end = time.time() + timeout
        while time.time() < end:
            s = self.read()
            if s and ok(s):
                return s
            if self.proc.poll() is not None:
                raise AssertionError(f"hsi-sim view exited ({self.proc.returncode}) while waiting for {what}")
            time.sleep(0.5)
        raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}; last status: "
                             f"{ {k: s.get(k) for k in ('generated', 'playhead', 'instruction', 'messages')} }")


def _shot(driver, name: str) -> np.ndarray:
    import imageio.v3 as iio

    from selenium.common.exceptions import TimeoutException

    SHOTS.mkdir(parents=True, exist_ok=True)
    path = SHOTS / name
    for attempt in range(6):  # a software-rendered frame can take longer than the driver's 10 s for a picture
        try:
            driver.save_screenshot(str(path))
            break
        except TimeoutException:
            if attempt == 5:
                raise
            time.sleep(5)
    return iio.imread(path)[..., :3].astype(np.int16)


def test_view_in_headless_chromium(tmp_path):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    status_file = tmp_path / "status.json"
    log = open(tmp_path / "view.log", "w")
    proc = subprocess.Popen([sys.executable, "-m", "hsi_sim.cli.main", "view", "living_room_01", "--lite",
                             "--status", str(status_file), "--seconds", "900"], cwd=ROOT, stdout=log,
                            stderr=subprocess.STDOUT)
    driver = None
    try:
        st = Status(status_file, proc)
        s = st.wait("the viewer's URL", lambda s: s.get("url"), 240)
        port = int(s["url"].rsplit(":", 1)[1].strip("/"))
        assert s["url"].startswith("http://127.0.0.1:")
        assert _listening(port) == ["127.0.0.1"], _listening(port)  # bound to loopback only

        opts = webdriver.ChromeOptions()
        opts.binary_location = CHROMIUM
        for a in ("--headless=new", "--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader-webgl",
                  "--window-size=1100,720", "--disable-dev-shm-usage"):
            opts.add_argument(a)
        driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
        driver.command_executor.client_config.timeout = 300
        driver.get(s["url"])
        st.wait("the panel", lambda s: "run" in s.get("rects", {}) and "instruction" in s.get("rects", {}), 240)

        def scene_drawn() -> bool:  # the model is downloaded and drawn: the 3-D view is no longer black
            img = _shot(driver, "0_loading.png")
            h, w = img.shape[:2]
            return float(img[h // 4: 3 * h // 4, w // 4: w // 2].mean()) > 30
        end = time.time() + 300
        while not scene_drawn():
            assert time.time() < end, "the page never drew the scene"
            time.sleep(2)

        def click(name: str) -> None:
            r = st.read()["rects"][name]
            x, y = (r[0] + r[2]) / 2, (r[1] + r[3]) / 2
            for kind in ("mouseMoved", "mousePressed", "mouseReleased"):
                driver.execute_cdp_cmd("Input.dispatchMouseEvent",
                                       {"type": kind, "x": x, "y": y, "button": "left", "clickCount": 1})

        click("instruction")
        for ch in TEXT:  # real key presses (key down with its text, key up), as a keyboard sends them
            code = "Space" if ch == " " else f"Key{ch.upper()}"
            key = {"key": ch, "code": code, "windowsVirtualKeyCode": ord(ch.upper())}
            driver.execute_cdp_cmd("Input.dispatchKeyEvent", {"type": "keyDown", "text": ch, **key})
            driver.execute_cdp_cmd("Input.dispatchKeyEvent", {"type": "keyUp", **key})
        st.wait("the typed instruction", lambda s: s.get("instruction") == TEXT, 240)
        before = st.read()
        first = _shot(driver, "1_typed.png")
        click("run")
        s = st.wait("the first generated frames", lambda s: s["generated"] > before["generated"] + 40, 240)
        poses = [np.array(s["joints"])]
        h, w = first.shape[:2]
        view = (slice(h // 8, 7 * h // 8), slice(w // 4, 3 * w // 4))

        def changed(img) -> float:  # the fraction of the 3-D view's pixels that changed since Run
            return float((np.abs(img[view] - first[view]).max(axis=-1) > 40).mean())
        # the page draws a few frames a second at best (software WebGL): poll its pictures, in real time
        fractions, end, k = [], time.time() + 300, 0
        while time.time() < end:
            fractions.append(changed(_shot(driver, f"2_moving_{k % 4}.png")))
            poses.append(np.array(st.read()["joints"]))
            k += 1
            if fractions[-1] > 0.002 and st.read()["grasped"]:
                break
            time.sleep(2)
        s = st.wait("the grasp", lambda s: s["grasped"], 300)
        fractions.append(changed(_shot(driver, "3_grasped.png")))
        poses.append(np.array(s["joints"]))
        # the character moved (its joints in the frames on screen: it bends down to the table) and the page's
        # pictures changed with it
        assert max(float(np.linalg.norm(p - poses[0], axis=1).max()) for p in poses[1:]) > 0.15
        assert max(fractions) > 0.002, fractions
        assert s["grasped"] == [TEXT]
        assert any(e["kind"] == "finished" and e["instruction"] == TEXT for e in s["events"])
        (SHOTS / "status_after_grasp.json").write_text(json.dumps(s, indent=1))  # its first_frame_s: Run -> first frame played
        assert s["first_frame_s"] is not None and s["first_frame_s"] < 5.0
        # an overlay toggled in the panel: the voxel grids around the character
        grasped = _shot(driver, "3_grasped.png")
        click("layer_voxels")
        st.wait("the voxel overlay", lambda s: "voxels" in s["layers"], 240)
        end = time.time() + 240  # the boxes reach the page with its next state message: poll its pictures
        while float((np.abs(_shot(driver, "4_voxels.png")[view] - grasped[view]).max(axis=-1) > 40).mean()) < 0.002:
            assert time.time() < end, "the voxel overlay never showed on the page"
            time.sleep(3)
    finally:
        if driver is not None:
            driver.quit()
        proc.terminate()
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()
