"""Show a policy folder, or route one stage kind's windows to another policy's generator.

``hsi-sim policy show POLICY`` lists the folder's networks and which generator samples each stage
kind. ``hsi-sim policy route POLICY --stage KIND --generator SOURCE`` copies SOURCE's
``generator.*`` into ``POLICY/stages/KIND/`` and writes ``POLICY/policy.json``, so the rollout
samples KIND windows from it (e.g. a walking generator with the interactions of another);
``--generator own`` routes KIND back to the folder's own generator. ``--stage`` may also name a motion type
(e.g. ``turn``), whose route overrides its stage kind's; ``--generator inherit`` removes such a route. A
``--generator`` inside POLICY (``POLICY/stages/lie_down``) is shared rather than copied. The
model card is rewritten. ``hsi-sim policy cap POLICY --stage MOTION --frames N`` caps the progress the
generator is given for that motion type at N (30 fps frames from the stage's start; 0 removes the cap),
kept in ``policy.json`` (``RolloutEngine.model_progress``)."""

from __future__ import annotations

import argparse
import json

NAME = "policy"
HELP = "show a policy folder; route a stage kind to another policy's generator; cap a motion type's progress"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("show", "route", "cap"))
    p.add_argument("policy", help="policy folder or a name under policies/")
    p.add_argument("--stage", default=None, help="stage kind to route (route): locomotion, reach, scene_interaction, "
                                                  "hand_held, release; or a motion type (turn, ...)")
    p.add_argument("--generator", default=None,
                   help="policy folder whose generator takes the stage's windows, 'own', or 'inherit' (a motion type "
                        "follows its stage kind) (route)")
    p.add_argument("--frames", type=int, default=None,
                   help="the largest progress (30 fps frames) the generator is given for --stage's motion type; 0 "
                        "removes the cap (cap)")
    p.add_argument("--json", action="store_true", help="print the folder's routes and caps as JSON (show)")


def run(args: argparse.Namespace) -> int:
    from hsi_sim.errors import UserError
    from hsi_sim.model.checkpoint import read_progress_caps, read_routes, write_policy_json
    from hsi_sim.rollout.policy import resolve_policy, route_stage
    from hsi_sim.train.model_card import write_model_card
    from hsi_sim.vocabulary.stages import STAGES, routable

    folder = resolve_policy(args.policy)
    if args.action == "cap":
        if args.stage is None or args.frames is None:
            raise UserError("policy cap needs --stage MOTION and --frames N (0 removes the cap)")
        if args.stage in STAGES or not routable(args.stage):
            raise UserError(f"--stage {args.stage!r} is not a motion type; name one such as sit_down or lie_down")
        if args.frames < 0:
            raise UserError(f"--frames {args.frames} is negative; give the largest progress in frames, or 0 to remove")
        caps = read_progress_caps(folder)
        caps.pop(args.stage, None)
        if args.frames:
            caps[args.stage] = args.frames
        write_policy_json(folder, progress_caps=caps)
        write_model_card(folder)
    if args.action == "route":
        if args.stage is None or args.generator is None:
            raise UserError("policy route needs --stage KIND and --generator SOURCE (a policy folder, or 'own')")
        route_stage(folder, args.stage, None if args.generator in ("own", "inherit") else args.generator,
                    inherit=args.generator == "inherit")
        write_model_card(folder)
    routes = read_routes(folder)
    table = {kind: str(routes[kind]) if kind in routes else str(folder)
             for kind in (*STAGES, *sorted(k for k in routes if k not in STAGES))}
    caps = read_progress_caps(folder)
    if args.json:
        print(json.dumps({"policy": str(folder), "stage_generators": table, "progress_caps": caps}))
        return 0
    print(f"policy {folder}")
    for kind, where in table.items():
        print(f"  {kind:18s} generator in {where}{'' if kind in routes and routes[kind] != folder else ' (its own)'}")
    print(f"  scheduler          {'in ' + str(folder) if (folder / 'scheduler.json').is_file() else 'none'}")
    for motion, frames in caps.items():
        print(f"  {motion:18s} progress capped at {frames} frames ({frames / 30:.1f} s)")
    return 0
