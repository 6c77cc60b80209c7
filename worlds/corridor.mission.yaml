# The mission of corridor.world (apf_explorer.worlds.mission; README "Your own world"):
# the rooms the robot visits, in this order, where it starts and where it returns.
rooms:
  # interior: [x_min, x_max, y_min, y_max] [m] between the inner wall faces (or a polygon
  # [[x, y], ...]); arrival: the point the robot drives to first [m], inside the room past
  # its door; direction: the way the room extends from there (exploration steps go that
  # way); max_steps: exploration steps at most (the lidar usually ends the room first).
  - name: south_west
    interior: [-7.9, 0.9, -6.9, -2.1]
    arrival: [-2.5, -4.0]
    direction: [0.0, -1.0]
    max_steps: 6
  - name: north                     # across the corridor: the way back from south_west
    interior: [-7.9, 7.9, 2.1, 6.9] #   slides east along the corridor's north wall
    arrival: [4.75, 3.5]
    direction: [0.0, 1.0]           # it extends north of its door
    max_steps: 6
  - name: south_east                # straight across the corridor from north's door
    interior: [1.1, 7.9, -6.9, -2.1]
    arrival: [4.75, -3.5]
    direction: [0.0, -1.0]
    max_steps: 6
base: [-6.0, 0.5]                    # [m] start and end of the mission
spawn: {x: -6.0, y: 0.5, yaw: 0.0}   # [m, m, rad] (launch args x y yaw override it)
