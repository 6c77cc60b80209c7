"""Procedural textures for the simulated world: the wall texture and ArUco marker plates.

numpy and OpenCV only (no pybullet, no rospy). Every image is an H x W x 3 ``uint8`` RGB
array whose row 0 is the top of the picture; :func:`write_png` saves one.

Wall texture
    The original walls carry an uneven, low-contrast grey texture so that a marker is hard
    to read from far away. :func:`wall_texture` makes fractal noise: seeded white noise
    shaped in the Fourier domain with a 1/f^``WALL_SPECTRAL_SLOPE`` amplitude spectrum
    between ``WALL_OCTAVES`` octaves, mapped to mid-grey with a small spread. Shaping in
    the Fourier domain makes the tile periodic, so it repeats seamlessly along a wall; one
    tile covers ``WALL_TILE_SIZE`` metres. The image depends only on its arguments.

Marker plates
    :func:`marker_plate_texture` centres ``cv2.aruco.generateImageMarker`` on a white
    plate, scaled so that the printed marker (black border included) has the requested
    physical side on a plate of the given size (0.09 m on 0.2 m: 45 % of the side). The
    marker's side in pixels is a whole number of cells, so every bit has the same size.
"""
import os

import cv2
import numpy as np

WALL_TILE_SIZE = 2.0        # [m] side of the square patch of wall one texture tile covers
WALL_TEXTURE_PX = 512       # [px] side of the tile: 2.0 m / 512 px = 3.9 mm per pixel
WALL_SEED = 20170601        # fixed seed: every run renders the same walls
WALL_MEAN = 128.0           # [grey level] mid-grey
WALL_SPREAD = 14.0          # [grey level] standard deviation: low contrast
WALL_OCTAVES = (2.0, 64.0)  # [cycles per tile] band of the noise: ~1 m blotches to ~3 cm grain
WALL_SPECTRAL_SLOPE = 1.0   # amplitude ~ 1/f^slope: "pink" noise, uneven at every scale

PLATE_TEXTURE_PX = 512      # [px] target side of a marker plate image (sharp at 0.2 m)
MARKER_BORDER_BITS = 1      # black border cells around the marker's data bits (OpenCV default)


def wall_texture(size_px=WALL_TEXTURE_PX, seed=WALL_SEED):
    """Return the seamless, low-contrast grey wall tile as a size_px x size_px x 3 array."""
    rng = np.random.default_rng(seed)
    spectrum = np.fft.fft2(rng.standard_normal((size_px, size_px)))
    freq = np.fft.fftfreq(size_px) * size_px        # [cycles per tile]
    radius = np.hypot(freq[:, None], freq[None, :])
    low, high = WALL_OCTAVES
    gain = np.zeros_like(radius)
    band = (radius >= low) & (radius <= high)
    gain[band] = radius[band] ** -WALL_SPECTRAL_SLOPE
    noise = np.real(np.fft.ifft2(spectrum * gain))
    noise = (noise - noise.mean()) / noise.std()
    grey = np.clip(np.rint(WALL_MEAN + WALL_SPREAD * noise), 0, 255).astype(np.uint8)
    return np.repeat(grey[:, :, None], 3, axis=2)


def dictionary_names():
    """Names of OpenCV's predefined ArUco dictionaries, e.g. 'DICT_ARUCO_ORIGINAL'."""
    return sorted(name for name in dir(cv2.aruco)
                  if name.startswith("DICT_") and isinstance(getattr(cv2.aruco, name), int))


def aruco_dictionary(name):
    """The predefined ``cv2.aruco.Dictionary`` called ``name`` (one of dictionary_names())."""
    if name not in dictionary_names():
        raise KeyError(name)
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def dictionary_size(name):
    """Number of markers in dictionary ``name``: valid ids are 0 .. size - 1."""
    return int(aruco_dictionary(name).bytesList.shape[0])


def plate_pixels(marker_size, plate_size, max_px=PLATE_TEXTURE_PX, cells=7):
    """Pixel sizes for a plate image: (marker_px, plate_w_px, plate_h_px).

    marker_size [m] is the printed marker's side, plate_size (width, height) [m] the plate
    face; cells is the marker's side in cells (data bits + border). Constraints, in order:
    the marker gets a whole number of pixels per cell (every bit the same size); the plate
    sides are multiples of 4 pixels (OpenGL uploads RGB rows with 4-byte alignment: any
    other width shears the image in the EGL renderer); the margins are equal on both sides
    (the marker sits exactly in the middle). Among the candidates near max_px for the larger
    plate side, the one whose printed marker is closest to marker_size is chosen.
    """
    target = marker_size * max_px / max(plate_size) / cells       # [px per cell]
    best = None
    for per_cell in range(max(1, int(target) - 3), int(target) + 5):
        marker_px = cells * per_cell
        if marker_px % 2:                       # odd: cannot be centred on an even plate
            continue
        scale = marker_px / marker_size         # [px/m]
        sides = [max(marker_px + (-marker_px) % 4, 4 * int(round(length * scale / 4.0)))
                 for length in plate_size]
        error = max(abs(marker_px * length / (side * marker_size) - 1.0)
                    for side, length in zip(sides, plate_size))
        if best is None or error < best[0] - 1e-12:
            best = (error, marker_px, sides[0], sides[1])
    return best[1:]


def marker_plate_texture(dictionary, marker_id, marker_size, plate_size,
                         max_px=PLATE_TEXTURE_PX):
    """Image of a white plate with marker ``marker_id`` of ``dictionary`` in its centre.

    dictionary: a name from dictionary_names(); marker_size [m]: printed side, black border
    included; plate_size (width, height) [m]: the plate face as seen from the front. Row 0
    is the top edge of the plate, column 0 its left edge seen from the front.
    """
    aruco = aruco_dictionary(dictionary)
    cells = aruco.markerSize + 2 * MARKER_BORDER_BITS
    marker_px, width, height = plate_pixels(marker_size, plate_size, max_px, cells)
    marker = cv2.aruco.generateImageMarker(aruco, int(marker_id), marker_px,
                                           borderBits=MARKER_BORDER_BITS)
    plate = np.full((height, width), 255, np.uint8)
    top, left = (height - marker_px) // 2, (width - marker_px) // 2
    plate[top:top + marker_px, left:left + marker_px] = marker
    return np.repeat(plate[:, :, None], 3, axis=2)


def write_png(path, image):
    """Save an RGB ``uint8`` image as PNG, atomically (safe if two processes share a cache)."""
    ok, data = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError("cannot encode PNG for %s" % path)
    tmp = "%s.%d.tmp" % (path, os.getpid())
    with open(tmp, "wb") as out:
        out.write(data.tobytes())
    os.replace(tmp, path)
    return path
