# The mission of tiny.world (tests only; README "Your own world" for the keys).
rooms:
  - name: room1
    interior: [1.1, 3.9, -2.9, 2.9]
    arrival: [2.0, 0.0]
    direction: [1.0, 0.0]
    max_steps: 3
base: [-2.5, 0.0]
spawn: {x: -2.5, y: 0.0, yaw: 0.0}
