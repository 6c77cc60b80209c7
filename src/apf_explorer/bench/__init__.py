"""The benchmarks' logic, one module per ``bench/<name>`` script (each script is the same
thin wrapper: :func:`apf_explorer.bench.entry.run`), plus what several share:
:mod:`.runner` (whole missions on a private master) and :mod:`.perf` (CPU accounting of
the running stack, the machine's description)."""
import os

from apf_explorer.package import package_path

PKG_DIR = package_path()
RESULTS_DIR = os.path.join(PKG_DIR, "bench", "results")   # bench/results/<name>.json
