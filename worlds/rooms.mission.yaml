# The mission of rooms.world (apf_explorer.worlds.mission; README "Your own world"): the
# rooms the robot visits, in this order, where it starts and where it returns. This is
# the navigation's only map knowledge (original-world.md); the simulator reads the
# geometry from the .world file.
rooms:
  # interior: [x_min, x_max, y_min, y_max] [m] between the inner wall faces (or a polygon
  # [[x, y], ...]); arrival: the point the robot drives to first [m], inside the room;
  # direction: the way the room extends from it (the report's "y decreased by 1");
  # max_steps: exploration steps at most (the lidar usually ends the room first).
  - name: room1
    interior: [5.1, 9.9, -9.9, -0.1]
    arrival: [7.80, -2.50]
    direction: [0.0, -1.0]
    max_steps: 8
  - name: room2
    interior: [-9.9, -5.10256, -9.9, 0.484538]
    arrival: [-7.50, -1.50]
    direction: [0.0, -1.0]
    max_steps: 8
  - name: room3
    interior: [5.1, 9.9, 0.1, 9.9]
    arrival: [7.50, 8.00]
    direction: [0.0, -1.0]
    max_steps: 8
base: [0.0, 0.0]                   # [m] start and end of the mission
spawn: {x: 0.0, y: 0.0, yaw: 0.0}  # [m, m, rad] (launch args x y yaw override it)
