"""Small C kernels compiled on first use and loaded with ctypes (rospy-free).

A kernel is one C source file shipped in the package (setup.py package_data). It is
built once per source version (the file's SHA-1 in the library's name) with the
system's C compiler (``$CC`` if set, else cc) into the user cache (``$XDG_CACHE_HOME/apf_explorer``, else
``~/.cache/apf_explorer``) and loaded from there; the build writes to a temporary file
and renames it, so processes building at the same moment do not see a half-written
library. Without a compiler, or when the build fails, :func:`load` returns None and
the caller runs its numpy or Python version of the same computation.

Compiler flags: ``-O2 -ffp-contract=off`` (no fused multiply-add: the kernels' float
arithmetic is the numpy version's, operation for operation, so both give the same bits).
"""
import ctypes
import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile

FLAGS = ("-O2", "-ffp-contract=off", "-shared", "-fPIC")
_loaded = {}          # (source, symbol) -> ctypes function, or False after a failure


def cache_dir():
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "apf_explorer")


class BuildError(OSError):
    """A C source that cannot be built: no compiler, or the compiler refused it."""


def compiler():
    """The C compiler command: ``$CC`` (split as a shell would), else cc or gcc; None
    when there is none."""
    if os.environ.get("CC", "").strip():
        return shlex.split(os.environ["CC"])
    cc = shutil.which("cc") or shutil.which("gcc")
    return [cc] if cc else None


def build(source, link=("-lm",)):
    """Path of the shared library built from the C file ``source`` (built now if this
    version was never built); :class:`BuildError` with a one-line reason otherwise."""
    with open(source, "rb") as fh:
        digest = hashlib.sha1(fh.read()).hexdigest()[:12]
    stem = os.path.splitext(os.path.basename(source))[0]
    lib_path = os.path.join(cache_dir(), "%s_%s.so" % (stem, digest))
    if os.path.exists(lib_path):
        return lib_path
    cc = compiler()
    if cc is None:
        raise BuildError("no C compiler (cc or gcc) on PATH")
    os.makedirs(os.path.dirname(lib_path), exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=os.path.dirname(lib_path))
    os.close(fd)
    try:
        try:
            done = subprocess.run([*cc, *FLAGS, "-o", tmp, source, *link],
                                  capture_output=True, text=True, timeout=60)
        except (OSError, subprocess.SubprocessError) as err:
            raise BuildError("%s: %s" % (" ".join(cc), err))
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or ["exit status %d" % done.returncode])[-1]
            raise BuildError("%s %s: %s" % (" ".join(cc), os.path.basename(source), last))
        os.replace(tmp, lib_path)      # atomic: another process may build too
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return lib_path


def load(source, symbol, restype, argtypes):
    """The function ``symbol`` of the C file ``source`` (built if needed), with its
    ctypes ``restype`` and ``argtypes``; None when it cannot be built or loaded."""
    key = (source, symbol)
    fn = _loaded.get(key)
    if fn is not None:
        return fn or None
    _loaded[key] = False
    try:
        fn = getattr(ctypes.CDLL(build(source)), symbol)
        fn.restype = restype
        fn.argtypes = argtypes
        _loaded[key] = fn
    except (OSError, AttributeError):
        _loaded[key] = False
    return _loaded[key] or None
