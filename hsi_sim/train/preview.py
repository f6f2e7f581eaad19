"""Rollout-free samples of a trained generator, one per motion type, as a contact sheet to look at.

For each motion type of a corpus: its first segment long enough for ``windows`` windows; the
history is the data's first 2 frames at the segment start; each next window is sampled from the
last 2 generated frames, with the segment's text, the progress frame number advancing 42 per
window, the stage goals and the dual voxels computed at the generated pose (the data's object
poses). So the conditions are the data's but the motion is the model's own for
``windows × 1.4 s``. A tile pair shows the data and the sample at the same final frame; the
sample's error against the data (mean per joint, metres) is returned per motion type."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from hsi_sim import skeleton as sk
from hsi_sim.conditions.voxels import as_channels
from hsi_sim.corpus.format import Corpus, Sequence
from hsi_sim.corpus.windows import CorpusWindows, WindowSpec, _goals
from hsi_sim.model.denoiser import single_conditions
from hsi_sim.model.generator import MotionGenerator
from hsi_sim.model.text import text_encoder
from hsi_sim.vocabulary.stages import STAGES


def data_conditions(ds: CorpusWindows, s: int, seg, frame: int, origin: np.ndarray, yaw: float, text: np.ndarray,
                    progress: int) -> dict[str, torch.Tensor]:
    """A batch-1 condition dict for a window of sequence ``s`` / segment ``seg`` whose canonical frame
    is (``origin``, ``yaw``): the segment's goals, the dual voxels there with the data's object poses
    at source ``frame``, ``text`` (embedding) and ``progress``."""
    seq = ds.corpus.sequences[s]
    hand, has_hand, pelvis, has_pelvis = _goals(seg, origin, yaw)
    vox, adr = ds._scene(s)
    goal_xy = (np.asarray(seg.pelvis_goal) if seg.pelvis_goal is not None
               else np.asarray(seg.hand_goal)[:2] if seg.hand_goal is not None else None)
    poses = seq.object_pose[frame] if seq.object_names else np.zeros((0, 7))
    voxels = as_channels(vox.dual(origin[:2], yaw, seg.stage, goal_xy, adr, poses)).astype(np.float32)
    return single_conditions(text, progress, voxels, STAGES.index(seg.stage), hand, has_hand, pelvis, has_pelvis,
                             seg.need_scene)


def sample_motion_types(generator: MotionGenerator, corpus: Corpus | str | os.PathLike, windows: int = 3,
                        seed: int = 0) -> list[dict]:
    """Per motion type: {motion_type, text, sequence, frames (source), data (T, 28, 3), sample (T, 28, 3)}
    at 10 fps in the world frame, T = 2 + 14 * windows."""
    ds = CorpusWindows(corpus, normalize=False)
    spec: WindowSpec = ds.spec
    step, gen_frames = spec.step, spec.frames - spec.history
    need = (spec.history + gen_frames * windows - 1) * step + 1
    chosen: dict[str, int] = {}
    for k, seg in enumerate(ds.corpus.segments):
        if seg.motion_type not in chosen and seg.end - seg.start >= need \
                and seg.start + need <= ds.corpus.sequences[seg.sequence].frames:
            chosen[seg.motion_type] = k
    enc = text_encoder(generator.cfg.text_encoder)
    g = torch.Generator().manual_seed(seed)
    out = []
    for motion_type, k in sorted(chosen.items()):
        seg = ds.corpus.segments[k]
        s, seq = seg.sequence, ds.corpus.sequences[seg.sequence]
        frames = seg.start + step * np.arange(spec.history + gen_frames * windows)
        data = seq.joints[frames].astype(np.float64)
        sample = [data[: spec.history]]
        text = enc.encode([seg.texts[0]])[0]
        for w in range(windows):
            hist = np.concatenate(sample)[-spec.history:]
            origin, yaw = sk.canonical_transform(hist[None])
            origin, yaw = origin[0], float(yaw[0])
            start = int(frames[w * gen_frames])
            cond = data_conditions(ds, s, seg, start, origin, yaw, text, start + spec.first_generated - seg.start)
            window = generator.sample(sk.to_frame(hist[None], origin[None], np.array([yaw])), cond, g)[0]
            sample.append(sk.from_frame(window[None].astype(np.float64), origin[None], np.array([yaw]))[0, spec.history:])
        sample = np.concatenate(sample)
        err = float(np.linalg.norm(sample[spec.history:] - data[spec.history:], axis=-1).mean())
        out.append({"motion_type": motion_type, "text": seg.texts[0], "sequence": s, "frames": frames,
                    "data": data, "sample": sample, "error_m": err, "scene": seq.scene})
    return out


def _upsample(joints: np.ndarray, factor: int) -> np.ndarray:
    """Linear interpolation of (T, 28, 3) to (factor (T - 1) + 1, 28, 3)."""
    t = np.arange(len(joints))
    fine = np.linspace(0, len(joints) - 1, factor * (len(joints) - 1) + 1)
    flat = joints.reshape(len(joints), -1)
    return np.stack([np.interp(fine, t, flat[:, i]) for i in range(flat.shape[1])], axis=1).reshape(-1, 28, 3)


def preview_sheet(samples: list[dict], corpus: Corpus, path: str | os.PathLike, pairs_per_row: int = 3,
                  size: tuple[int, int] = (320, 240)) -> Path:
    """PNG: per motion type the data | the sample at the final frame, captioned."""
    from hsi_sim.corpus.playback import sequence_qpos
    from hsi_sim.render.video import FollowCamera, TrajectoryRenderer, caption, write_png

    tiles = []
    for smp in samples:
        seq = corpus.sequences[smp["sequence"]]
        last = int(smp["frames"][-1])
        for label, joints in (("data", smp["data"]), ("sample", smp["sample"])):
            fine = _upsample(joints, 3).astype(np.float32)
            first = int(smp["frames"][0])
            pose = seq.object_pose[first: last + 1] if seq.object_names else None
            fake = Sequence(seq.name, seq.scene, fine, list(seq.object_names), pose)
            scene, qpos, _ = sequence_qpos(fake)
            with TrajectoryRenderer(scene.model, *size, camera=FollowCamera(distance=2.6, elevation=-22),
                                    track_body="humanoid/pelvis", bounds=scene.index.bounds) as r:
                text = f"{label} {smp['motion_type']}" + (f" err {smp['error_m']:.2f} m" if label == "sample" else "")
                tiles.append(caption(r.frame(qpos[-1], snap=True), text[:60]))
    per_row = 2 * pairs_per_row
    while len(tiles) % per_row:
        tiles.append(np.full_like(tiles[0], 255))
    rows = [np.concatenate(tiles[i: i + per_row], axis=1) for i in range(0, len(tiles), per_row)]
    return write_png(np.concatenate(rows, axis=0), path)
