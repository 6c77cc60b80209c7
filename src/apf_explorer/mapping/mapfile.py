"""map_server's map files: PGM + YAML as ``map_saver`` writes them, a PNG, and a loader.

Report chapter 7: "When the navigation is completed the grid map could be saved through
the map_server package." This rospy-free module reproduces, byte for byte, what
map_server's ``map_saver`` (navigation noetic-devel) writes for a nav_msgs/OccupancyGrid:

- ``NAME.pgm``: ``P5\\n# CREATOR: map_saver.cpp <resolution %.3f> m/pix\\n<W> <H>\\n255\\n``
  then W x H bytes, the top row (highest y) first; a cell 0 <= v <= free -> 254,
  v >= occ -> 0, anything else (unknown -1 too) -> 205;
- ``NAME.yaml``: ``image: NAME.pgm\\nresolution: %f\\norigin: [%f, %f, %f]\\nnegate: 0\\n
  occupied_thresh: 0.65\\nfree_thresh: 0.196\\n\\n`` - map_saver writes these two
  thresholds whatever ``--occ``/``--free`` are (they classify 0/205/254 correctly), the
  image name exactly as NAME was given, and the origin's yaw;
- ``NAME.png``: the same pixels as an 8-bit grey PNG, for a quick look (not map_server's).

:func:`load_map` reads a YAML + image back as map_server's ``map_server`` does in its
default trinary mode (p = (255 - v) / 255, or v / 255 with negate; p > occupied_thresh
-> 100, p < free_thresh -> 0, else -1), for PGM (P5/P2) and PNG images.
"""
import os
import struct
import zlib

import numpy as np

PGM_FREE, PGM_OCCUPIED, PGM_UNKNOWN = 254, 0, 205
DEFAULT_OCC, DEFAULT_FREE = 65, 25     # map_saver's --occ / --free defaults [%]


class MapFileError(ValueError):
    """A map file that cannot be read."""


def _float32(value):
    """OccupancyGrid's resolution is a float32: round as a received message has it."""
    return float(np.float32(value))


def pgm_pixels(data, width, height, occ=DEFAULT_OCC, free=DEFAULT_FREE):
    """uint8 (height x width), top row first, from OccupancyGrid data (row 0 at bottom)."""
    cells = np.asarray(data, dtype=np.int16).reshape(height, width)[::-1]
    out = np.full(cells.shape, PGM_UNKNOWN, np.uint8)
    out[(cells >= 0) & (cells <= free)] = PGM_FREE
    out[(cells >= occ) & ~((cells >= 0) & (cells <= free))] = PGM_OCCUPIED
    return out


def pgm_bytes(data, width, height, resolution, occ=DEFAULT_OCC, free=DEFAULT_FREE):
    """The whole NAME.pgm file map_saver writes."""
    header = "P5\n# CREATOR: map_saver.cpp %.3f m/pix\n%d %d\n255\n" % (
        _float32(resolution), width, height)
    return header.encode("ascii") + pgm_pixels(data, width, height, occ, free).tobytes()


def yaml_text(image, resolution, origin_x, origin_y, yaw):
    """The whole NAME.yaml file map_saver writes (``image`` as given, e.g. 'NAME.pgm')."""
    return ("image: %s\nresolution: %f\norigin: [%f, %f, %f]\nnegate: 0\n"
            "occupied_thresh: 0.65\nfree_thresh: 0.196\n\n"
            % (image, _float32(resolution), origin_x, origin_y, yaw))


def png_bytes(pixels):
    """An 8-bit greyscale PNG of ``pixels`` (uint8, rows top first)."""
    pixels = np.ascontiguousarray(pixels, dtype=np.uint8)
    height, width = pixels.shape

    def chunk(kind, payload):
        body = kind + payload
        return struct.pack(">I", len(payload)) + body + struct.pack(">I", zlib.crc32(body))

    raw = np.hstack((np.zeros((height, 1), np.uint8), pixels)).tobytes()   # filter 0
    return (b"\x89PNG\r\n\x1a\n"
            + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def save_map(name, data, width, height, resolution, origin_x, origin_y, yaw,
             occ=DEFAULT_OCC, free=DEFAULT_FREE, png=True):
    """Write NAME.pgm, NAME.yaml (and NAME.png); returns the list of paths written.

    data: OccupancyGrid cells (row 0 at the bottom, -1/0..100). ``occ`` must exceed
    ``free`` (map_saver's rule); OSError propagates if a file cannot be written.
    """
    if not occ > free:
        raise ValueError("occ (%d) must exceed free (%d)" % (occ, free))
    if len(data) != width * height:
        raise ValueError("map data has %d cells, expected %d x %d" % (len(data), width, height))
    pgm, yml = name + ".pgm", name + ".yaml"
    with open(pgm, "wb") as fh:
        fh.write(pgm_bytes(data, width, height, resolution, occ, free))
    with open(yml, "w") as fh:
        fh.write(yaml_text(pgm, resolution, origin_x, origin_y, yaw))
    paths = [pgm, yml]
    if png:
        with open(name + ".png", "wb") as fh:
            fh.write(png_bytes(pgm_pixels(data, width, height, occ, free)))
        paths.append(name + ".png")
    return paths


# --------------------------------------------------------------------------- reading


def read_pgm(path):
    """uint8 (height x width, top row first) from a P5 or P2 PGM with maxval <= 255."""
    with open(path, "rb") as fh:
        blob = fh.read()
    tokens, pos = [], 0
    while len(tokens) < 4:
        while pos < len(blob) and blob[pos:pos + 1].isspace():
            pos += 1
        if pos < len(blob) and blob[pos:pos + 1] == b"#":
            while pos < len(blob) and blob[pos:pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < len(blob) and not blob[pos:pos + 1].isspace() and blob[pos:pos + 1] != b"#":
            pos += 1
        if start == pos:
            raise MapFileError("%s: truncated PGM header" % path)
        tokens.append(blob[start:pos].decode("ascii", "replace"))
    magic = tokens[0]
    try:
        width, height, maxval = (int(t) for t in tokens[1:])
    except ValueError:
        raise MapFileError("%s: bad PGM header %r" % (path, " ".join(tokens))) from None
    if magic not in ("P5", "P2") or width <= 0 or height <= 0 or not 0 < maxval <= 255:
        raise MapFileError("%s: expected an 8-bit P5 or P2 PGM, got %r" % (path, " ".join(tokens)))
    if magic == "P5":
        pixels = np.frombuffer(blob, np.uint8, width * height, pos + 1) \
            if len(blob) >= pos + 1 + width * height else None
    else:
        values = blob[pos:].split()
        pixels = np.array([int(v) for v in values[:width * height]], np.uint8) \
            if len(values) >= width * height else None
    if pixels is None:
        raise MapFileError("%s: PGM data shorter than %d x %d" % (path, width, height))
    return pixels.reshape(height, width)


def read_png(path):
    """uint8 greyscale (height x width, top row first) of an 8-bit grey or RGB(A) PNG."""
    with open(path, "rb") as fh:
        blob = fh.read()
    if blob[:8] != b"\x89PNG\r\n\x1a\n":
        raise MapFileError("%s: not a PNG file" % path)
    pos, idat, header = 8, b"", None
    while pos + 8 <= len(blob):
        length, kind = struct.unpack(">I4s", blob[pos:pos + 8])
        payload = blob[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", payload)
        elif kind == b"IDAT":
            idat += payload
        elif kind == b"IEND":
            break
        pos += 12 + length
    if header is None:
        raise MapFileError("%s: PNG without IHDR" % path)
    width, height, depth, colour, _, _, interlace = header
    channels = {0: 1, 2: 3, 4: 2, 6: 4}.get(colour)
    if depth != 8 or channels is None or interlace:
        raise MapFileError("%s: only 8-bit, non-interlaced grey/RGB(A) PNGs are read" % path)
    raw = np.frombuffer(zlib.decompress(idat), np.uint8)
    stride = width * channels
    rows = np.zeros((height, stride), np.int32)
    prev = np.zeros(stride, np.int32)
    for r in range(height):
        line = raw[r * (stride + 1):(r + 1) * (stride + 1)]
        kind, cur = line[0], line[1:].astype(np.int32)
        if kind == 1:
            out = cur.copy()
            for i in range(channels, stride):
                out[i] = (out[i] + out[i - channels]) & 255
            cur = out
        elif kind == 2:
            cur = (cur + prev) & 255
        elif kind == 3:
            out = cur.copy()
            for i in range(stride):
                left = out[i - channels] if i >= channels else 0
                out[i] = (out[i] + (left + prev[i]) // 2) & 255
            cur = out
        elif kind == 4:
            out = cur.copy()
            for i in range(stride):
                a = out[i - channels] if i >= channels else 0
                b = prev[i]
                c = prev[i - channels] if i >= channels else 0
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                out[i] = (out[i] + pred) & 255
            cur = out
        rows[r] = cur
        prev = cur
    img = rows.reshape(height, width, channels)
    if channels in (1, 2):
        return img[:, :, 0].astype(np.uint8)
    # map_server averages the colour channels
    return (img[:, :, :3].sum(axis=2) // 3).astype(np.uint8)


class LoadedMap:
    """A map read by :func:`load_map`: ``data`` int8 (height x width, row 0 at the
    bottom, -1/0/100), ``resolution`` [m], ``origin`` (x, y, yaw), ``image`` path."""

    def __init__(self, data, resolution, origin, image):
        self.data, self.resolution, self.origin, self.image = data, resolution, origin, image

    @property
    def width(self):
        return self.data.shape[1]

    @property
    def height(self):
        return self.data.shape[0]


def load_map(yaml_path):
    """Read a map_server YAML and its image (trinary mode) -> :class:`LoadedMap`."""
    import yaml
    try:
        with open(yaml_path) as fh:
            doc = yaml.safe_load(fh)
    except yaml.YAMLError as err:
        raise MapFileError("%s: not valid YAML (%s)" % (yaml_path, str(err).splitlines()[0])) from None
    if not isinstance(doc, dict):
        raise MapFileError("%s: expected a mapping" % yaml_path)
    for key in ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"):
        if key not in doc:
            raise MapFileError("%s: the key %r is missing" % (yaml_path, key))
    image = str(doc["image"])
    if not os.path.isabs(image):
        image = os.path.join(os.path.dirname(os.path.abspath(yaml_path)), image)
    origin = doc["origin"]
    if not (isinstance(origin, list) and len(origin) == 3):
        raise MapFileError("%s: origin must be [x, y, yaw]" % yaml_path)
    pixels = read_png(image) if image.lower().endswith(".png") else read_pgm(image)
    value = pixels.astype(np.float64) / 255.0 if int(doc["negate"]) else \
        (255.0 - pixels.astype(np.float64)) / 255.0
    data = np.full(pixels.shape, -1, np.int8)
    data[value > float(doc["occupied_thresh"])] = 100
    data[value < float(doc["free_thresh"])] = 0
    return LoadedMap(data[::-1].copy(), float(doc["resolution"]),
                     tuple(float(v) for v in origin), image)
