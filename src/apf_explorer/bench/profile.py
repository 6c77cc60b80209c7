"""Profiles of a running stack's nodes with py-spy (``bench/rtf --profile``, issue 13).

py-spy samples a running CPython process from outside (it reads the process's memory;
nothing in the node changes), here ``--nonblocking`` so the node is never paused, with
``--threads`` so every stack starts at its thread. This module

- starts one ``py-spy record --format raw`` per Python node process of the stack and
  stops them all with SIGINT at the end of the window (:class:`Profiler`); a process
  that is not CPython (robot_state_publisher) is skipped with a note;
- reads the collapsed stacks py-spy writes (one line per distinct stack: frames from
  the thread down to the leaf, ``;``-separated, then the sample count:
  :func:`read_collapsed`);
- ranks the functions by their own samples, the leaf frames (:func:`top_functions`),
  and by the samples of every stack they are in (``inclusive``);
- draws each profile as a flame graph in SVG (:func:`flamegraph_svg`): one box per
  frame, as wide as its samples, its callees stacked above it, each box's title
  (hover) its function, samples and share.

The samples count the moments a thread was running (py-spy leaves out idle threads),
so a node's shares say where its CPU goes. Sampling costs the profiled nodes a little
and costs py-spy CPU of its own, counted as other processes: the cost table of a
profiled run is for reading beside the profiles, not for comparing with unprofiled
runs.
"""
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import zlib
from collections import Counter
from html import escape

from apf_explorer.errors import UserError

# "func (file:line)" -> "func (file)": one row per function, whatever its line
_LINE = re.compile(r"^(.*) \((.*?)(?::\d+)?\)$")


class ProfileError(UserError):
    """py-spy is missing or its output cannot be read."""


def py_spy_path():
    """The py-spy executable: beside this interpreter (the package's venv) or on PATH."""
    here = os.path.join(os.path.dirname(sys.executable), "py-spy")
    if os.access(here, os.X_OK):
        return here
    found = shutil.which("py-spy")
    if found is None:
        raise ProfileError("py-spy not found beside %s or on PATH (make setup installs it "
                           "into the venv)" % sys.executable)
    return found


def is_python(pid, root="/proc"):
    """True if the process runs a CPython interpreter (its executable is python*)."""
    try:
        exe = os.readlink(os.path.join(root, str(pid), "exe"))
    except OSError:
        return False
    return os.path.basename(exe).startswith("python")


def safe_name(label):
    """A file name for a cost table row's label ('sim: render child' -> 'sim_render_child')."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", label).strip("_") or "process"


def _reset_sigint():
    # a benchmark started from a background job inherits SIGINT ignored; py-spy must
    # take the SIGINT that ends its recording
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class Profiler:
    """One py-spy recorder per Python process of ``nodes`` (perf.NodeProc), writing
    ``<out_dir>/<label>.txt``; :meth:`stop` ends them and returns the files written."""

    def __init__(self, nodes, out_dir, rate=100, py_spy=None, check_period=0.5):
        self.nodes, self.out_dir, self.rate = list(nodes), out_dir, rate
        self.py_spy = py_spy or py_spy_path()
        self.check_period = check_period
        self.notes = []
        self._running = []       # per node: {label, pid, path, parts: [(part, Popen, log)]}
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._watcher = None

    def _record(self, rec):
        """Start one py-spy recorder for ``rec``'s process, into a part file of its own."""
        k = len(rec["parts"])
        part = rec["path"] if k == 0 else "%s.part%d" % (rec["path"], k)
        log = rec["path"][:-4] + (".py-spy.log" if k == 0 else ".py-spy.%d.log" % k)
        with open(log, "w") as fh:
            proc = subprocess.Popen(
                [self.py_spy, "record", "--pid", str(rec["pid"]), "--rate", str(self.rate),
                 "--format", "raw", "--threads", "--nonblocking", "-o", part],
                stdin=subprocess.DEVNULL, stdout=fh, stderr=subprocess.STDOUT,
                preexec_fn=_reset_sigint)
        rec["parts"].append((part, proc, log))

    def start(self):
        os.makedirs(self.out_dir, exist_ok=True)
        for n in self.nodes:
            if not is_python(n.pid):
                self.notes.append("%s: not a CPython process, not profiled" % n.label)
                continue
            rec = {"label": n.label, "pid": n.pid,
                   "path": os.path.join(self.out_dir, safe_name(n.label) + ".txt"),
                   "parts": [], "crashes": []}
            self._record(rec)
            self._running.append(rec)
        self._watcher = threading.Thread(target=self._watch, name="profile-watcher",
                                         daemon=True)
        self._watcher.start()
        return self

    def _watch(self):
        """A recorder that ends before stop() (py-spy 0.3.14 sometimes panics reading a
        code object that changes under it) is started again on the same process, so the
        node still has a profile of the rest of the window."""
        while not self._stopping.wait(self.check_period):
            with self._lock:
                for rec in self._running:
                    part, proc, log = rec["parts"][-1]
                    if proc.poll() is None or not os.path.exists("/proc/%d" % rec["pid"]):
                        continue
                    rec["crashes"].append(_last_line(log) or "exit %s" % proc.returncode)
                    self._record(rec)

    def stop(self, timeout=30.0):
        """SIGINT to every recorder (py-spy writes its file on it); {label: path} of the
        profiles written (a restarted recorder's parts joined into one), a note for each
        recorder that wrote none and for each restart."""
        self._stopping.set()
        if self._watcher is not None:
            self._watcher.join()
        with self._lock:
            running, self._running = self._running, []
        for rec in running:
            proc = rec["parts"][-1][1]
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        written = {}
        for rec in running:
            label, path = rec["label"], rec["path"]
            for _, proc, _ in rec["parts"]:
                try:
                    proc.wait(timeout)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            parts = [p for p, _, _ in rec["parts"] if os.path.exists(p) and os.path.getsize(p) > 0]
            if rec["crashes"]:
                self.notes.append("%s: py-spy ended %d time(s) during the window and was "
                                  "started again (%s)" % (label, len(rec["crashes"]),
                                                          rec["crashes"][-1]))
            if parts:
                if parts != [path]:
                    _join(parts, path)
                written[label] = path
                continue
            log = rec["parts"][-1][2]
            with open(log) as fh:
                text = fh.read()
            if re.search(r"Samples: 0\b", text):
                self.notes.append("%s: no samples (idle through the window)" % label)
                continue
            proc = rec["parts"][-1][1]
            self.notes.append("%s: py-spy wrote no profile (%s)"
                              % (label, _last_line(log) or "exit %s" % proc.returncode))
        return written


def _last_line(log):
    """The last meaningful line of a py-spy log (its error), or None."""
    try:
        with open(log) as fh:
            lines = [ln.strip() for ln in fh if ln.strip()]
    except OSError:
        return None
    panics = [ln for ln in lines if "panicked at" in ln]
    if panics:
        return panics[0]
    lines = [ln for ln in lines if "flamegraph.pl" not in ln]
    return lines[-1] if lines else None


def _join(parts, path):
    """Collapsed-stack files concatenated into ``path`` (each line is 'stack count')."""
    chunks = []
    for part in parts:
        with open(part) as fh:
            text = fh.read()
        chunks.append(text if text.endswith("\n") or not text else text + "\n")
    with open(path + ".joined", "w") as fh:
        fh.write("".join(chunks))
    os.replace(path + ".joined", path)
    for part in parts:
        if part != path and os.path.exists(part):
            os.remove(part)


def read_collapsed(path):
    """Counter {(frame, ...): samples} of a py-spy raw (collapsed stack) file; frames
    from the outermost (the thread with --threads) to the leaf."""
    stacks = Counter()
    with open(path) as fh:
        for n, line in enumerate(fh, 1):
            line = line.rstrip("\n")
            if not line.strip():
                continue
            stack, _, count = line.rpartition(" ")
            if not stack or not count.isdigit():
                raise ProfileError("%s line %d: expected 'frame;frame;... count', got %r"
                                   % (path, n, line[:80]))
            stacks[tuple(stack.split(";"))] += int(count)
    return stacks


def function_of(frame):
    """'wait (threading.py:320)' -> 'wait (threading.py)'; a thread frame unchanged."""
    m = _LINE.match(frame)
    return "%s (%s)" % (m.group(1), m.group(2)) if m else frame


def top_functions(stacks, n=8):
    """The ``n`` functions with the most own samples: [(function, own, inclusive,
    own share, inclusive share)], shares of all samples. A function's inclusive samples
    count each stack once, however often it recurs in it."""
    total = sum(stacks.values())
    own, incl = Counter(), Counter()
    for stack, count in stacks.items():
        funcs = [function_of(f) for f in stack]
        own[funcs[-1]] += count
        for f in set(funcs):
            incl[f] += count
    rows = []
    for f, c in own.most_common(n):
        rows.append((f, c, incl[f], c / total if total else 0.0,
                     incl[f] / total if total else 0.0))
    return rows


def format_top(label, stacks, n=8):
    """Lines for the terminal: the node, its sample count, then its top functions."""
    total = sum(stacks.values())
    lines = ["%s: %d samples" % (label, total)]
    for f, _, _, share, ishare in top_functions(stacks, n):
        lines.append("  %5.1f %% own %5.1f %% incl  %s" % (100 * share, 100 * ishare, f))
    return lines


def _tree(stacks):
    """Nested {frame: [samples, children]} of the stacks, frames without line numbers."""
    root = [0, {}]
    for stack, count in stacks.items():
        node = root
        node[0] += count
        for frame in stack:
            node = node[1].setdefault(function_of(frame), [0, {}])
            node[0] += count
    return root


def flamegraph_svg(stacks, title, width=1200, row=16, min_width=0.5):
    """An SVG flame graph of ``stacks``: the root at the bottom, each frame's callees
    above it, widths proportional to samples; boxes narrower than ``min_width`` pixels
    are left out. Each box's <title> gives function, samples and share."""
    root = _tree(stacks)
    total = root[0] or 1

    def depth(node):
        return 1 + max((depth(c) for c in node[1].values()), default=0)

    rows = depth(root)
    height = (rows + 2) * row
    boxes = []

    def draw(node, x, level):
        for name, child in sorted(node[1].items()):
            w = width * child[0] / total
            if w >= min_width:
                y = height - (level + 1) * row
                hue = 20 + zlib.crc32(name.encode()) % 40
                boxes.append(
                    '<g><title>%s: %d samples (%.1f %%)</title>'
                    '<rect x="%.2f" y="%d" width="%.2f" height="%d" fill="hsl(%d,80%%,60%%)" '
                    'stroke="white" stroke-width="0.5"/>%s</g>'
                    % (escape(name), child[0], 100.0 * child[0] / total, x, y, w, row - 1,
                       hue, _label(name, x, y, w, row)))
                draw(child, x, level + 1)
            x += w

    draw(root, 0.0, 0)
    return ('<svg xmlns="http://www.w3.org/2000/svg" width="%d" height="%d" '
            'font-family="monospace" font-size="11">'
            '<rect width="100%%" height="100%%" fill="#f8f8f8"/>'
            '<text x="4" y="%d">%s (%d samples)</text>%s</svg>\n'
            % (width, height, row - 4, escape(title), root[0], "".join(boxes)))


def _label(name, x, y, w, row):
    chars = int(w / 7)            # ~7 px per character at 11 px monospace
    if chars < 3:
        return ""
    text = name if len(name) <= chars else name[:chars - 2] + ".."
    return '<text x="%.2f" y="%d">%s</text>' % (x + 2, y + row - 4, escape(text))


def write_reports(profiles, n=8):
    """For each {label: raw path}: the flame graph beside it (.svg); returns the lines of
    every node's top functions, costliest node (most samples) first."""
    read = {label: read_collapsed(path) for label, path in profiles.items()}
    lines = []
    for label in sorted(read, key=lambda k: -sum(read[k].values())):
        stacks = read[label]
        with open(profiles[label][:-4] + ".svg", "w") as fh:
            fh.write(flamegraph_svg(stacks, label))
        lines.extend(format_top(label, stacks, n))
    return lines
