#!/usr/bin/env bash
# Table 3's trained ablations, each with the same budget as its matching "ours" row (STEPS
# optimizer steps of the default preset on CORPUS, default data/corpus/default, the path steering goals):
#   ours_<STEPS>        configs/path_goals.json
#   no_frame_<STEPS>    configs/ablation_no_frame.json   (text without the progress frame embedding)
#   single_grid_<STEPS> configs/ablation_single_grid.json (one voxel grid instead of the dual grid)
#   ours_seed1_<STEPS>, no_frame_seed1_<STEPS>: the first two from training seed 1 (a second draw of
#                       the pair, for the spread between training runs; not in the default RUNS)
# RUNS picks some of them (default: all three, in this order). Resumable: rerun the same command and
# each run continues from OUT/resume. Then:
#   hsi-sim eval --suite interaction --ablation ours_<STEPS> data/ablations/ours_<STEPS> \
#     --ablation no_frame_<STEPS> data/ablations/no_frame_<STEPS> --ablation single_grid_<STEPS> ... --out out/eval
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS="${STEPS:-800}"
HOURS="${HOURS:-0.6}"  # per run: a wall-clock cap (resumable), in case the machine is busy
RUNS="${RUNS:-ours no_frame single_grid}"
CORPUS="${CORPUS:-data/corpus/default}"
OUT="${OUT:-data/ablations}"
declare -A CONFIG=([ours]=configs/path_goals.json [no_frame]=configs/ablation_no_frame.json
                   [single_grid]=configs/ablation_single_grid.json [ours_seed1]=configs/path_goals_seed1.json
                   [no_frame_seed1]=configs/ablation_no_frame_seed1.json)
for name in $RUNS; do
  config="${CONFIG[$name]:?unknown run $name: pick from ${!CONFIG[*]}}"
  .venv/bin/hsi-sim train generator --corpus "$CORPUS" --eval-corpus data/corpus/eval \
    --out "$OUT/${name}_${STEPS}" --config "$config" --steps "$STEPS" --max-hours "$HOURS" --resume
done
