"""Physical-plausibility checks of a saved trajectory (.npz with scene, qpos (T, 91) and optional
rest, object_names, object_qpos, fps; see hsi_sim.checks.trajectory): scene penetration of 10,475
skin points, foot sliding, ground penetration and floating, contacts, object drop tests."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

NAME = "check"
HELP = "physical-plausibility report of a trajectory (.npz)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", type=Path,
                   help="trajectory .npz (scene, qpos (T, 91), optional rest, object_names, object_qpos, fps)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _opt(value: float | None, fmt: str, scale: float = 1.0) -> str:
    return "n/a" if value is None else format(scale * value, fmt)


def summary(report: dict) -> list[str]:
    """Short human-readable lines of a :func:`hsi_sim.checks.trajectory.run_checks` report."""
    pen, feet, ground = report["penetration"], report["foot_sliding"], report["ground"]
    height = ground["floating_height_mean_m"]
    lines = [
        f"scene {report['scene']}: {report['frames']} frames at {report['fps']:g} fps, {report['points']} skin points",
        f"penetration (floor excluded): Pene%scene {100 * pen['pene_scene']:.3f}%, Pene_mean {pen['pene_mean_m']:.3f} m, "
        f"Pene_max {pen['pene_max_m']:.3f} m, deepest point {pen['max_depth_m']:.3f} m",
        f"foot sliding: {_opt(feet['foot_sliding_cm'], '.3f')} cm/frame at 30 fps; in contact: "
        f"{_opt(feet['contact_ankles'], '.0f', 100)}% of ankle-frames (H 0.08 m), "
        f"{_opt(feet['contact_feet'], '.0f', 100)}% of foot-joint-frames (H 0.04 m)",
        f"ground: below floor mean {ground['ground_pene_mean_m']:.3f} m, max {ground['ground_pene_max_m']:.3f} m; "
        f"floating {100 * ground['floating_fraction']:.1f}% of frames"
        + (f" (mean height {height:.3f} m)" if height is not None else ""),
    ]
    contacts = ", ".join(f"{c['body']}-{c['other']} {c['frames']} frames (max depth {c['max_depth_m']:.3f} m)"
                         for c in report["contacts"][:6])
    more = len(report["contacts"]) - 6
    lines.append(f"contacts: {contacts or 'none'}" + (f", and {more} more" if more > 0 else ""))
    for o in report.get("objects", []):
        if o["came_to_rest"]:
            state = f"rests on {o['support'] or 'nothing'} after {o['time_s']:.2f} s"
        else:
            state = f"not at rest after {o['time_s']:.2f} s"
        flags = [f for f in ("fell_through", "flew_away") if o[f]]
        lines.append(f"object {o['object']} when let go: {state}, moved {o['travelled_m']:.3f} m"
                     + (f" [{', '.join(flags)}]" if flags else ""))
    return lines


def run(args: argparse.Namespace) -> int:
    from hsi_sim.checks.trajectory import run_checks

    report = run_checks(args.file)
    if args.json:
        print(json.dumps(report))
    else:
        print("\n".join(summary(report)))
    return 0
