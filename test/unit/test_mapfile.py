"""map_server file format (apf_explorer.mapping.mapfile) and map_saver's command line
(apf_explorer.mapping.saver, nodes/map_saver).

The expected bytes are written out by hand from map_saver.cpp (navigation noetic-devel):
``fprintf(out, "P5\\n# CREATOR: map_saver.cpp %.3f m/pix\\n%d %d\\n255\\n", ...)``, rows
from the top (``i = x + (height - y - 1) * width``), ``0 <= v <= free -> 254``,
``v >= occ -> 0``, else 205; the YAML's fprintf with ``%f`` and the fixed thresholds.
"""
import os
import subprocess
import sys

import numpy as np
import pytest

from apf_explorer.mapping import mapfile, saver

NODE = os.path.join(os.path.dirname(__file__), "..", "..", "nodes", "map_saver")

# a 4 x 3 grid, OccupancyGrid order (row 0 = bottom row)
DATA = [-1, 0, 100, 25,      # bottom row (y = 0)
        26, 64, 65, 99,      # middle row
        0, 0, -1, 100]       # top row
WIDTH, HEIGHT = 4, 3


def test_pgm_bytes_are_map_savers():
    expected = (b"P5\n# CREATOR: map_saver.cpp 0.050 m/pix\n4 3\n255\n"
                + bytes([254, 254, 205, 0])         # top row first
                + bytes([205, 205, 0, 0])           # 26, 64 unknown; 65, 99 occupied
                + bytes([205, 254, 0, 254]))        # -1 unknown, 0 free, 100 occ, 25 free
    assert mapfile.pgm_bytes(DATA, WIDTH, HEIGHT, 0.05) == expected


def test_pgm_thresholds_follow_occ_and_free():
    pixels = mapfile.pgm_pixels(DATA, WIDTH, HEIGHT, occ=50, free=10)
    assert pixels[2].tolist() == [205, 254, 0, 205]  # 25 is above free=10 now
    assert pixels[1].tolist() == [205, 0, 0, 0]      # 64, 65, 99 >= 50


def test_yaml_text_is_map_savers():
    text = mapfile.yaml_text("maps/run.pgm", 0.05, -12.0, -12.5, 0.0)
    assert text == ("image: maps/run.pgm\nresolution: 0.050000\norigin: [-12.000000, "
                    "-12.500000, 0.000000]\nnegate: 0\noccupied_thresh: 0.65\n"
                    "free_thresh: 0.196\n\n")
    # a received OccupancyGrid carries the resolution as float32: printed as map_saver does
    assert "resolution: 0.025000\n" in mapfile.yaml_text("a.pgm", np.float32(0.025), 0, 0, 0)
    assert "origin: [1.500000, 2.000000, 1.570796]" in mapfile.yaml_text(
        "a.pgm", 0.1, 1.5, 2.0, 1.5707963)


def test_save_and_load_give_back_the_grid(tmp_path):
    rng = np.random.default_rng(3)
    data = rng.choice([-1, 0, 100], size=(37, 53)).astype(np.int8)
    name = str(tmp_path / "map")
    paths = mapfile.save_map(name, data.ravel().tolist(), 53, 37, 0.05, -1.25, 3.0, 0.0)
    assert paths == [name + ".pgm", name + ".yaml", name + ".png"]
    loaded = mapfile.load_map(name + ".yaml")
    assert loaded.resolution == pytest.approx(0.05)
    assert loaded.origin == pytest.approx((-1.25, 3.0, 0.0))
    assert (loaded.data == data).all()
    # the PNG has the PGM's pixels
    png = mapfile.read_png(name + ".png")
    assert (png == mapfile.read_pgm(name + ".pgm")).all()
    assert (png == mapfile.pgm_pixels(data.ravel(), 53, 37)).all()
    # and decodes with an independent reader too
    cv2 = pytest.importorskip("cv2")
    assert (cv2.imread(name + ".png", cv2.IMREAD_UNCHANGED) == png).all()


def test_load_map_reads_relative_images_next_to_the_yaml(tmp_path):
    data = [0, 100, -1, 0]
    mapfile.save_map(str(tmp_path / "m"), data, 2, 2, 0.1, 0.0, 0.0, 0.0, png=False)
    with open(tmp_path / "m.yaml") as fh:
        text = fh.read().replace(str(tmp_path / "m.pgm"), "m.pgm")
    with open(tmp_path / "m.yaml", "w") as fh:
        fh.write(text)
    assert mapfile.load_map(str(tmp_path / "m.yaml")).data.ravel().tolist() == data


def test_read_pgm_rejects_garbage(tmp_path):
    bad = tmp_path / "bad.pgm"
    bad.write_bytes(b"P6\n2 2\n255\n" + bytes(12))
    with pytest.raises(mapfile.MapFileError):
        mapfile.read_pgm(str(bad))
    short = tmp_path / "short.pgm"
    short.write_bytes(b"P5\n# c\n4 4\n255\n" + bytes(3))
    with pytest.raises(mapfile.MapFileError):
        mapfile.read_pgm(str(short))


def test_save_map_refuses_occ_not_above_free(tmp_path):
    with pytest.raises(ValueError):
        mapfile.save_map(str(tmp_path / "x"), DATA, WIDTH, HEIGHT, 0.05, 0, 0, 0, occ=25, free=25)


# -- the command line -------------------------------------------------------------------


def test_parse_args_defaults_and_options():
    assert saver.parse_args([]) == {"name": "map", "occ": 65, "free": 25, "timeout": 30.0}
    assert saver.parse_args(["-f", "/tmp/x", "--occ", "70", "--free", "10", "--timeout", "5"]) \
        == {"name": "/tmp/x", "occ": 70, "free": 10, "timeout": 5.0}
    assert saver.parse_args(["-h"]) is None


@pytest.mark.parametrize("argv", [["-f"], ["--occ"], ["--occ", "abc"], ["--occ", "0"],
                                  ["--occ", "101"], ["--free", "-1"], ["--free", "101"],
                                  ["--occ", "30", "--free", "30"], ["--occ", "20"],
                                  ["--bogus"], ["map.pgm"], ["--timeout", "0"],
                                  ["--timeout", "x"]])
def test_parse_args_refuses_what_map_saver_refuses(argv):
    with pytest.raises(saver.UsageError):
        saver.parse_args(argv)


def run_node(*args):
    return subprocess.run([sys.executable, NODE] + list(args), capture_output=True, text=True,
                          timeout=60)


@pytest.mark.parametrize("argv", [["--bogus"], ["--occ", "20", "--free", "30"], ["-f"]])
def test_map_saver_bad_arguments_print_usage_and_exit_1(argv):
    proc = run_node(*argv)
    assert proc.returncode == 1
    assert proc.stdout.startswith("Usage: \n  map_saver -h\n")
    assert proc.stderr.startswith("map_saver: ") and len(proc.stderr.splitlines()) == 1


def test_map_saver_help_exits_0():
    proc = run_node("-h")
    assert proc.returncode == 0 and "--occ <threshold_occupied>" in proc.stdout
