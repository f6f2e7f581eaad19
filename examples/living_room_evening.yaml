# Pick up the remote, sit on the sofa with it, then get up and put it back on the coffee table.
scene: living_room_01
seed: 1
steps:
  - pick up the remote
  - sit on the couch
  - stand up
  - put the remote on the coffee table
