"""Show a policy folder, or route one stage kind's windows to another policy's generator.

``hsi-sim policy show POLICY`` lists the folder's networks and which generator samples each stage
kind. ``hsi-sim policy route POLICY --stage KIND --generator SOURCE`` copies SOURCE's
``generator.*`` into ``POLICY/stages/KIND/`` and writes ``POLICY/policy.json``, so the rollout
samples KIND windows from it (e.g. a walking generator with the interactions of another);
``--generator own`` routes KIND back to the folder's own generator. ``--stage`` may also name a motion type
(e.g. ``turn``), whose route overrides its stage kind's; ``--generator inherit`` removes such a route. The
model card is rewritten."""

from __future__ import annotations

import argparse
import json

NAME = "policy"
HELP = "show a policy folder; route a stage kind to another policy's generator"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("show", "route"))
    p.add_argument("policy", help="policy folder or a name under policies/")
    p.add_argument("--stage", default=None, help="stage kind to route (route): locomotion, reach, scene_interaction, "
                                                  "hand_held, release; or a motion type (turn, ...)")
    p.add_argument("--generator", default=None,
                   help="policy folder whose generator takes the stage's windows, 'own', or 'inherit' (a motion type "
                        "follows its stage kind) (route)")
    p.add_argument("--json", action="store_true", help="print the folder's routes as JSON (show)")


def run(args: argparse.Namespace) -> int:
    from hsi_sim.errors import UserError
    from hsi_sim.model.checkpoint import read_routes
    from hsi_sim.rollout.policy import resolve_policy, route_stage
    from hsi_sim.train.model_card import write_model_card
    from hsi_sim.vocabulary.stages import STAGES

    folder = resolve_policy(args.policy)
    if args.action == "route":
        if args.stage is None or args.generator is None:
            raise UserError("policy route needs --stage KIND and --generator SOURCE (a policy folder, or 'own')")
        route_stage(folder, args.stage, None if args.generator in ("own", "inherit") else args.generator,
                    inherit=args.generator == "inherit")
        write_model_card(folder)
    routes = read_routes(folder)
    table = {kind: str(routes[kind]) if kind in routes else str(folder)
             for kind in (*STAGES, *sorted(k for k in routes if k not in STAGES))}
    if args.json:
        print(json.dumps({"policy": str(folder), "stage_generators": table}))
        return 0
    print(f"policy {folder}")
    for kind, where in table.items():
        print(f"  {kind:18s} generator in {where}{'' if kind in routes and routes[kind] != folder else ' (its own)'}")
    print(f"  scheduler          {'in ' + str(folder) if (folder / 'scheduler.json').is_file() else 'none'}")
    return 0
