"""Shared by the reliability, interrupt and fuzz tests: the shipped policy, an untrained tiny one,
small scene files, and the CLI called in-process with its output captured."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from hsi_sim.paths import policies_dir

SCENE = "living_room_01"
WALK = "walk to the sofa"  # one locomotion stage, about 5 windows from the default start

ROOM_XML = """<mujoco model="{name}">
  <custom><numeric name="hsi:bounds" data="-2 -2 2 2"/><text name="hsi:room_type" data="office"/></custom>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05"/>
    <body name="table_1" pos="1.2 1.2 0">
      <geom type="box" size="0.4 0.3 0.37" pos="0 0 0.37"/>
      <site name="table_1:place" pos="0 0 0.74" type="box" size="0.3 0.2 0.001" group="3"/>
    </body>
    <body name="chair_1" pos="-1.2 1.2 0">
      <geom type="box" size="0.25 0.25 0.22" pos="0 0 0.22"/>
      <site name="chair_1:sit" pos="0 0 0.54" group="3"/>
    </body>
    <body name="cup_1" pos="1.2 1.2 0.79">
      <freejoint/><geom type="cylinder" size="0.04 0.05" mass="0.3"/>
      <site name="cup_1:grasp" pos="0.04 0 0" group="3"/>
    </body>
  </worldbody>
</mujoco>
"""


def default_policy() -> Path:
    p = policies_dir() / "default"
    if not (p / "generator.safetensors").is_file():
        pytest.skip("the shipped policy (policies/default) is not there")
    return p


def copy_policy(dst: Path, with_scheduler: bool = True) -> Path:
    src = default_policy()
    dst.mkdir(parents=True, exist_ok=True)
    names = ["generator.json", "generator.safetensors", "start_pose.json"]
    names += ["scheduler.json", "scheduler.safetensors"] if with_scheduler else []
    for n in names:
        shutil.copy(src / n, dst / n)
    return dst


def tiny_policy(dst: Path) -> Path:
    """An untrained tiny generator (no scheduler) with the shipped policy's stats and start pose:
    rolls out in milliseconds a window (nonsense motion, but motion)."""
    import torch

    from hsi_sim.model.checkpoint import read_meta, save_network
    from hsi_sim.model.config import PRESETS
    from hsi_sim.model.denoiser import MotionDenoiser

    src = default_policy()
    meta = read_meta(src, "generator")
    cfg = PRESETS["tiny"]["generator"]
    torch.manual_seed(0)
    save_network(dst, "generator", MotionDenoiser(cfg), cfg, meta["stats"])
    shutil.copy(src / "start_pose.json", dst / "start_pose.json")
    return dst


def write_room(path: Path, **replace: str) -> Path:
    xml = ROOM_XML.format(name=path.stem)
    for old, new in replace.items():
        xml = xml.replace(old, new)
    path.write_text(xml)
    return path


def cli(capsys, *argv) -> tuple[int, str, str]:
    from hsi_sim.cli.main import main

    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line_error(err: str) -> str:
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("hsi-sim: error: ") and "Traceback" not in err, err
    return lines[0]


def no_partial_files(folder: Path) -> bool:
    return not folder.exists() or not [p for p in folder.rglob("*") if ".partial" in p.name]


def meta(folder: Path) -> dict:
    return json.loads((folder / "episode.json").read_text())
