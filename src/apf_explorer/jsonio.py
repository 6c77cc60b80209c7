"""JSON files written whole or not at all, and read without a traceback.

Results, benchmark tables and run folders are read by other processes (the supervisor,
the demo, the benchmarks) while they may still be written: `write_json` writes a
temporary file beside the target and renames it over (atomic on one file system).
"""
import json
import os


def write_json(path, doc):
    """Write ``doc`` as indented JSON to ``path`` (folders made), atomically."""
    path = os.path.expanduser(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = "%s.%d.tmp" % (path, os.getpid())
    with open(tmp, "w") as fh:
        json.dump(doc, fh, indent=2)
        fh.write("\n")
    os.replace(tmp, path)
    return path


def read_json(path):
    """The JSON document at ``path``, or None when it is missing or not valid JSON."""
    try:
        with open(path) as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None
