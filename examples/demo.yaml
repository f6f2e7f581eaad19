# `make demo`: the trained default policy rolls this out in living_room_01.
scene: living_room_01
seed: 0
start: [2.2, 1.2, 180]        # x m, y m, heading degrees: across the room from the cup
steps:
  - pick up the cup
  - sit on the sofa
