"""A saved episode as a frame source for the viewer (the same interface the viewer reads of a
:class:`hsi_sim.rollout.live.LiveSession`: ``generated``, ``playhead``, ``step``, ``seek``,
``frame``, ``stages``, ``events``, ``busy``), for replay with the same overlays."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hsi_sim.episode.record import load_episode
from hsi_sim.errors import UserError
from hsi_sim.rollout.live import LiveFrame, Playhead
from hsi_sim.scene import Scene, load_scene


class EpisodeReplay(Playhead):
    """Frames of an episode folder (``hsi-sim rollout`` / ``run`` / ``demo`` / a saved session)."""

    busy = False
    paused = False
    error = None

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.episode = load_episode(self.folder)
        self.scene: Scene = load_scene(self.episode.scene)
        ep, scene = self.episode, self.scene
        base = scene.make_data().qpos.copy()
        self._qpos = np.repeat(base[None], ep.frames, axis=0)
        self._qpos[:, scene.qpos_index] = ep.qpos
        if ep.object_names:
            self._qpos[:, scene.object_qpos_index(ep.object_names)] = ep.object_qpos
        self.stages = list(ep.meta.get("stages", []))
        self.events: list = []
        self.instructions = list(ep.meta.get("instructions", []))

    @property
    def generated(self) -> int:
        return self.episode.frames

    def frame(self, index: int) -> LiveFrame:
        k = int(self.episode.stage[index])
        text = self.stages[k]["text"] if 0 <= k < len(self.stages) else ""
        return LiveFrame(index, self._qpos[index], self.episode.joints[index], k, text)

    def instruct(self, text: str, goal=None, interrupt: bool = False) -> None:
        raise UserError("this is a saved episode (replay); open a scene to give instructions")

    def stop(self) -> None:
        pass

    def pause(self) -> None:
        pass

    def resume(self) -> None:
        pass

    def save(self, out, checks: bool = True, overwrite: bool = True):
        raise UserError(f"this episode is already saved in {self.folder}")

    def close(self) -> None:
        pass
