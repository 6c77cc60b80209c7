# Unseen worlds: the world generator (apf_explorer.worlds.generator) and the Monte-Carlo
# benchmark (bench/montecarlo, apf_explorer.analysis.montecarlo), issue 9.
# Paths are relative to the package folder. Distances in metres, times in simulated seconds.

generator:
  base_world: worlds/rooms.world        # the world every generated world starts from
  # The rooms (interiors, arrival points), the base and the spawn point are the base
  # world's own (its mission file, worlds/rooms.mission.yaml). Each interior side is
  # snapped to the wall faces the SDF has within face_snap of it (facing into the room);
  # the innermost face found is the room's boundary. A room's marker is the base world's
  # marker inside it.
  face_snap: 0.35          # [m] how far a wall face may lie from an approximate room side
  face_tolerance: 0.05     # [m] a face this far outside the interior still bounds the room
                           #     (room 1's west side: faces at x 5.083 and 5.1)

  # -- markers: moved to a random place on an inner wall face of their own room ----------
  marker_z: [0.1, 0.5]     # [m] height of the marker centre, uniform in this range (issue 9)
  marker_end_margin: 0.05  # [m] from the plate's edge to a wall end, corner or door
  marker_front_depth: 0.3  # [m] in front of the plate (and end margins) no wall may stand
  marker_view_depth: 1.0   # [m] in front of the plate (and view margins) no cylinder may stand
  marker_view_margin: 0.2  # [m] beside the plate, for the cylinder check
  marker_spacing: 0.4      # [m] least distance between two marker centres

  # -- cylinders: each moved by up to cylinder_shift, uniform over the disc ------------
  cylinder_shift: 0.5      # [m] largest move (issue 9)
  robot_radius: 0.31       # [m] the robot's bounding circle (wheels out to +-0.225 m,
                           #     camera 0.21 m ahead of the axle)
  passage_margin: 0.2      # [m] gaps between obstacles >= 2 robot_radius + this (0.82 m;
                           #     the original's narrowest gap, cylinder 1 to the room 3
                           #     wall, is 0.91 m)
  point_margin: 0.5        # [m] obstacles >= robot_radius + this from the spawn point and
                           #     every arrival point (0.81 m)
  max_tries: 2000          # random draws per object before the generator gives up

  # -- trap: a U of three boxes across a leg of the mission, its mouth toward the robot --
  trap:
    leg_start: [4.5, -1.5]   # [m] where the robot leaves room 1 toward room 2 (it retraces
                             #     3.5 m of its way in, which came from the base)
    leg_end: room2           # a room name (its arrival point) or [x, y]
    marker_room: room2       # the trap run searches this room's marker (rooms 1 then 2)
    along: [6.5, 8.0]        # [m] leg start to the inner face of the U's back, uniform
    lateral: [-0.2, 0.2]     # [m] the U's centre line beside the leg (left +), uniform
    yaw_jitter_deg: 5.0      # [deg] the U turned by up to this from the leg's direction
    inner_width: [1.6, 2.0]  # [m] between the arms' inner faces, uniform
    depth: [1.0, 1.4]        # [m] from the back's inner face to the mouth, uniform
    thickness: 0.2           # [m] of the three boxes
    height: 1.0              # [m] of the three boxes (the lidar is 0.2 m up)
    rgba: [0.55, 0.42, 0.3, 1.0]   # plain brown
    # The class of trap worlds (issue 14; trap_world(seed, variant=i), bench/montecarlo
    # --trap N cycles through them): a U or an L (``shapes``; an L keeps one arm, left or
    # right at random) of the sizes above, on every leg of the tour, mid-leg and, where the
    # leg passes a door, just before it; the mouth toward the leg's start; the passage
    # and point clearances above keep a way round it open. Legs as the mission drives
    # them: start = where the robot leaves (the spawn, or the retrace point 3.5 m back
    # on its way into the previous room), end = a room's arrival point or base,
    # door = where the leg passes the door of the room it enters (original-world.md:
    # room 1's west opening x 5, y -4.03..-0.1; room 2's east opening x -5, y
    # -2.57..0.48; room 3's west opening x 5, y 6.3..9.9), marker_room = the room whose
    # marker the run searches, so that the mission drives that leg.
    # A leg may narrow mid_along, lateral, inner_width, depth or door_distance for itself:
    # the first leg passes cylinder 1 1.1 m away and room 1's door 1.5 m after it, so its
    # trap stands between the spawn and the cylinder, smaller (outer 1.4-1.7 m); room 3's
    # opening starts 0.9 m from where the way to it passes the wall's end.
    legs:
      - {name: base_room1, start: [0.0, 0.0], end: room1, marker_room: room1, door: null,
         mid_along: [0.22, 0.25], lateral: [-0.6, -0.3], inner_width: [1.0, 1.3],
         depth: [0.8, 0.9]}
      - {name: room1_room2, start: [4.5, -1.5], end: room2, marker_room: room2, door: [-5.0, -1.5]}
      - {name: room2_room3, start: [-4.0, -1.5], end: room3, marker_room: room3, door: [5.0, 8.1],
         lateral: [0.3, 0.8], door_distance: [1.2, 2.0]}
      - {name: room3_base, start: [4.2, 6.9], end: base, marker_room: room3, door: null}
    shapes: [U, L]
    mid_along: [0.35, 0.65]  # [-] mid-leg: the U's back at this fraction of the leg, uniform
    door_distance: [0.6, 2.0] # [m] door: from the back's outer face to the door, uniform

bench:
  absent_id: 99            # marker id in no room (not_found expected), ...
  absent_probability: 0.1  # ... searched instead of a present id one time in ten
  base_tolerance: 0.5      # [m] final ground-truth distance to the base for a success
  trap_window: 60.0        # [s] simulated: the trap must be passed this soon after the
                           #     first local minimum near it (or after entering it); a
                           #     trap run that never meets it has not tested it and fails
  trap_entry_margin: 0.5   # [m] the pocket counts from this far in front of the mouth
  trap_minimum_radius: 3.0 # [m] a local minimum this close to the U's centre is the trap's
  trap_through_margin: 0.5 # [m] through = this far past the U's back along the leg
  goal_rate: 0.95          # successes / runs for the goal (issue 9: 19 of 20)
  wall_timeout: 5400.0     # [s] wall time per mission before it is stopped (loaded machine)
