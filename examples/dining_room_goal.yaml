# An explicit goal overrides grounding: walk to a point, then take a seat.
scene: dining_room_02
start: [-1.0, 1.5, 0]
steps:
  - {instruction: walk over there, goal: [1.0, -1.0, 0.0]}
  - sit on the chair by the table
