"""`hsi-sim view`: a live session (or a saved episode) in MuJoCo Studio's viewer.

Studio (``mujoco.studio``, inside the mujoco wheel) runs its viewer in a thread: the web viewer
serves a page (``private``: on 127.0.0.1 only) that draws the scene in the browser with WebGL
and streams Studio's ImGui interface; ``--native`` opens Studio's desktop window instead. Two
parts meet in a :class:`Controller`:

- :class:`Panel`, a Studio ``ViewerPlugin`` on the viewer thread: the "hsi-sim" panel (scene
  picker, instruction box with Run / Stop, seed, speed, the goal, playback, the stage timeline,
  overlay toggles, save and checks) and the picking (a double-click on the floor sets the goal; on
  an object it fills the instruction from the semantic index); it sets Studio's ``extra_geoms``
  to the overlays;
- :func:`serve`, the simulation loop on the calling thread: it takes the panel's commands, moves
  the playhead at 30 frames/s x speed through what the session generated (generation runs ahead
  in the session's worker), poses MuJoCo's data there, builds the overlays and syncs the viewer.

``status`` (a path) gets a JSON of the session every 0.25 s (atomic): what a script or a test reads
(frames generated, playhead, stages, events, the panel's widget rectangles in page pixels)."""

# no `from __future__ import annotations`: Studio reads the handlers' annotations as classes

import json
import os
import queue
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.errors import UserError
from hsi_sim.rollout.live import LiveSession
from hsi_sim.scene.loader import library_manifest
from viewer.overlays import LAYERS, OverlayBuilder
from viewer.replay import EpisodeReplay

FPS = 30.0
STATUS_PERIOD_S = 0.25
GREEN, RED, GREY, BLUE = (0.1, 0.6, 0.2, 1.0), (0.85, 0.15, 0.1, 1.0), (0.45, 0.45, 0.45, 1.0), (0.1, 0.35, 0.9, 1.0)


@dataclass
class Controller:
    """What the panel (viewer thread) and the loop (main thread) share. The panel writes the UI
    fields and queues commands; the loop publishes ``info`` and ``geoms`` (replaced whole)."""

    scenes: list[str]
    scene: str
    text: str = ""
    seed: int = 0
    speed: float = 1.0
    playing: bool = True
    layers: set[str] = field(default_factory=lambda: {"goal", "path"})
    goal: np.ndarray | None = None
    path_text: str = ""
    save_text: str = "out/session"
    commands: queue.Queue = field(default_factory=queue.Queue)
    info: dict = field(default_factory=dict)
    geoms: list = field(default_factory=list)
    rects: dict = field(default_factory=dict)
    messages: list[str] = field(default_factory=list)
    check_lines: list[str] = field(default_factory=list)  # the last "Run checks" (written by its thread)
    replay: bool = False
    camera: tuple | None = None  # (lookat (3,), distance m, azimuth deg, elevation deg) to apply once
    lite: bool = False  # rendering without shadows, reflections, skybox and haze (software WebGL)

    def say(self, line: str) -> None:
        self.messages = (self.messages + [line])[-6:]


def object_instruction(scene, body_id: int) -> str | None:
    """The instruction a double-click on body ``body_id`` fills in, from the semantic index:
    "pick up the cup" (a dynamic object), "sit on the sofa" (a seat), "lie on the bed" (a bed without a seat),
    "walk to the desk" (other furniture); None for the humanoid or the room."""
    m = scene.model
    root = body_id
    while root > 0 and m.body_parentid[root] != 0:
        root = int(m.body_parentid[root])
    for obj in scene.index.objects.values():
        if obj.body_id == root:
            if obj.dynamic:
                return f"pick up the {obj.category}"
            kinds = {a.kind for a in obj.anchors}
            if "sit" in kinds:
                return f"sit on the {obj.category}"
            if "lie" in kinds:
                return f"lie on the {obj.category}"
            return f"walk to the {obj.category}"
    return None


class Panel:
    """The Studio viewer plugin (built lazily: ``mujoco.studio`` is imported by :func:`launch`)."""

    @staticmethod
    def make(ctl: Controller):
        from mujoco.studio import messages, plugin
        from mujoco.studio.dear_imgui import dear_imgui as imgui

        class _Panel(plugin.ViewerPlugin):
            def __init__(self) -> None:
                self._pick = None

            def _rect(self, name: str) -> None:
                a, b = imgui.GetItemRectMin(), imgui.GetItemRectMax()
                ctl.rects[name] = [round(a.x, 1), round(a.y, 1), round(b.x, 1), round(b.y, 1)]

            @messages.handler()
            def _on_viewer_init(self, event: plugin.ViewerInitEvent) -> None:
                if ctl.lite:  # software WebGL (headless browsers, remote desktops): no shadow or reflection passes
                    flags = list(event.viewer.render_flags.flags)
                    for k in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                              mujoco.mjtRndFlag.mjRND_SKYBOX, mujoco.mjtRndFlag.mjRND_HAZE):
                        flags[int(k)] = 0
                    event.viewer.render_flags.flags = flags
                host, port = getattr(event.viewer, "host", None), getattr(event.viewer, "port", None)
                if port is not None:
                    ctl.info = {**ctl.info, "host": host, "port": port}

            @messages.handler()
            def _on_update(self, _: messages.UpdateEvent) -> None:
                self.viewer.extra_geoms[:] = ctl.geoms
                if ctl.camera is not None:  # frame the character when a scene opens
                    cam = self.viewer.camera
                    cam.type = int(mujoco.mjtCamera.mjCAMERA_FREE)
                    cam.lookat[:], cam.distance, cam.azimuth, cam.elevation = ctl.camera
                    ctl.camera = None
                p = self.viewer.perturb
                pick = (int(p.select), tuple(np.round(p.localpos, 4)))
                if self._pick is not None and pick != self._pick:
                    ctl.commands.put(("pick", pick[0], np.array(p.localpos, float)))
                self._pick = pick

            @messages.handler()
            def _on_build_gui(self, _: messages.BuildGuiEvent) -> None:
                self.submit_hosted_gui("hsi-sim###hsi-sim", self.build, shape_hint=messages.GuiShapeHint.TALL,
                                       description="instructions, playback, stages, overlays")

            def build(self) -> None:
                info = ctl.info
                imgui.SeparatorText("Scene")
                changed, k = imgui.Combo("##scene", ctl.scenes.index(ctl.scene) if ctl.scene in ctl.scenes else 0,
                                         ctl.scenes)
                self._rect("scene")
                if changed:
                    ctl.commands.put(("load", ctl.scenes[k]))
                _, ctl.path_text = imgui.InputText("path##scene_path", ctl.path_text)
                self._rect("scene_path")
                imgui.SameLine()
                if imgui.Button("Open"):
                    ctl.commands.put(("load", ctl.path_text))
                self._rect("open")
                imgui.Text(info.get("scene_line", ""))

                imgui.SeparatorText("Instruction")
                if ctl.replay:
                    imgui.BeginDisabled()
                enter, ctl.text = imgui.InputText("##instruction", ctl.text, imgui.InputTextFlags.EnterReturnsTrue)
                self._rect("instruction")
                if imgui.Button("Run") or enter:
                    ctl.commands.put(("run", ctl.text, None if ctl.goal is None else ctl.goal.copy()))
                self._rect("run")
                imgui.SameLine()
                if imgui.Button("Stop"):
                    ctl.commands.put(("stop",))
                self._rect("stop")
                imgui.SameLine()
                imgui.SetNextItemWidth(90)
                changed, seed = imgui.InputInt("seed", ctl.seed)
                self._rect("seed")
                if changed:
                    ctl.seed = max(0, int(seed))
                    ctl.commands.put(("seed", ctl.seed))
                if ctl.replay:
                    imgui.EndDisabled()
                _, ctl.speed = imgui.SliderFloat("speed", ctl.speed, 0.25, 2.0, "%.2fx")
                self._rect("speed")
                g = ctl.goal
                imgui.Text("goal: " + ("none (double-click the floor)" if g is None else f"({g[0]:.2f}, {g[1]:.2f}) m"))
                if g is not None:
                    imgui.SameLine()
                    if imgui.Button("Clear goal"):
                        ctl.goal = None
                imgui.TextDisabled("double-click an object: its instruction")

                imgui.SeparatorText("Playback")
                if imgui.Button("Pause" if ctl.playing else "Play"):
                    ctl.playing = not ctl.playing
                self._rect("pause")
                imgui.SameLine()
                if imgui.Button("Step"):
                    ctl.playing = False
                    ctl.commands.put(("seek", info.get("playhead", 0) + 1))
                self._rect("step")
                imgui.SameLine()
                if imgui.Button("Live"):
                    ctl.playing = True
                    ctl.commands.put(("seek", max(0, info.get("generated", 1) - 1)))
                generated = max(1, info.get("generated", 1))
                changed, frame = imgui.SliderInt("frame", info.get("playhead", 0), 0, generated - 1)
                self._rect("frame")
                if changed:
                    ctl.playing = False
                    ctl.commands.put(("seek", frame))
                imgui.Text(info.get("frame_line", ""))

                imgui.SeparatorText("Stages")
                for line, state in info.get("timeline", []):
                    imgui.TextColored(imgui.Vec4(*{"ok": GREEN, "fail": RED, "run": BLUE}.get(state, GREY)), line)

                imgui.SeparatorText("Overlays")
                for name in LAYERS:
                    changed, on = imgui.Checkbox(name, name in ctl.layers)
                    self._rect(f"layer_{name}")
                    if changed:
                        (ctl.layers.add if on else ctl.layers.discard)(name)
                for line in info.get("overlay_lines", []):
                    imgui.Text(line)

                imgui.SeparatorText("Episode")
                if ctl.replay:
                    imgui.BeginDisabled()
                _, ctl.save_text = imgui.InputText("##save", ctl.save_text)
                self._rect("save_path")
                if imgui.Button("Save episode"):
                    ctl.commands.put(("save", ctl.save_text))
                self._rect("save")
                imgui.SameLine()
                if imgui.Button("Run checks"):
                    ctl.commands.put(("check",))
                self._rect("check")
                if ctl.replay:
                    imgui.EndDisabled()
                for line in ctl.check_lines:
                    imgui.TextWrapped(line)
                imgui.SeparatorText("Log")
                for line in ctl.messages:
                    imgui.TextWrapped(line)

        return _Panel()


def _timeline(stages: list[dict]) -> list[tuple[str, str]]:
    out = []
    for k, st in enumerate(stages):
        state = "run" if st.get("running") else "ok" if st.get("success") else "fail"
        mark = {"run": "...", "ok": "ok", "fail": "FAILED"}[state]
        reason = "" if st.get("running") else f": {st.get('reason', '')}"
        out.append((f"{k + 1}. {st['text']} [{mark}]{reason}"[:140], state))
    return out


def _check_lines(checks: dict) -> list[str]:
    """The physical checks' headline figures (``hsi_sim.checks.trajectory.run_checks``)."""
    lines = []
    for key, value in checks.items():
        if isinstance(value, dict):
            figures = ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                                for k, v in value.items() if isinstance(v, (int, float, bool, str)))[:160]
            lines.append(f"{key}: {figures}")
        elif isinstance(value, (int, float, bool, str)):
            lines.append(f"{key}: {value}")
    return lines[:10]


class Loop:
    """The simulation side of the viewer (see the module docstring)."""

    def __init__(self, ctl: Controller, source, policy=None, status: Path | None = None) -> None:
        self.ctl, self.source, self.policy, self.status = ctl, source, policy, status
        self._set_source(source)
        self._acc = 0.0
        self._last_status = 0.0
        self._geoms_key = None
        self._pending_load: threading.Thread | None = None
        self._worker: threading.Thread | None = None
        self.run_clicked: float | None = None
        self.first_frame_s: float | None = None
        self.frame = None  # the frame on screen (LiveFrame)
        self._generated_at_run = 0
        self.url = ""

    def _set_source(self, source) -> None:
        self.source = source
        self.scene = source.scene
        self.model = self.scene.model
        self.data = self.scene.make_data()
        self.overlays = OverlayBuilder(self.scene)
        self.ctl.replay = isinstance(source, EpisodeReplay)
        self.ctl.scene = self.scene.name
        self._geoms_key = None
        pelvis = source.frame(0).joints[sk.PELVIS]
        self.ctl.camera = (np.array([pelvis[0], pelvis[1], 0.7]), 4.0, 150.0, -30.0)

    # -- commands -------------------------------------------------------------------------------
    def _background(self, what: str, fn) -> None:
        if self._worker is not None and self._worker.is_alive():
            self.ctl.say(f"busy ({what} waits until the last save / check is done)")
            return

        def run():
            try:
                fn()
            except UserError as e:
                self.ctl.say(f"{what}: {e}")
            except Exception as e:  # noqa: BLE001 - shown in the panel, the viewer goes on
                self.ctl.say(f"{what} failed: {type(e).__name__}: {e}")

        self._worker = threading.Thread(target=run, daemon=True)
        self._worker.start()

    def command(self, cmd: tuple) -> None:
        ctl, src = self.ctl, self.source
        kind = cmd[0]
        try:
            if kind == "run":
                src.instruct(cmd[1], cmd[2], interrupt=True)
                self.run_clicked, self.first_frame_s, self._generated_at_run = time.perf_counter(), None, src.generated
                ctl.playing = True
                self._acc = 0.0
                src.seek(src.generated - 1)  # playback follows the new instruction from its first frame
                ctl.say(f"run: {cmd[1]!r}" + ("" if cmd[2] is None else f" to ({cmd[2][0]:.2f}, {cmd[2][1]:.2f})"))
            elif kind == "stop":
                src.stop()
                ctl.say("stopped")
            elif kind == "seek":
                src.seek(int(cmd[1]))
            elif kind == "seed":
                if isinstance(src, LiveSession):
                    src.reseed(int(cmd[1]))
            elif kind == "pick":
                self._pick(int(cmd[1]), cmd[2])
            elif kind == "load":
                self._load(str(cmd[1]).strip())
            elif kind == "save":
                out = str(cmd[1]).strip() or "out/session"
                self._background("save", lambda: ctl.say(f"saved {src.save(out).frames} frames to {out}"))
            elif kind == "check":
                def check():
                    with tempfile.TemporaryDirectory() as tmp:
                        ep = src.save(tmp)
                    ctl.check_lines = ([f"success (strict): {ep.meta['success']}"]
                                       + _check_lines(ep.meta.get("checks", {})))
                    ctl.say("checks done")
                self._background("checks", check)
        except UserError as e:
            ctl.say(str(e))

    def _pick(self, body: int, localpos: np.ndarray) -> None:
        d = self.data
        point = d.xpos[body] + d.xmat[body].reshape(3, 3) @ localpos
        if body == 0:
            self.ctl.goal = np.array([point[0], point[1]])
            self.ctl.say(f"goal set to ({point[0]:.2f}, {point[1]:.2f}) m")
            return
        text = object_instruction(self.scene, body)
        if text is not None and not self.ctl.replay:
            self.ctl.text = text
            self.ctl.goal = None
            self.ctl.say(f"picked {self.model.body(body).name}: {text!r}")

    def _load(self, ref: str) -> None:
        if not ref:
            self.ctl.say("name a scene or a path to open")
            return
        if self._pending_load is not None and self._pending_load.is_alive():
            self.ctl.say("a scene is already loading")
            return
        self.ctl.say(f"loading {ref} ...")

        def load():
            try:
                src = open_source(ref, self.policy, seed=self.ctl.seed)
            except UserError as e:
                self.ctl.say(str(e))
                return
            except Exception as e:  # noqa: BLE001 - shown in the panel
                self.ctl.say(f"could not open {ref}: {type(e).__name__}: {e}")
                return
            self._loaded = src

        self._loaded = None
        self._pending_load = threading.Thread(target=load, daemon=True)
        self._pending_load.start()

    # -- one tick -------------------------------------------------------------------------------
    def tick(self, dt: float) -> None:
        ctl = self.ctl
        while True:
            try:
                self.command(ctl.commands.get_nowait())
            except queue.Empty:
                break
        if self._pending_load is not None and not self._pending_load.is_alive():
            self._pending_load = None
            if getattr(self, "_loaded", None) is not None:
                old = self.source
                self._set_source(self._loaded)
                old.close()
                ctl.say(f"opened {self.scene.name}")
        src = self.source
        if ctl.playing:
            self._acc += dt * FPS * ctl.speed
            n = int(self._acc)
            if n:
                self._acc -= n
                src.step(n)
            if src.playhead >= src.generated - 1:
                self._acc = 0.0  # waiting for generation: do not bank time
        if self.run_clicked is not None and self.first_frame_s is None and src.playhead >= self._generated_at_run:
            self.first_frame_s = time.perf_counter() - self.run_clicked
            ctl.say(f"first frame {self.first_frame_s:.2f} s after Run")
        f = self.frame = src.frame(src.playhead)
        self.data.qpos[:] = f.qpos
        mujoco.mj_forward(self.model, self.data)
        stages = src.stages
        self._overlays(f, stages)
        ahead = (src.generated - 1 - src.playhead) / FPS
        ctl.info = {**ctl.info, "generated": src.generated, "playhead": src.playhead,
                    "scene_line": f"{self.scene.name}" + (" (replay)" if ctl.replay else ""),
                    "frame_line": f"frame {src.playhead} / {src.generated - 1} ({src.playhead / FPS:.1f} s), "
                                  f"{ahead:.1f} s generated ahead" + (", generating" if src.busy else ""),
                    "timeline": _timeline(stages)}

    def _overlays(self, f, stages: list[dict]) -> None:
        ctl = self.ctl
        key = (f.index, frozenset(ctl.layers), None if ctl.goal is None else tuple(ctl.goal), len(stages))
        if key == self._geoms_key:
            return
        self._geoms_key = key
        for st in stages:
            s0 = st.get("start_frame", 0)
            if st.get("kind") == "locomotion" and "start_xy" not in st and 0 <= s0 < self.source.generated:
                st["start_xy"] = self.source.frame(s0).joints[sk.PELVIS, :2].tolist()
        stage = stages[f.stage] if 0 <= f.stage < len(stages) else None
        geoms, counts = self.overlays.build(ctl.layers, self.data, f.joints, stage, stages, ctl.goal)
        ctl.geoms = geoms
        ctl.info = {**ctl.info, "overlay_lines": [f"{k}: {v}" for k, v in counts.items()]}

    def write_status(self, force: bool = False) -> None:
        now = time.perf_counter()
        if self.status is None or (not force and now - self._last_status < STATUS_PERIOD_S):
            return
        self._last_status = now
        src, ctl = self.source, self.ctl
        grasped = [st["text"] for st in src.stages if st.get("grasp_frame") is not None and st.get("success")]
        payload = {"url": self.url, "scene": self.scene.name, "replay": ctl.replay, "generated": src.generated,
                   "playhead": src.playhead, "playing": ctl.playing, "busy": src.busy, "stages": src.stages,
                   "events": [e.__dict__ for e in src.events], "grasped": grasped, "instruction": ctl.text,
                   "goal": None if ctl.goal is None else [float(v) for v in ctl.goal], "layers": sorted(ctl.layers),
                   "rects": dict(ctl.rects), "messages": list(ctl.messages), "first_frame_s": self.first_frame_s,
                   "pelvis": self.data.qpos[self.scene.qpos_index[:3]].tolist(),
                   "joints": None if self.frame is None else np.round(self.frame.joints, 4).tolist(), "error": src.error, "time": time.time()}
        tmp = self.status.with_name(self.status.name + ".tmp")
        tmp.write_text(json.dumps(payload, default=float))
        os.replace(tmp, self.status)


def open_source(ref: str, policy=None, seed: int = 0, start=None):
    """A LiveSession on a scene (library name or MJCF path) or an EpisodeReplay of an episode folder."""
    p = Path(ref)
    if p.is_dir() and (p / "episode.npz").is_file():
        return EpisodeReplay(p)
    if p.is_dir():
        raise UserError(f"{p} is a folder without an episode (episode.npz); give a scene name, an MJCF file "
                        "or an episode folder")
    return LiveSession(ref, policy, start=start, seed=seed)


def launch(source, policy=None, port: int = 0, public: bool = False, native: bool = False,
           status: Path | None = None, seconds: float | None = None, instruction: str | None = None,
           on_ready=None, lite: bool = False, layers=None) -> None:
    """Serve ``source`` (a LiveSession or EpisodeReplay) in Studio until the viewer closes, Ctrl-C,
    or ``seconds`` pass; ``instruction`` is typed into the box (not run)."""
    from mujoco.studio import app as studio_app
    from mujoco.studio import launch_passive, viewer_protocol

    names = [e["name"] for e in library_manifest()]
    ctl = Controller(scenes=names or [source.scene.name], scene=source.scene.name, text=instruction or "",
                     seed=getattr(source, "seed", 0), lite=lite)
    if ctl.scene not in ctl.scenes:
        ctl.scenes.append(ctl.scene)
    if layers is not None:
        ctl.layers = set(layers)
    loop = Loop(ctl, source, policy, status)
    config = viewer_protocol.ViewerConfig(title="hsi-sim", gfx="" if native else "web", http_port=port,
                                          private=not public, width=1280, height=800)
    with launch_passive.launch(config, plugins=[studio_app.App(), Panel.make(ctl)]) as handle:
        t_wait = time.perf_counter()
        while "port" not in ctl.info and time.perf_counter() - t_wait < 30.0 and not native:
            time.sleep(0.01)  # the panel reads the bound address when the viewer starts
        if "port" in ctl.info:
            host = ctl.info["host"]
            loop.url = f"http://{'[' + host + ']' if ':' in host else host}:{ctl.info['port']}/"
        if on_ready is not None:
            on_ready(loop)
        handle.set_model(loop.model, data=loop.data)
        t0 = last = time.perf_counter()
        model = loop.model
        while handle.is_running():
            now = time.perf_counter()
            loop.tick(now - last)
            last = now
            if loop.model is not model:
                model = loop.model
            handle.sync(model, loop.data)
            loop.write_status()
            if seconds is not None and now - t0 > seconds:
                break
            time.sleep(max(0.0, 1.0 / FPS - (time.perf_counter() - now)))
        loop.write_status(force=True)
    loop.source.close()
