# ArUco marker publisher (apf_explorer.vision.node.ArucoMarkerPublisher), loaded into its
# private namespace by launch/aruco.launch. Technical report chapter 5. The same defaults
# are in the node's SCHEMA and apf_explorer.vision.detector.DETECTOR_PARAMS (a unit test
# checks they agree, and that each comment opens with the declaration's [unit] and doc).

# -- markers -------------------------------------------------------------------------------
dictionary: DICT_ARUCO_ORIGINAL  # OpenCV predefined dictionary (any name of cv2.aruco's
                                 # DICT_*): the original's ArUco one
marker_size: 0.09          # [m] printed side, black border included (the original's aruco.launch)
image_is_rectified: true   # true: intrinsics from camera_info P, no distortion (else K and D);
                           # aruco_ros's default

# -- frames ------------------------------------------------------------------------------
camera_frame: ""           # frame of the poses; "" = the image's header.frame_id
reference_frame: ""        # "" = poses in the camera frame; else transformed with tf2 (a frame
                           # whose transform is not available gets no ~markers message)
transform_timeout: 0.1     # [s] simulated; wait this long for the tf at the image stamp

# -- output ------------------------------------------------------------------------------
marker_lifetime: 0.5       # [s] lifetime of the ~markers rviz markers (0 = forever)
warn_period: 5.0           # [s] throttle period of repeated warnings (wall-clock while waiting
                           # for camera_info, simulated otherwise)
stats_period: 60.0         # [s] simulated; period of the latency / CPU log line (0 = at exit only)
opencv_threads: 1          # [-] threads of OpenCV's parallel loops (cv2.setNumThreads; 0 = one
                           # per core): one detection pass has little to split, and waking a
                           # pool for it costs more CPU than it saves

# -- detector (cv2.aruco.DetectorParameters) -------------------------------------------------
# OpenCV 4.10's defaults except the four marked "tuned", chosen with bench/aruco_range on
# the simulator's camera (640 x 480, hfov 1.047 rad: fx = 554 px, so a 0.09 m marker is
# 50 / d[m] px wide: 7 cells of 2.0 px at 3.5 m). The range is limited by how the cells
# fall on the pixel grid, not by these settings: window sizes, threshold constant,
# polygon accuracy, Otsu deviation and corner distance made no difference there.
# The detector's cost is one adaptive threshold + contour search per window size, so
# the fewest windows that keep the range are used.
corner_refinement: SUBPIX            # corner refinement method (NONE | SUBPIX | CONTOUR |
                                     # APRILTAG); tuned (OpenCV: NONE): ids are the same, SUBPIX halves the distance error
                                     # (<= 4.3 % up to 3.5 m against 8 % unrefined)
corner_refinement_win_size: 5        # [px] half window of the sub-pixel search (OpenCV
                                     # shrinks it to 0.3 cell for small markers)
corner_refinement_max_iterations: 30 # [-] iterations of the sub-pixel search at most
corner_refinement_min_accuracy: 0.1  # [px] stop when a corner moves less than this
adaptive_thresh_win_size_min: 3      # [px] smallest adaptive-threshold window (made odd)
adaptive_thresh_win_size_max: 3      # [px] largest adaptive-threshold window; tuned
                                     # (OpenCV: 23): one pass
                                     # (window 3) reads the same ranges at every angle as
                                     # the three passes 3, 13, 23 did, with no false
                                     # detection (bench/aruco_range), and costs one
                                     # threshold and contour search per frame, not three;
                                     # a 3 px window marks the dark side of every edge,
                                     # so a marker's outline is found at any size
adaptive_thresh_win_size_step: 10    # [px] step between windows (min, min + step, .. max)
adaptive_thresh_constant: 7.0        # [grey levels] subtracted from the local mean
min_marker_perimeter_rate: 0.08      # [-] x the larger image side: smallest perimeter
                                     # kept; tuned (OpenCV: 0.03): candidates under 51 px of perimeter (12.8 px side,
                                     # 1.8 px per cell; 0.09 m beyond ~3.9 m) are dropped.
                                     # With 0.03, markers of 36-42 px perimeter beyond 4.5 m
                                     # were misread as other ids (581, 518, 325, 326 for 582):
                                     # too few pixels per cell to decode.
max_marker_perimeter_rate: 4.0       # [-] x the larger image side: largest perimeter kept
polygonal_approx_accuracy_rate: 0.03 # [-] x the perimeter: polygon fitting tolerance
min_corner_distance_rate: 0.05       # [-] x the perimeter: closest two corners may be
min_distance_to_border: 3            # [px] candidates closer to the image edge are dropped
min_otsu_std_dev: 5.0                # [grey levels] below: the cells are taken as uniform
perspective_remove_pixel_per_cell: 8 # [px] per cell in the rectified marker image;
                                     # tuned (OpenCV: 4): finer sampling of foreshortened
                                     # markers, 30 deg off axis read from 3.0 m instead of 2.25
perspective_remove_ignored_margin_per_cell: 0.3   # [-] of a cell ignored at its margin;
                                     # tuned (OpenCV: 0.13) for the filtered camera (sim
                                     # texture_filter anisotropic): a cell's blurred edges
                                     # left out, 582 head-on reliable to 2.75 m instead of
                                     # 2.0 (dips at 2.25 m), 0 false detections; with
                                     # nearest 0.3 reads the same table as 0.13 (README, ArUco)
max_erroneous_bits_in_border_rate: 0.35  # [-] of the border bits that may be white
error_correction_rate: 0.6           # [-] of the dictionary's correction capacity used
                                     # (DICT_ARUCO_ORIGINAL has none: ids must match exactly)
detect_inverted_marker: false        # also look for white-on-black markers
