"""Corpus statistics (``hsi-sim corpus stats``) and a contact sheet of its motion types.

- ``foot_sliding_locomotion``: NeMF foot sliding (cm per 30 fps frame, :func:`checks.metrics.foot_sliding`)
  over the frames of locomotion segments, frame-weighted mean over segments.
- ``pene_mean`` / ``pene_max``: DIMOS scene penetration of the humanoid's 10,475 skin points
  (P_t = sum of |min(sdf, 0)| in metres, the floor excluded; mean and max over frames) on every
  ``PENE_STRIDE``-th frame of every sequence, the humanoid fitted to the sequence's joints;
  ``*_locomotion``: the same over the frames of locomotion segments (the paper's protocol).
- ``max_hand_object_gap_m``: between each grasp and its release, the largest distance of the
  holding index finger from the object's grasp point (the grasp site carried by the object pose).
- ``object_categories``: categories of the movable objects the character handles;
  ``furniture_categories``: of the furniture it sits or lies on or touches.
- ``bone_length_std_mm``: the largest standard deviation over frames of any bone's length in
  any sequence (the corpus has one body: it should be ~0).
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from hsi_sim import skeleton as sk
from hsi_sim.corpus.format import Corpus
from hsi_sim.rotations import quat_to_matrix

PENE_STRIDE = 10


def _bone_std_mm(joints: np.ndarray) -> float:
    return float(sk.bone_lengths(joints).std(axis=0).max() * 1000.0)


def corpus_stats(corpus: Corpus, penetration: bool = True, progress: bool = False) -> dict:
    """The statistics of the module docstring plus counts (JSON-ready)."""
    from tqdm import tqdm

    from hsi_sim.checks import metrics
    from hsi_sim.checks.surface import sample_surface
    from hsi_sim.humanoid.retarget import retarget
    from hsi_sim.scene import load_scene

    scenes, slide_num, slide_den = {}, 0.0, 0
    pene_frames: list[np.ndarray] = []
    pene_loco: list[np.ndarray] = []
    gaps: list[float] = []
    categories: set[str] = set()
    furniture: set[str] = set()
    room_types: set[str] = set()
    bone_std = 0.0
    for i, seq in enumerate(tqdm(corpus.sequences, desc="stats", unit="seq", disable=not progress)):
        joints = seq.joints.astype(np.float64)
        bone_std = max(bone_std, _bone_std_mm(joints))
        if seq.scene not in scenes:
            scenes[seq.scene] = load_scene(seq.scene)
        scene = scenes[seq.scene]
        room_types.add(scene.index.room_type)
        segs = [s for s in corpus.segments if s.sequence == i]
        for s in segs:
            if s.object:
                o = scene.object(s.object)
                (categories if o.dynamic else furniture).add(o.category)
            if s.stage == "locomotion" and s.end - s.start >= 2:
                fs = metrics.foot_sliding(joints[s.start: s.end])["foot_sliding_cm"]
                slide_num += fs * (s.end - s.start)
                slide_den += s.end - s.start
        gaps += _hand_gaps(seq, segs, scene)
        if penetration:
            fit = retarget(joints[::PENE_STRIDE])
            surface = sample_surface(fit.humanoid)
            sdf, _ = metrics.skin_distances(surface, fit.humanoid, fit.qpos, scene.grid(), scene.index.bounds)
            per_frame = np.maximum(-sdf.astype(np.float64), 0.0).sum(axis=1)
            pene_frames.append(per_frame)
            frames = np.arange(0, seq.frames, PENE_STRIDE)
            walking = np.zeros(len(frames), dtype=bool)
            for s in segs:
                if s.stage == "locomotion":
                    walking |= (frames >= s.start) & (frames < s.end)
            pene_loco.append(per_frame[walking])
    motions = Counter(s.motion_type for s in corpus.segments)
    pene = np.concatenate(pene_frames) if pene_frames else np.zeros(0)
    loco = np.concatenate(pene_loco) if pene_loco else np.zeros(0)
    return {
        "hours": round(corpus.hours, 4),
        "sequences": len(corpus.sequences),
        "segments": len(corpus.segments),
        "motion_types": len(motions),
        "motion_type_counts": dict(motions.most_common()),
        "stages": dict(Counter(s.stage for s in corpus.segments).most_common()),
        "object_categories": len(categories),
        "furniture_categories": len(furniture),
        "scenes": len(scenes),
        "room_types": len(room_types),
        "foot_sliding_locomotion": slide_num / slide_den if slide_den else None,
        "pene_mean": float(pene.mean()) if len(pene) else None,
        "pene_max": float(pene.max()) if len(pene) else None,
        "pene_mean_locomotion": float(loco.mean()) if len(loco) else None,
        "pene_max_locomotion": float(loco.max()) if len(loco) else None,
        "max_hand_object_gap_m": max(gaps) if gaps else None,
        "bone_length_std_mm": bone_std,
    }


def _hand_gaps(seq, segs, scene) -> list[float]:
    """Per grasp-release pair: max distance of the index finger from the carried grasp point."""
    out = []
    m = scene.model
    grasps = [s for s in segs if s.stage == "reach" and s.object and s.motion_type != "reach"]  # not touches
    for g in grasps:
        hand = "left" if g.left_hand is not None else "right"
        start = g.left_hand if hand == "left" else g.right_hand
        release = next((s for s in segs if s.stage == "release" and s.object == g.object and s.start >= g.end), None)
        if start is None or release is None or g.object not in seq.object_names:
            continue
        stop = release.left_hand if hand == "left" else release.right_hand
        if stop is None:
            continue
        site = scene.object(g.object).anchor("grasp").site_id
        local = m.site_pos[site] if m.site_bodyid[site] == m.body(g.object).id else None
        if local is None:
            continue
        k = seq.object_names.index(g.object)
        pose = seq.object_pose[start: stop + 1, k].astype(np.float64)
        point = np.einsum("tij,j->ti", quat_to_matrix(pose[:, 3:]), local) + pose[:, :3]
        finger = seq.joints[start: stop + 1, sk.INDEX[f"{hand}_index1"]]
        out.append(float(np.linalg.norm(finger - point, axis=1).max()))
    return out


def contact_sheet(corpus: Corpus, path, per_row: int = 6, size: tuple[int, int] = (320, 240)) -> tuple[str, list[str]]:
    """PNG of one key frame per motion type (rendered in its scene); returns (path, motion types)."""
    from hsi_sim.corpus.playback import sequence_qpos
    from hsi_sim.render.video import FollowCamera, TrajectoryRenderer, caption, write_png

    chosen = {}
    for s in corpus.segments:
        chosen.setdefault(s.motion_type, s)
    tiles, labels = [], []
    for motion, s in sorted(chosen.items()):
        seq = corpus.sequences[s.sequence]
        frame = s.key_frame if s.key_frame is not None else (s.start + s.end) // 2
        lo, hi = max(0, frame - 15), min(seq.frames, frame + 15)
        scene, qpos, _ = sequence_qpos(seq, slice(lo, hi))
        q = qpos[frame - lo]
        with TrajectoryRenderer(scene.model, *size, camera=FollowCamera(distance=2.6, elevation=-22),
                                track_body="humanoid/pelvis", bounds=scene.index.bounds) as r:
            tiles.append(caption(r.frame(q, snap=True), f"{motion}: {s.texts[0]}"[:60]))
        labels.append(motion)
    while len(tiles) % per_row:
        tiles.append(np.full_like(tiles[0], 255))
    rows = [np.concatenate(tiles[i: i + per_row], axis=1) for i in range(0, len(tiles), per_row)]
    return str(write_png(np.concatenate(rows, axis=0), path)), labels
