"""LiveSession (hsi_sim.rollout.live) without a browser: instructions queue and run from the state
the last one left, a new one interrupts, frames stream ahead of playback, pause holds generation,
save writes the rollout's episode; the viewer's overlays, picking and replay; `hsi-sim view`'s
one-line errors."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from hsi_sim import skeleton as sk
from hsi_sim.errors import UserError
from hsi_sim.rollout.live import LiveSession


@pytest.fixture(scope="module")
def session():
    s = LiveSession("living_room_01", seed=0)
    assert s.wait_ready(300)
    yield s
    s.close()


def test_instruction_streams_frames_and_grasps(session):
    s = session
    before = s.generated
    t0 = time.perf_counter()
    s.instruct("pick up the cup")
    while s.generated == before:
        assert time.perf_counter() - t0 < 60, "no frame generated"
        time.sleep(0.01)
    assert s.wait_idle(120)
    assert s.events[-1].kind == "finished", s.events
    grasp = s.stages[-1]
    assert grasp["text"] == "pick up the cup" and grasp["success"] and grasp["grasp_frame"] is not None
    assert s.generated == len(s.state.joints)  # every generated frame is published
    frames = s.step(10_000)
    assert [f.index for f in frames] == list(range(1, s.generated))  # in order, none skipped
    assert s.step(5) == []  # nothing past the last generated frame
    f = s.frame(grasp["grasp_frame"] + 20)
    assert f.qpos.shape == (s.scene.model.nq,) and f.text == "pick up the cup"
    # after the grasp the cup's pose in the frames follows the hand
    adr = s.scene.object_qpos_index(["cup_0"])[0]
    g = grasp["grasp_frame"]
    cup = np.stack([s.frame(t).qpos[adr[:3]] for t in (g, s.generated - 1)])
    hand = np.stack([s.frame(t).joints[sk.INDEX["right_index1"]] for t in (g, s.generated - 1)])
    assert np.linalg.norm(np.diff(cup, axis=0)) > 0.05  # carried away from the table
    gap = np.linalg.norm(cup - hand, axis=1)  # welded: the knuckle-to-cup distance is kept (the offset turns with the hand)
    assert gap[0] < 0.12 and abs(gap[1] - gap[0]) < 0.03


def test_queue_interrupt_pause_and_save(session, tmp_path):
    from hsi_sim.episode.record import load_episode

    s = session
    n_stages = len(s.stages)
    s.instruct("sit on the sofa")
    start = s.generated
    while s.generated < start + 40:
        time.sleep(0.01)
    s.pause()
    try:
        held, deadline = s.generated, time.perf_counter() + 60
        while time.perf_counter() < deadline:  # the window under way finishes (slow on a loaded machine)
            time.sleep(1.0)
            if s.generated == held:
                break
            held = s.generated
        time.sleep(1.0)
        assert s.generated == held and s.paused and s.busy  # generation holds at the window boundary, unfinished
    finally:
        s.resume()  # a failure here must not leave the shared session paused for the tests after it
    # across the room: the armchair may be where the cut leaves the character (then no stage is planned)
    s.instruct("walk to the bookshelf", interrupt=True)
    assert s.wait_idle(120)
    kinds = [(e.kind, e.instruction) for e in s.events[-3:]]
    assert kinds == [("interrupted", "sit on the sofa"), ("started", "walk to the bookshelf"),
                     ("finished", "walk to the bookshelf")], kinds
    stages = s.stages[n_stages:]
    assert stages[0]["reason"] == "interrupted" and stages[-1]["success"]
    # the second instruction continues from where the first was cut: no jump between the frames
    cut = stages[0]["end_frame"]
    step = np.linalg.norm(s.state.joints[cut] - s.state.joints[cut - 1], axis=-1).max()
    assert step < 0.1
    # still holding the cup (the state the earlier instruction left), and the walk ended at the bookshelf
    assert s.engine.objects.held is not None and s.engine.objects.held.name == "cup_0"
    ep = s.save(tmp_path / "ep")
    back = load_episode(tmp_path / "ep")
    assert back.frames == ep.frames == s.generated
    assert back.meta["live"] and back.meta["instructions"] == s.instructions
    assert back.meta["stages"][-1]["text"] == "carry the cup to the bookshelf"  # planned with the cup in hand
    assert "checks" in back.meta and back.meta["stages"][0]["success"]  # the grasp, judged strictly on the played body


def test_bad_instructions_are_one_line_errors(session):
    with pytest.raises(UserError, match="empty"):
        session.instruct("   ")
    with pytest.raises(UserError, match="goal"):
        session.instruct("walk here", goal=[float("nan"), 0.0])
    with pytest.raises(UserError, match="not generated"):
        session.frame(10 ** 6)
    n = len(session.events)
    session.instruct("play the piano")  # the planner refuses: an event, the session goes on
    assert session.wait_idle(60)
    assert session.events[n].kind == "refused" and "piano" in session.events[n].detail


def test_overlays_picking_and_replay(session, tmp_path):
    import mujoco

    from viewer.overlays import LAYERS, MAX_GEOMS, OverlayBuilder
    from viewer.replay import EpisodeReplay
    from viewer.studio import object_instruction

    s = session
    scene = s.scene
    assert object_instruction(scene, scene.index.objects["cup_0"].body_id) == "pick up the cup"
    assert object_instruction(scene, scene.index.objects["sofa_0"].body_id) == "sit on the sofa"
    assert object_instruction(scene, 0) is None
    ob = OverlayBuilder(scene)
    f = s.frame(s.generated - 1)
    stages = [dict(st, start_xy=s.frame(st["start_frame"]).joints[sk.PELVIS, :2].tolist()) for st in s.stages]
    data = scene.make_data()
    data.qpos[:] = f.qpos
    mujoco.mj_forward(scene.model, data)
    geoms, counts = ob.build(set(LAYERS), data, f.joints, stages[-1], stages, np.array([0.5, 0.5]))
    assert 50 < len(geoms) <= MAX_GEOMS
    assert set(counts) == {"contacts", "penetrating points"}
    none, _ = ob.build(set(), data, f.joints, stages[-1], stages, None)
    assert none == []
    s.save(tmp_path / "ep")
    r = EpisodeReplay(tmp_path / "ep")
    assert r.generated == s.generated and r.stages[-1]["text"] == s.stages[-1]["text"]
    np.testing.assert_allclose(r.frame(5).qpos[scene.qpos_index], s.frame(5).qpos[scene.qpos_index], atol=0.05)
    with pytest.raises(UserError, match="replay"):
        r.instruct("walk to the sofa")


@pytest.mark.parametrize("argv, message", [
    (["view", "living_room_01", "--native"], "needs a display"),
    (["view", "living_room_01", "--port", "70000"], "not a port"),
    (["view", "living_room_01", "--seconds", "0"], "must be positive"),
    (["view", "living_room_01", "--overlays", "lasers"], "unknown overlay lasers"),
])
def test_view_cli_errors(argv, message, capsys, monkeypatch):
    from hsi_sim.cli.main import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_view_of_a_folder_without_an_episode(tmp_path, capsys):
    from hsi_sim.cli.main import main

    assert main(["view", str(tmp_path), "--seconds", "1"]) == 2
    assert "without an episode" in capsys.readouterr().err


def test_viewer_loop_commands(session, tmp_path):
    """The viewer's simulation loop without a browser: a floor pick sets the goal, an object pick
    fills the instruction, Run starts it, playback advances at 30 frames/s, Save and Run checks work."""
    from viewer.studio import Controller, Loop

    s = session
    ctl = Controller(scenes=["living_room_01"], scene="living_room_01")
    loop = Loop(ctl, s, status=tmp_path / "status.json")
    loop.tick(0.0)
    ctl.commands.put(("pick", 0, np.array([1.0, -1.0, 0.0])))  # the world body: the floor
    cup = s.scene.index.objects["cup_0"].body_id
    ctl.commands.put(("pick", cup, np.zeros(3)))
    loop.tick(0.0)
    assert ctl.text == "pick up the cup" and ctl.goal is None  # an object pick replaces a floor goal
    ctl.commands.put(("pick", 0, np.array([1.0, -1.0, 0.0])))
    loop.tick(0.0)
    np.testing.assert_allclose(ctl.goal, [1.0, -1.0])
    before = s.generated
    ctl.commands.put(("run", "walk here", ctl.goal.copy()))
    loop.tick(0.0)
    assert s.busy, ctl.messages
    head = s.playhead
    assert head == before - 1  # playback follows the new instruction from its first frame
    assert s.wait_idle(120) and s.events[-1].instruction == "walk here", (s.events[-3:], ctl.messages)
    print(s.events[-1])  # finished, or failed with the rule's reason: the loop's playback is what is tested here
    assert s.generated > head + 31
    loop.tick(1.0)  # one second of playback: 30 frames on
    assert s.playhead == head + 30
    loop.tick(100.0)  # never past what was generated
    assert s.playhead == s.generated - 1
    ctl.commands.put(("save", str(tmp_path / "saved")))
    ctl.commands.put(("check",))  # waits: one background job at a time, said in the log
    loop.tick(0.0)
    loop._worker.join(120)
    assert (tmp_path / "saved" / "episode.json").is_file()
    ctl.commands.put(("check",))
    loop.tick(0.0)
    loop._worker.join(120)
    assert ctl.check_lines and ctl.check_lines[0].startswith("success (strict):")
    loop.write_status(force=True)
    status = json.loads((tmp_path / "status.json").read_text())
    assert status["generated"] == s.generated and status["goal"] == [1.0, -1.0]
