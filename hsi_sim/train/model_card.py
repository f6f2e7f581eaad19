"""The model card (``README.md``) of a policy folder, written from its checkpoint JSON files.

States what every user of a policy needs: the data and its licence, the configuration, the
command, the training time and the validation figures (read from the files, never typed in)."""

from __future__ import annotations

import json
from pathlib import Path

from hsi_sim.model.checkpoint import atomic_write_text, read_progress_caps, read_routes

LICENCE = (
    "The default corpus is built from third-party motion capture: the Bandai-Namco Research Motion "
    "dataset (CC BY-NC 4.0) and the CMU Graphics Lab Motion Capture Database (free for research and "
    "commercial use; acknowledgement: \"The data used in this project was obtained from mocap.cs.cmu.edu. "
    "The database was created with funding from NSF EIA-0196217.\"). Weights trained on it are derived from "
    "CC BY-NC 4.0 data: **use them for non-commercial purposes only**, with attribution to Bandai Namco "
    "Research Inc.; the code is Apache-2.0.")


def _section(kind: str, meta: dict) -> list[str]:
    info = meta.get("info", {})
    val = info.get("validation", {})
    cfg = meta["config"]
    lines = [f"## {kind}", "",
             f"- parameters: {info.get('parameters', '?'):,}" if isinstance(info.get("parameters"), int)
             else "- parameters: ?",
             f"- trained steps: {info.get('step')} (configured {info.get('train', {}).get('steps')}), "
             f"{info.get('seconds', 0) / 3600:.2f} h on {info.get('machine', '?')}, torch {info.get('torch', '?')}",
             f"- corpus: `{info.get('corpus')}` ({info.get('corpus_hours', 0):.2f} h, "
             f"{info.get('train_windows')} windows), validation: `{info.get('eval_corpus')}` "
             f"({info.get('eval_windows')} windows)",
             f"- command: `{info.get('command')}`", "",
             "Validation (EMA weights, at the last checkpoint):", ""]
    lines += [f"| {k} | {v:.4g} |" if isinstance(v, float) else f"| {k} | {v} |" for k, v in val.items()]
    if val:
        lines.insert(len(lines) - len(val), "| metric | value |\n|---|---|")
    lines += ["", "Configuration:", "", "```json", json.dumps(cfg, indent=1), "```", ""]
    return lines


def write_model_card(folder: str | Path) -> Path:
    folder = Path(folder)
    lines = [f"# Policy `{folder.name}`", "",
             "Trained by `hsi-sim train`; the figures below are read from the checkpoint files "
             "(`*.json`), the training curves are in `*_log.jsonl`.", ""]
    routes = read_routes(folder)
    for kind in ("generator", "scheduler"):
        path = folder / f"{kind}.json"
        if path.is_file():
            routed = kind == "generator" and routes
            own = [k for k, sub in routes.items() if sub == folder]
            title = (f"{kind} (the windows of every stage kind not routed below"
                     f"{''.join(f'; and {k} windows' for k in own)})" if routed else kind)
            lines += _section(title, json.loads(path.read_text()))
    shared: dict[Path, list[str]] = {}
    for stage_kind, sub in routes.items():
        shared.setdefault(sub, []).append(stage_kind)
    for sub, kinds in shared.items():  # generators of their own for some stage kinds (one section per folder)
        path = sub / "generator.json"
        if sub != folder and path.is_file():
            lines += _section(f"generator for {' and '.join(kinds)} windows (`{sub.relative_to(folder)}`)",
                              json.loads(path.read_text()))
            if (sub / "SOURCE").is_file():
                lines += [(sub / "SOURCE").read_text().strip(), ""]
    caps = read_progress_caps(folder)
    if caps:  # policy.json: what the rollout gives the generators as progress
        lines += ["## Progress caps", "", "The rollout gives the generator at most this progress (30 fps frames from "
                  "the stage's start) for these motion types (`policy.json`, `hsi-sim policy cap`):", ""]
        lines += [f"- {motion}: {frames} frames ({frames / 30:.1f} s)" for motion, frames in caps.items()] + [""]
    notes = folder / "NOTES.md"
    if notes.is_file():  # what the files cannot say (e.g. where the training corpus lives now)
        lines += ["## Notes", "", notes.read_text().strip(), ""]
    lines += ["## Data and licence", "", LICENCE, ""]
    path = folder / "README.md"
    atomic_write_text(path, "\n".join(lines))
    return path
