"""A live session: instructions in while the character moves, frames out for a viewer or a script.

``LiveSession(scene, policy)`` loads the scene, the policy and the rollout engine once (a warm
session) and starts a worker thread. ``instruct(text, goal)`` queues an instruction; the worker
plans it from the state the last one left (position, heading, posture, held object) and generates
its windows ahead of playback. After each window the new frames (30 fps) are fitted by the
humanoid (IK on the new frames, a few earlier ones as context) and published: ``step(n)`` returns
the next frames after the playhead, ``frame(i)`` any frame generated so far (scrubbing). Each
frame holds the scene's whole ``qpos`` (the played humanoid, and the objects: held ones welded to
the generated hand, released ones as MuJoCo simulated their fall until they rest).

``instruct(..., interrupt=True)`` (or ``stop()``) ends the instruction in progress at the next
window boundary (the stage kept, marked "interrupted") and empties the queue; ``pause()`` holds
the worker at the next window boundary. ``save(out)`` writes what was generated so far as the
same episode.npz / episode.json as ``hsi-sim rollout`` (IK of the whole motion, strict success,
contacts, checks), also while the worker runs.

Threads: the worker owns the engine; the lock ``_lock`` is held by the worker while it generates a
window and released between windows, so ``save`` and ``pause`` see a consistent state."""

from __future__ import annotations

import queue
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim import validate
from hsi_sim.episode.record import Episode, save_episode
from hsi_sim.errors import UserError
from hsi_sim.humanoid.retarget import Retargeter
from hsi_sim.paths import writable_folder
from hsi_sim.planner.stages import CharacterState
from hsi_sim.rollout.engine import OUT_FPS, Cancelled, RolloutEngine, RolloutSettings, RolloutState, start_pose
from hsi_sim.rollout.finish import finish, hand_weights
from hsi_sim.rollout.policy import Policy, load_policy
from hsi_sim.rollout.session import (MAX_INSTRUCTION_CHARS, Instruction, check_out_folder, default_start,
                                     episode_meta, hold_last_stage, run_instruction)
from hsi_sim.scene import Scene, load_scene

IK_CONTEXT = 8  # earlier frames fitted with each window's new ones (the IK's temporal smoothing)
SEATED_PELVIS_M = 0.65  # an interrupted character whose pelvis is lower than this is taken as seated / lying


@dataclass
class LiveFrame:
    """One output frame (30 fps) of a live session."""

    index: int  # frame number from the session's start (frame 0 = the start pose)
    qpos: np.ndarray  # (scene nq,) the scene's qpos: the played humanoid and every dynamic object
    joints: np.ndarray  # (28, 3) world m: the generated joints
    stage: int  # index into ``LiveSession.stages`` of the stage it belongs to; -1 between instructions
    text: str  # that stage's text ('' between instructions)


@dataclass
class SessionEvent:
    """Something the session reports: an instruction started / finished / refused / interrupted."""

    t: float  # seconds since the session started
    kind: str  # "started", "finished", "failed", "refused", "interrupted", "error"
    instruction: str
    detail: str = ""


@dataclass
class _Published:
    qpos: list[np.ndarray] = field(default_factory=list)
    stage: list[int] = field(default_factory=list)


class Playhead:
    """A playhead over frames ``0 .. generated - 1`` of a source that has ``generated`` and
    ``frame(i)`` (a live session, a saved episode)."""

    _playhead = 0

    @property
    def playhead(self) -> int:
        """The last frame returned by :meth:`step` (or set by :meth:`seek`)."""
        return self._playhead

    def seek(self, index: int) -> None:
        """Move the playhead to frame ``index`` (clipped to what was generated)."""
        self._playhead = int(np.clip(index, 0, self.generated - 1))

    def step(self, n: int = 1) -> list[LiveFrame]:
        """The next (up to) ``n`` frames after the playhead, advancing it; [] when generation has
        not got there yet (never blocks)."""
        last = min(self._playhead + n, self.generated - 1)
        frames = [self.frame(i) for i in range(self._playhead + 1, last + 1)]
        self._playhead = max(self._playhead, last)
        return frames


class LiveSession(Playhead):
    """A warm rollout that takes instructions while it plays (see the module docstring).

    ``scene``: a library name, an MJCF path or a loaded :class:`Scene`; ``start``: (x m, y m,
    heading degrees), default the walkable spot nearest the room's centre."""

    def __init__(self, scene: str | Scene, policy: "str | Policy | None" = None, start: tuple[float, float, float] | None = None,
                 seed: int = 0, steps: int | None = None, settings: RolloutSettings | None = None) -> None:
        seed = validate.integer(seed, "the seed", 0, 2 ** 63 - 1, "e.g. --seed 0")
        start = validate.start(start)
        self.scene = scene if isinstance(scene, Scene) else load_scene(scene)
        self.policy = policy if isinstance(policy, Policy) else load_policy(policy, steps=steps, guide_steps=2)
        self.engine = RolloutEngine(self.scene, self.policy, settings or RolloutSettings(seed=seed))
        from hsi_sim.planner.planner import Planner

        self.planner = Planner(self.scene)
        x, y, heading_deg = start if start is not None else default_start(self.scene)
        self.start = (float(x), float(y), float(heading_deg))
        self.seed = seed
        self.state: RolloutState = self.engine.begin(
            start_pose(self.policy.start_pose, np.array([x, y]), np.deg2rad(heading_deg)))
        self.char = CharacterState(np.array([x, y], float), float(np.deg2rad(heading_deg)))
        self.instructions: list[str] = []  # the instructions run (or running), in order
        self.plans: list[dict] = []
        self.events: list[SessionEvent] = []
        self.error: str | None = None  # an unexpected failure of the worker (it goes on with the next instruction)
        self._ik = Retargeter(self.scene.humanoid)
        self._base_qpos = self.scene.make_data().qpos.copy()
        self._objects = list(self.engine.objects.poses)
        self._object_adr = dict(zip(self._objects, self.scene.object_qpos_index(self._objects))) if self._objects else {}
        self._pub = _Published()
        self._pending = 0  # instructions queued or running
        self._count_lock = threading.Lock()
        self._publish(self.state)
        self._queue: queue.Queue[Instruction] = queue.Queue()
        self._lock = threading.Lock()  # held by the worker while it generates a window
        self._cancel = threading.Event()
        self._running = threading.Event()
        self._running.set()
        self._closed = False
        self._t0 = time.perf_counter()
        self.engine.window_hook = self._between_windows
        # the text encoder's weights (seconds to load) are loaded now, beside the viewer's start-up, so
        # that a new instruction's first window does not wait for them
        self._warm = threading.Thread(target=self._warm_up, name="hsi-sim text encoder", daemon=True)
        self._warm.start()
        self._worker = threading.Thread(target=self._work, name="hsi-sim live session", daemon=True)
        self._worker.start()

    # -- instructions ---------------------------------------------------------------------------
    def instruct(self, text: str, goal=None, interrupt: bool = False) -> None:
        """Queue ``text`` (``goal``: (x, y[, z]) world m, overriding its grounding). ``interrupt``
        ends the instruction in progress at the next window and drops the queued ones first.
        Raises UserError for an empty or overlong text or a bad goal (nothing queued)."""
        if not isinstance(text, str) or not text.strip():
            raise UserError("the instruction is empty; say what to do, e.g. 'walk to the sofa'")
        if len(text) > MAX_INSTRUCTION_CHARS:
            raise UserError(f"the instruction has {len(text)} characters, more than {MAX_INSTRUCTION_CHARS}; "
                            "say it in fewer words")
        goal = validate.goal(goal, "the goal")
        if self._closed:
            raise UserError("the session is closed; start a new one")
        if interrupt:
            self.stop()
        with self._count_lock:
            self._pending += 1
            self._queue.put(Instruction(text.strip(), goal))

    def stop(self) -> None:
        """End the instruction in progress at the next window boundary and drop the queued ones."""
        with self._count_lock:
            while True:
                try:
                    self._queue.get_nowait()
                except queue.Empty:
                    break
                self._pending -= 1
            if self._pending:
                self._cancel.set()

    def reseed(self, seed: int) -> None:
        """Sample the next windows from the random stream of ``seed`` (recorded in a saved episode)."""
        seed = validate.integer(seed, "the seed", 0, 2 ** 63 - 1, "e.g. 0")
        with self._lock:  # between windows
            self.seed = seed
            self.engine.generator.manual_seed(seed)

    def pause(self) -> None:
        """Hold generation at the next window boundary (playback of what exists goes on)."""
        self._running.clear()

    def resume(self) -> None:
        self._running.set()

    @property
    def paused(self) -> bool:
        return not self._running.is_set()

    @property
    def busy(self) -> bool:
        """An instruction is running or queued."""
        return self._pending > 0

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Block until no instruction runs or waits (True), or ``timeout`` seconds passed (False)."""
        end = None if timeout is None else time.perf_counter() + timeout
        while self._pending > 0:
            if end is not None and time.perf_counter() > end:
                return False
            time.sleep(0.01)
        return True

    # -- frames ---------------------------------------------------------------------------------
    @property
    def generated(self) -> int:
        """Frames published so far (30 fps, frame 0 = the start pose)."""
        return len(self._pub.qpos)

    def frame(self, index: int) -> LiveFrame:
        """Frame ``index`` (0 <= index < generated)."""
        if not 0 <= index < self.generated:
            raise UserError(f"frame {index} is not generated yet (0-{self.generated - 1})")
        k = self._pub.stage[index]
        stages = self.state.stages
        running = self._running_stage()
        text = stages[k].stage.text if 0 <= k < len(stages) else \
            (running.stage.text if k == len(stages) and running is not None else "")
        return LiveFrame(index, self._pub.qpos[index], self.state.joints[index], k, text)

    @property
    def stages(self) -> list[dict]:
        """Every stage so far (``StageResult.as_json()``), the one in progress last (``"running"``)."""
        out = [r.as_json() for r in self.state.stages]
        running = self._running_stage()
        if self.busy and running is not None:
            out.append({**running.as_json(), "running": True})
        return out

    # -- the worker -----------------------------------------------------------------------------
    def _running_stage(self):
        """The engine's stage in progress (a StageResult not yet in the state), or None."""
        cur = self.engine._current
        return None if cur is None or any(r is cur for r in self.state.stages) else cur

    def _publish(self, state: RolloutState) -> None:
        """Fit and publish the frames generated since the last call."""
        n = min(len(state.joints), len(state.object_poses))
        first = len(self._pub.qpos)
        if n <= first:
            return
        a = max(0, first - IK_CONTEXT)
        running = self._running_stage()
        stages = list(state.stages) + ([running] if running is not None else [])
        weights = hand_weights(stages, n)[a:n]
        fit = self._ik.solve(np.stack(state.joints[a:n]), weights, rounds=int(weights.max() > 1.0))
        k = len(state.stages) if running is not None else len(state.stages) - 1
        for t in range(first, n):
            q = self._base_qpos.copy()
            q[self.scene.qpos_index] = fit.qpos[t - a]
            for name, adr in self._object_adr.items():
                q[adr] = state.object_poses[t][name]
            self._pub.stage.append(k if self.busy else -1)
            self._pub.qpos.append(q)  # last: ``generated`` counts these, so a reader sees a whole frame

    def _between_windows(self, state: RolloutState) -> None:
        """The engine's window hook: publish, then pause or stop here (the lock is free meanwhile)."""
        self._publish(state)
        self._lock.release()
        try:
            self._running.wait()
        finally:
            self._lock.acquire()
        if self._cancel.is_set():
            raise Cancelled()

    def _warm_up(self) -> None:
        getattr(self.policy.text, "model", None)  # MiniLMEncoder loads its weights on first use of .model

    def wait_ready(self, timeout: float | None = None) -> bool:
        """Block until the text encoder is loaded (a warm session); False after ``timeout`` s."""
        self._warm.join(timeout)
        return not self._warm.is_alive()

    def _work(self) -> None:
        self._warm.join()
        while not self._closed:
            try:
                ins = self._queue.get(timeout=0.1)
            except queue.Empty:
                continue
            self._cancel.clear()
            self._running.wait()
            try:
                with self._lock:
                    self._run(ins)
            finally:
                self.engine._current = None
                with self._count_lock:
                    self._pending -= 1

    def _event(self, kind: str, ins: Instruction, detail: str = "") -> None:
        self.events.append(SessionEvent(round(time.perf_counter() - self._t0, 3), kind, ins.text, detail))

    def _run(self, ins: Instruction) -> None:
        before = len(self.state.stages)
        try:
            plan = self.planner.plan(ins.text, self.char, ins.goal, object_poses=self.engine.objects.poses)
        except UserError as e:
            self._event("refused", ins, str(e))
            return
        except Exception as e:  # noqa: BLE001 - a planner fault: reported, the session takes the next instruction
            self.error = f"{type(e).__name__} while planning: {e}"
            self._event("error", ins, self.error)
            return
        self.instructions.append(ins.text)
        self._event("started", ins, f"{len(plan.stages)} stages")
        try:
            self.char, ok = run_instruction(self.engine, self.planner, self.state, self.char, ins, self.plans, plan)
            if ok and self._queue.empty():
                hold_last_stage(self.engine, self.state)
            done = self.state.stages[before:]
            self._event("finished" if ok else "failed", ins, done[-1].reason if done else "no stage ran")
        except Cancelled:
            self._after_interrupt()
            self._event("interrupted", ins)
        except Exception as e:  # noqa: BLE001 - the session outlives one bad instruction; the viewer shows it
            self.error = f"{type(e).__name__}: {e}"
            self._after_interrupt()
            self._event("error", ins, self.error)
        finally:
            self._publish(self.state)

    def _after_interrupt(self) -> None:
        """The character's state where an interrupted instruction left it: position and heading of
        the last frame, the held object from the tracker, seated when the pelvis is low."""
        last = self.state.joints[-1]
        held = self.engine.objects.held
        low = float(last[sk.PELVIS, 2]) < SEATED_PELVIS_M
        self.char = CharacterState(last[sk.PELVIS, :2].copy(), float(sk.heading(last)),
                                   posture=self.char.posture if low and self.char.posture != "standing" else
                                   ("sitting" if low else "standing"),
                                   held=held.name if held is not None else None,
                                   hand=held.hand if held is not None else None,
                                   seat=self.char.seat if low else None)

    # -- saving and closing ---------------------------------------------------------------------
    def snapshot(self) -> tuple[RolloutState, dict]:
        """A consistent copy of what was generated (taken between windows) and its episode meta."""
        with self._lock:
            st = self.state
            n = min(len(st.joints), len(st.object_poses))
            stages = list(st.stages)
            plans = list(self.plans)
            cur = self._running_stage()
            if self.busy and cur is not None:
                stages.append(replace(cur, end=n, reason="in progress when saved"))
            copy = RolloutState(list(st.joints10), list(st.joints[:n]), list(st.object_poses[:n]), stages,
                                dict(st.timings))
            meta = episode_meta(self.engine, list(self.instructions), self.seed, self.start)
            meta.update(plans=plans, stages=[r.as_json() for r in stages], live=True,
                        interrupted=any(r.reason in ("interrupted", "in progress when saved") for r in stages))
        return copy, meta

    def save(self, out: str | Path, checks: bool = True, overwrite: bool = True) -> Episode:
        """Write what was generated so far to ``out`` (episode.npz, episode.json) and return it."""
        out = check_out_folder(out, overwrite)
        state, meta = self.snapshot()
        ep = finish(self.scene, state, meta, checks=checks, arrive_m=self.engine.settings.arrive_m)
        ep.meta.setdefault("timings", {}).update({"frames": ep.frames,
                                                  "seconds_of_motion": round(ep.frames / OUT_FPS, 2)})
        save_episode(writable_folder(out), ep)
        return ep

    def close(self) -> None:
        """Stop the worker (the instruction in progress is interrupted)."""
        self._closed = True
        self.stop()
        self._running.set()
        self._worker.join(timeout=10.0)

    def __enter__(self) -> "LiveSession":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
