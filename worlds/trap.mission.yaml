# The mission of trap.world: the rooms, base and spawn pose of worlds/rooms.world
# (its interiors snapped to the wall faces), written by apf_explorer.worlds.generator.
rooms:                 # visited in this order (apf_explorer.worlds.mission)
  - name: room1
    interior: [5.1, 9.9, -9.9, -0.1]   # [m]
    arrival: [7.8, -2.5]   # [m]
    direction: [0.0, -1.0]
    max_steps: 8
  - name: room2
    interior: [-9.9, -5.10256, -9.9, 0.48454]   # [m]
    arrival: [-7.5, -1.5]   # [m]
    direction: [0.0, -1.0]
    max_steps: 8
  - name: room3
    interior: [5.1, 9.9, 0.1, 9.9]   # [m]
    arrival: [7.5, 8.0]   # [m]
    direction: [0.0, -1.0]
    max_steps: 8
base: [0.0, 0.0]             # [m]
spawn: {x: 0.0, y: 0.0, yaw: 0.0}   # [m, m, rad]
