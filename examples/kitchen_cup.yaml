# A scripted episode: four instructions in sequence in one kitchen.
# Run with: hsi-sim run examples/kitchen_cup.yaml --video
scene: kitchen_01
seed: 0
video: false
steps:
  - walk to the counter
  - pick up the cup
  - put it on the kitchen island
  - sit on the stool
