# Parameters of the slam_gmapping node (apf_explorer.mapping.node.SlamGmapping), loaded
# into its private namespace by launch/mapping.launch. Technical report chapter 7.
# Names and meanings are slam_gmapping's where it has them; the values are chosen for
# worlds/rooms.world (20 x 20 m, three rooms) and the simulated Hokuyo (720 beams over
# 180 deg, 0.10..30 m, 40 Hz).

# -- frames (REP 105) ----------------------------------------------------------------
base_frame: robot_footprint   # the robot's base frame (the odometry's child frame)
odom_frame: odom              # the odometry frame
map_frame: map                # the frame the map is in; tf map -> odom is ours

# -- timing ------------------------------------------------------------------------------
transform_publish_period: 0.05 # [s] tf map -> odom period, stamped one period ahead (0 = off)
map_update_interval: 2.0       # [s sim] between /map publications (gmapping: 5; the map is
                               #   cheap to publish here and the planner may want it fresh)
tf_timeout: 0.5                # [s sim] wait for tf odom -> base at a scan's stamp (the odometry
                               #   lags when the CPU is busy; scans arriving meanwhile are dropped)
tf_rate: 40.0                  # [Hz sim] /tf as this node asks the odometry for it
                               #   (apf_explorer.simrate.request_rates; 0 = all 200 Hz): the
                               #   lidar's rate, so the poses fall on the scans' stamps
warn_period: 5.0               # [s] throttle of repeated warnings
min_valid_fraction: 0.5        # [-] a scan with fewer non-NaN ranges than this is missing data
                               # (REP 117: NaN = no measurement, +-inf are measurements); such
                               # scans and non-finite poses are refused, counted, warned about

# -- map geometry ------------------------------------------------------------------------
delta: 0.05          # [m] cell size (gmapping's default; 1/4 of the wall thickness)
# The initial extent is in the map frame (= odom at the start = the world frame when the
# robot starts at the base): the walls are at +-10.1 and two stick out to -12.4 and 12.5
# (behind other walls, never seen); the map grows in 2 m blocks if a beam reaches beyond
xmin: -12.0          # [m] initial extent in the map frame: lowest x
ymin: -12.0          # [m] initial extent: lowest y
xmax: 12.0           # [m] initial extent: highest x
ymax: 12.0           # [m] initial extent: highest y
max_map_size: 100.0  # [m] the map never grows wider or taller than this
occ_thresh: 0.25     # [-] a cell with hits / (hits + misses) above this is occupied

# -- laser ranges ---------------------------------------------------------------------------
maxRange: 0.0        # [m] readings above it count as "no return"; 0 = first scan's
                     #   range_max - 0.01 (gmapping's default) = 29.99 m
maxUrange: 20.0      # [m] beams are used up to here: longer ones clear cells up to it and
                     #   mark nothing; 0 = maxRange. The base area is 20 m wide with three cylinders in it:
                     #   at 8 m the matcher sees too little there and loses track
                     #   (benchmark replays), 12, 15 and 20 m all work, 20 m best (the
                     #   matched yaw error, ~0.003 rad, is 6 cm = 1.2 cells at 20 m)

# -- when a scan is processed (any one suffices) --------------------------------------------
linearUpdate: 1.0    # [m] travelled since the last processed scan (gmapping's default; the
                     #   robot drives at ~0.5 m/s: a matched scan every ~2 s. The other scans
                     #   cost only their header and a tf lookup. bench/map_accuracy's replays
                     #   score the same at 0.2 and 1.0 with either odometry)
angularUpdate: 0.5   # [rad] turned since the last processed scan (gmapping's default; turns
                     #   on the spot at 0.5 rad/s: one a second)
temporalUpdate: -1.0 # [s] time since the last processed scan; negative = off (gmapping)
particles: 1         # [-] one scan-matched hypothesis; no particle filter (only 1 accepted)

# -- scan matcher (apf_explorer.mapping.matcher) -------------------------------------------
scan_matching: true  # false = map from odometry alone (the benchmark's "no matching" rows)
sigma: 0.05          # [m] end-point error of the score exp(-d^2 / (2 sigma^2)) (gmapping: 0.05)
lstep: 0.05          # [m] first translation step of the hill climbing (gmapping: 0.05)
astep: 0.05          # [rad] first rotation step (gmapping: 0.05)
iterations: 5        # [-] step halvings before the climb stops (gmapping: 5): 1.6 mm, 0.09 deg
coarse_levels: 1     # [-] coarser climbs first, sigma and steps doubled per level (0 fails
                     #   on the passive-odometry benchmark run; 1 and 2 agree, 1 is finer)
search_linear: 0.2   # [m] half width of the correlative search around the prediction
                     #   before the climb (0 = climb from the prediction, as gmapping); grid
                     #   lstep*2^coarse_levels x astep/2 (225 poses). The odometry's stamps
                     #   lag its pose by up to ~0.4 s when the CPU is busy: predictions a few
                     #   degrees and a decimetre off that a greedy climb can miss
search_angular: 0.1  # [rad] half width of the search in heading
lskip: 1             # [-] use every (lskip + 1)-th beam in the matcher (gmapping: 0): 360 of
                     #   the 720 end points; bench/map_accuracy's replays score the same map
                     #   at 0, 1 and 2 (pose error max within a centimetre)
minimumScore: 0.3    # [-] mean per-beam score (0 .. 1) below which the match is refused and the
                     #   odometry pose used (gmapping's minimumScore is a sum, default 0)
max_correction_linear: 0.5   # [m] a match this far from the odometry prediction is refused
max_correction_angular: 0.6 # [rad] same for the heading (about 35 deg): passive odometry's
                             #   yaw ran 0.39 rad ahead within one 0.15 rad update on the
                             #   first turn of a benchmark run (wheel slip and a lagging stamp)
