#!/usr/bin/env bash
# Which change of v5 took the walking model's scene awareness (docs/results.md, "v7", Table 1: the
# model alone of v5-v7 walks into furniture on blocked pairs, the shipped v2 does not)? Each run
# fine-tunes the shipped generator (policies/default = v2) on the default corpus, as v5 was, with one
# of v5's three changes, plus a control with none:
#   walk_plain         configs/walk_plain.json          (the fine-tune alone: same lr, warm-up, steps)
#   walk_relative      configs/walk_relative.json       (relative goal features)
#   walk_goal_dropout  configs/walk_goal_dropout.json   (goal dropout 0.1)
#   walk_contact       configs/walk_contact.json        (the contact-hand loss 0.5)
# Resumable: rerun the same command and each run continues from OUT/resume. Then, per run:
#   for f in scheduler.json scheduler.safetensors; do cp policies/default/$f data/ablations/RUN/; done
#   hsi-sim eval --suite locomotion --trials 30 --workers 2 --policy data/ablations/RUN --out out/eval_loc_RUN --no-pictures
set -euo pipefail
cd "$(dirname "$0")/.."
HOURS="${HOURS:-0.4}"  # per run: a wall-clock cap (resumable), in case the machine is busy
for name in walk_plain walk_relative walk_goal_dropout walk_contact; do
  .venv/bin/hsi-sim train generator --corpus data/corpus/default --eval-corpus data/corpus/eval \
    --out "data/ablations/$name" --config "configs/$name.json" --init policies/default --max-hours "$HOURS" --resume
done
