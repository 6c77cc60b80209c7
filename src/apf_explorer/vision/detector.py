"""ArUco marker detection and pose estimation without ROS (technical report chapter 5).

The rospy-free core of the ``aruco_marker_publisher`` node, which stands in for
aruco_ros's ``marker_publisher``. Chapter 5 of the report gives no equations: it only
needs the id of the marker in view. The algorithms are OpenCV's:

* detection: ``cv2.aruco.ArucoDetector`` (Garrido-Jurado et al., 2014): adaptive
  thresholding at window sizes ``adaptive_thresh_win_size_min .. max`` in steps of
  ``adaptive_thresh_win_size_step``, contours approximated by quadrilaterals, candidates
  kept if their perimeter is at least ``min_marker_perimeter_rate`` times the larger
  image side, perspective removal, Otsu binarisation of the cells, border check and
  dictionary lookup; then (``corner_refinement``) sub-pixel corner refinement;
* pose: ``cv2.solvePnP`` with ``SOLVEPNP_IPPE_SQUARE`` (Collins and Bartoli, 2014) on the
  four corners of a square of side ``marker_size``. The marker frame is OpenCV's: origin
  at the marker centre, x to the marker's right, y up, z out of the printed face towards
  the viewer. Poses are in the camera's optical frame (x right, y down, z forward).

Also here: :func:`decode_image` / :func:`encode_image` (sensor_msgs/Image fields <->
numpy, as cv_bridge would, which Debian does not ship), the drawing of the ``result``
image and the ``debug`` threshold image, and the quaternion maths to express a pose in
another frame. Every function takes and returns plain numbers and numpy arrays.
"""
import math
from dataclasses import dataclass
from typing import Optional

import cv2
import numpy as np

from apf_explorer.paramschema import Param
from apf_explorer.geometry import compose, quaternion_from_matrix, quaternion_multiply, rotate  # noqa: F401 (re-exported)

DEFAULT_DICTIONARY = "DICT_ARUCO_ORIGINAL"

CORNER_REFINEMENTS = {
    "NONE": cv2.aruco.CORNER_REFINE_NONE,
    "SUBPIX": cv2.aruco.CORNER_REFINE_SUBPIX,
    "CONTOUR": cv2.aruco.CORNER_REFINE_CONTOUR,
    "APRILTAG": cv2.aruco.CORNER_REFINE_APRILTAG,
}

# Detector parameters (the ROS ~params of the node and the keywords of MarkerDetector),
# declared once: apf_explorer.paramschema.Param (name, default, kind, unit, doc, bounds);
# the OpenCV DetectorParameters attribute is the name in camelCase (OPENCV_NAMES for the
# exception). The defaults are OpenCV 4.10's except four tuned with bench/aruco_range on
# the simulator's 640 x 480 camera (config/aruco.yaml gives the reasons):
# corner_refinement SUBPIX (OpenCV: NONE), min_marker_perimeter_rate 0.08 (0.03),
# perspective_remove_pixel_per_cell 8 (4) and adaptive_thresh_win_size_max 3 (23: one
# threshold pass instead of three).
DETECTOR_PARAMS = (
    Param("corner_refinement", "SUBPIX", str, "", "corner refinement method",
          choices=tuple(CORNER_REFINEMENTS)),
    Param("corner_refinement_win_size", 5, int, "px", "half window of the sub-pixel search",
          minimum=1, maximum=50),
    Param("corner_refinement_max_iterations", 30, int, "-", "iterations of the sub-pixel "
          "search at most", minimum=1, maximum=1000),
    Param("corner_refinement_min_accuracy", 0.1, float, "px", "stop when a corner moves "
          "less than this", minimum=1e-6, maximum=10.0),
    Param("adaptive_thresh_win_size_min", 3, int, "px", "smallest adaptive-threshold window "
          "(made odd)", minimum=3, maximum=255),
    Param("adaptive_thresh_win_size_max", 3, int, "px", "largest adaptive-threshold window",
          minimum=3, maximum=255),
    Param("adaptive_thresh_win_size_step", 10, int, "px", "step between windows (min, "
          "min + step, .. max)", minimum=1, maximum=255),
    Param("adaptive_thresh_constant", 7.0, float, "grey levels", "subtracted from the local "
          "mean", minimum=-255.0, maximum=255.0),
    Param("min_marker_perimeter_rate", 0.08, float, "-", "x the larger image side: smallest "
          "perimeter kept", minimum=1e-3, maximum=4.0),
    Param("max_marker_perimeter_rate", 4.0, float, "-", "x the larger image side: largest "
          "perimeter kept", minimum=1e-3, maximum=8.0),
    Param("polygonal_approx_accuracy_rate", 0.03, float, "-", "x the perimeter: polygon "
          "fitting tolerance", minimum=1e-3, maximum=0.5),
    Param("min_corner_distance_rate", 0.05, float, "-", "x the perimeter: closest two "
          "corners may be", minimum=0.0, maximum=1.0),
    Param("min_distance_to_border", 3, int, "px", "candidates closer to the image edge are "
          "dropped", minimum=0, maximum=1000),
    Param("min_otsu_std_dev", 5.0, float, "grey levels", "below: the cells are taken as "
          "uniform", minimum=0.0, maximum=255.0),
    Param("perspective_remove_pixel_per_cell", 8, int, "px", "per cell in the rectified "
          "marker image", minimum=1, maximum=100),
    Param("perspective_remove_ignored_margin_per_cell", 0.3, float, "-", "of a cell ignored "
          "at its margin", minimum=0.0, maximum=0.49),
    Param("max_erroneous_bits_in_border_rate", 0.35, float, "-", "of the border bits that "
          "may be white", minimum=0.0, maximum=1.0),
    Param("error_correction_rate", 0.6, float, "-", "of the dictionary's correction "
          "capacity used", minimum=0.0, maximum=1.0),
    Param("detect_inverted_marker", False, bool, "", "also look for white-on-black markers"),
)
#: DETECTOR_PARAMS name -> OpenCV DetectorParameters attribute, where not the camelCase
OPENCV_NAMES = {"corner_refinement": "cornerRefinementMethod"}
DETECTOR_DEFAULTS = {p.name: p.default for p in DETECTOR_PARAMS}


def opencv_name(name):
    """The cv2.aruco.DetectorParameters attribute of detector setting ``name``."""
    if name in OPENCV_NAMES:
        return OPENCV_NAMES[name]
    head, *rest = name.split("_")
    return head + "".join(word.capitalize() for word in rest)


class DetectorConfigError(ValueError):
    """A detector setting that cannot be used; the message names it and what is accepted."""


def dictionary_names():
    """Names of OpenCV's predefined ArUco dictionaries, e.g. 'DICT_ARUCO_ORIGINAL'."""
    return sorted(name for name in dir(cv2.aruco)
                  if name.startswith("DICT_") and isinstance(getattr(cv2.aruco, name), int))


def get_dictionary(name):
    """The predefined ``cv2.aruco.Dictionary`` called ``name``."""
    if name not in dictionary_names():
        raise DetectorConfigError("dictionary=%r: expected an OpenCV predefined dictionary, "
                                  "one of %s" % (name, ", ".join(dictionary_names())))
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def detector_parameters(**settings):
    """``cv2.aruco.DetectorParameters`` from DETECTOR_PARAMS names (missing: the defaults).

    Raises DetectorConfigError for an unknown name, a corner refinement that is not one of
    CORNER_REFINEMENTS or inconsistent window sizes / perimeter rates. (Types and ranges of
    single values are checked by whoever reads them, e.g. the node's ~params.)
    """
    unknown = set(settings) - set(DETECTOR_DEFAULTS)
    if unknown:
        raise DetectorConfigError("unknown detector setting(s) %s; known: %s"
                                  % (", ".join(sorted(unknown)), ", ".join(DETECTOR_DEFAULTS)))
    values = dict(DETECTOR_DEFAULTS, **settings)
    if values["corner_refinement"] not in CORNER_REFINEMENTS:
        raise DetectorConfigError("corner_refinement=%r: expected one of %s"
                                  % (values["corner_refinement"], ", ".join(CORNER_REFINEMENTS)))
    if values["adaptive_thresh_win_size_min"] > values["adaptive_thresh_win_size_max"]:
        raise DetectorConfigError(
            "adaptive_thresh_win_size_min=%d > adaptive_thresh_win_size_max=%d: expected min <= max"
            % (values["adaptive_thresh_win_size_min"], values["adaptive_thresh_win_size_max"]))
    if values["min_marker_perimeter_rate"] >= values["max_marker_perimeter_rate"]:
        raise DetectorConfigError(
            "min_marker_perimeter_rate=%g >= max_marker_perimeter_rate=%g: expected min < max"
            % (values["min_marker_perimeter_rate"], values["max_marker_perimeter_rate"]))
    params = cv2.aruco.DetectorParameters()
    for param in DETECTOR_PARAMS:
        value = param.kind(values[param.name])
        if param.name == "corner_refinement":
            value = int(CORNER_REFINEMENTS[value])
        setattr(params, opencv_name(param.name), value)
    return params


def set_opencv_threads(threads):
    """Threads of OpenCV's parallel loops in this process (cv2.setNumThreads), for the
    detector and the colour conversion; 0 = OpenCV's default (one per core)."""
    threads = int(threads)
    if threads < 0:
        raise DetectorConfigError("opencv_threads=%d: expected >= 0 (0 = OpenCV's default)"
                                  % threads)
    cv2.setNumThreads(threads if threads > 0 else -1)
    return cv2.getNumThreads()


# -- camera intrinsics ------------------------------------------------------------------

@dataclass
class Intrinsics:
    """Pinhole intrinsics for solvePnP: 3x3 camera matrix, distortion vector, image size."""
    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray
    width: int
    height: int

    @classmethod
    def from_camera_info(cls, K, D, P, width, height, rectified=True):
        """From sensor_msgs/CameraInfo fields. ``rectified`` (aruco_ros's image_is_rectified):
        the image is already undistorted, so use the projection matrix P with no distortion;
        otherwise K and D. Raises ValueError if the matrix is unusable (all zeros, as an
        uncalibrated camera sends, or not finite)."""
        if rectified:
            p = np.asarray(P, dtype=float)
            if p.size != 12:
                raise ValueError("camera_info P has %d values, expected 12" % p.size)
            matrix = p.reshape(3, 4)[:, :3].copy()
            dist = np.zeros(5)
        else:
            k = np.asarray(K, dtype=float)
            if k.size != 9:
                raise ValueError("camera_info K has %d values, expected 9" % k.size)
            matrix = k.reshape(3, 3).copy()
            dist = np.asarray(D, dtype=float).ravel().copy() if len(D) else np.zeros(5)
        if not (np.all(np.isfinite(matrix)) and np.all(np.isfinite(dist))):
            raise ValueError("camera_info has non-finite intrinsics")
        if matrix[0, 0] <= 0 or matrix[1, 1] <= 0 or matrix[2, 2] == 0:
            raise ValueError("camera_info has no focal length (fx=%g, fy=%g): camera not "
                             "calibrated" % (matrix[0, 0], matrix[1, 1]))
        if dist.size not in (4, 5, 8, 12, 14):
            raise ValueError("camera_info D has %d values, expected 4, 5, 8, 12 or 14"
                             % dist.size)
        return cls(matrix, dist, int(width), int(height))


# -- detection ---------------------------------------------------------------------------

@dataclass
class Detection:
    """One marker found in an image.

    corners: 4 x 2 float [px], the printed marker's outer corners in the order top-left,
    top-right, bottom-right, bottom-left of the marker. rvec, tvec: the marker's pose in
    the camera frame (Rodrigues vector [rad], translation [m]) when intrinsics were given.
    """
    id: int
    corners: np.ndarray
    rvec: Optional[np.ndarray] = None
    tvec: Optional[np.ndarray] = None

    @property
    def position(self):
        """Marker centre in the camera frame [m], (x, y, z), or None without a pose."""
        return None if self.tvec is None else tuple(float(v) for v in self.tvec.ravel())

    @property
    def quaternion(self):
        """Marker orientation in the camera frame, (x, y, z, w), or None without a pose."""
        if self.rvec is None:
            return None
        rot, _ = cv2.Rodrigues(np.asarray(self.rvec, dtype=float).reshape(3, 1))
        return quaternion_from_matrix(rot)


class MarkerDetector:
    """ArUco detection in grey images plus the pose of each marker.

    dictionary: an OpenCV predefined dictionary name; marker_size [m]: the printed side,
    black border included; settings: DETECTOR_PARAMS names (see config/aruco.yaml).
    """

    def __init__(self, dictionary=DEFAULT_DICTIONARY, marker_size=0.09, **settings):
        if not (isinstance(marker_size, (int, float)) and math.isfinite(marker_size)
                and marker_size > 0):
            raise DetectorConfigError("marker_size=%r: expected a length > 0 [m]" % (marker_size,))
        self.dictionary_name = dictionary
        self.dictionary = get_dictionary(dictionary)
        self.marker_size = float(marker_size)
        self.settings = dict(DETECTOR_DEFAULTS, **settings)
        self.parameters = detector_parameters(**settings)
        self._detector = cv2.aruco.ArucoDetector(self.dictionary, self.parameters)
        half = self.marker_size / 2.0
        # corners in the marker frame, in the order detectMarkers returns them
        self.object_points = np.array([[-half, half, 0.0], [half, half, 0.0],
                                       [half, -half, 0.0], [-half, -half, 0.0]])

    def detect(self, gray, intrinsics=None):
        """Markers in ``gray`` (H x W uint8), sorted by id; with ``intrinsics`` (an
        :class:`Intrinsics`) each also gets its pose. A marker whose pose solvePnP cannot
        find keeps rvec = tvec = None."""
        gray = np.ascontiguousarray(gray)
        if gray.ndim != 2 or gray.dtype != np.uint8:
            raise ValueError("detect: expected an H x W uint8 grey image, got %s %s"
                             % (gray.dtype, gray.shape))
        corners, ids, _ = self._detector.detectMarkers(gray)
        if ids is None:
            return []
        found = [Detection(int(i), np.asarray(c, dtype=np.float64).reshape(4, 2))
                 for i, c in zip(ids.ravel(), corners)]
        found.sort(key=lambda d: d.id)
        if intrinsics is not None:
            for det in found:
                det.rvec, det.tvec = self.pose(det.corners, intrinsics)
        return found

    def pose(self, corners, intrinsics):
        """(rvec, tvec) of a marker with image ``corners`` (4 x 2), or (None, None)."""
        ok, rvec, tvec = cv2.solvePnP(self.object_points, np.asarray(corners, np.float64),
                                      intrinsics.camera_matrix, intrinsics.dist_coeffs,
                                      flags=cv2.SOLVEPNP_IPPE_SQUARE)
        if not ok or not (np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec))):
            return None, None
        return rvec.ravel(), tvec.ravel()

    def threshold_image(self, gray):
        """The detector's first thresholded image (mono8, 255 = dark), as aruco_ros's
        ``debug`` topic: mean adaptive threshold with the smallest window size
        (adaptive_thresh_win_size_min, made odd) and adaptive_thresh_constant."""
        win = int(self.settings["adaptive_thresh_win_size_min"])
        win += 1 - win % 2
        return cv2.adaptiveThreshold(np.ascontiguousarray(gray), 255,
                                     cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY_INV, win,
                                     float(self.settings["adaptive_thresh_constant"]))

    def draw(self, rgb, detections, intrinsics=None):
        """A copy of ``rgb`` (H x W x 3) with outlines and ids drawn, and the axes of every
        marker with a pose (x red, y green, z blue, half a marker side long)."""
        bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
        if detections:
            corners = [d.corners.reshape(1, 4, 2).astype(np.float32) for d in detections]
            ids = np.array([[d.id] for d in detections], dtype=np.int32)
            cv2.aruco.drawDetectedMarkers(bgr, corners, ids, (0, 255, 0))
            if intrinsics is not None:
                for d in detections:
                    if d.rvec is not None:
                        cv2.drawFrameAxes(bgr, intrinsics.camera_matrix, intrinsics.dist_coeffs,
                                          d.rvec, d.tvec, self.marker_size / 2.0, 2)
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


# -- sensor_msgs/Image <-> numpy ---------------------------------------------------------

class ImageError(ValueError):
    """An image that cannot be used (unknown encoding or sizes that do not add up)."""


class UnsupportedEncoding(ImageError):
    """The image encoding is not one :func:`decode_image` converts."""


# encoding -> (channels, bytes per channel, colour order)
ENCODINGS = {
    "rgb8": (3, 1, "rgb"), "bgr8": (3, 1, "bgr"), "rgba8": (4, 1, "rgba"),
    "bgra8": (4, 1, "bgra"), "mono8": (1, 1, "mono"), "8UC1": (1, 1, "mono"),
    "8UC3": (3, 1, "bgr"), "8UC4": (4, 1, "bgra"), "mono16": (1, 2, "mono"),
    "16UC1": (1, 2, "mono"),
}


def decode_image(encoding, width, height, step, data, is_bigendian=0):
    """Grey (and colour) arrays from sensor_msgs/Image fields.

    Returns (gray H x W uint8, rgb H x W x 3 uint8 or None for single-channel images).
    8UC3 / 8UC4 are taken as BGR(A) and 16-bit grey is scaled to 8 bits (the top byte),
    as cv_bridge does. Raises UnsupportedEncoding or ImageError.
    """
    if encoding not in ENCODINGS:
        raise UnsupportedEncoding("unsupported encoding %r (accepted: %s)"
                                  % (encoding, ", ".join(ENCODINGS)))
    channels, depth, order = ENCODINGS[encoding]
    width, height, step = int(width), int(height), int(step)
    row = width * channels * depth
    if width <= 0 or height <= 0:
        raise ImageError("empty image (%d x %d)" % (width, height))
    if step < row:
        raise ImageError("step %d < width %d x %d bytes per pixel" % (step, width,
                                                                      channels * depth))
    if len(data) < step * height:
        raise ImageError("%d data bytes, expected step %d x height %d = %d"
                         % (len(data), step, height, step * height))
    buf = np.frombuffer(data, dtype=np.uint8, count=step * height).reshape(height, step)
    buf = buf[:, :row]
    if depth == 2:
        words = buf.reshape(height, width * channels, 2)
        high = words[:, :, 0 if is_bigendian else 1]
        pixels = np.ascontiguousarray(high).reshape(height, width, channels)
    else:
        pixels = buf.reshape(height, width, channels)
    if order == "mono":
        return np.ascontiguousarray(pixels[:, :, 0]), None
    code = {"rgb": None, "bgr": cv2.COLOR_BGR2RGB, "rgba": cv2.COLOR_RGBA2RGB,
            "bgra": cv2.COLOR_BGRA2RGB}[order]
    pixels = np.ascontiguousarray(pixels)
    rgb = pixels if code is None else cv2.cvtColor(pixels, code)
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), rgb


def encode_image(array):
    """sensor_msgs/Image fields (dict: encoding, width, height, step, data) of an H x W
    (mono8) or H x W x 3 (rgb8) uint8 array."""
    array = np.ascontiguousarray(array, dtype=np.uint8)
    if array.ndim == 2:
        encoding, channels = "mono8", 1
    elif array.ndim == 3 and array.shape[2] == 3:
        encoding, channels = "rgb8", 3
    else:
        raise ValueError("encode_image: expected H x W or H x W x 3, got %s" % (array.shape,))
    height, width = array.shape[:2]
    return dict(encoding=encoding, width=width, height=height, step=width * channels,
                is_bigendian=0, data=array.tobytes())
