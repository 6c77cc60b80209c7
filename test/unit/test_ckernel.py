"""apf_explorer.ckernel: C kernels built once into the user cache, None without a compiler."""
import ctypes
import os

from apf_explorer import ckernel


def _source(tmp_path, body):
    path = tmp_path / "twice.c"
    path.write_text(body)
    return str(path)


def test_a_kernel_is_built_once_per_source_version(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(ckernel, "_loaded", {})
    src = _source(tmp_path, "int twice(int x) { return 2 * x; }\n")
    fn = ckernel.load(src, "twice", ctypes.c_int, [ctypes.c_int])
    if fn is None:
        import shutil
        assert shutil.which("cc") is None and shutil.which("gcc") is None
        return
    assert fn(21) == 42
    built = os.listdir(ckernel.cache_dir())
    assert len(built) == 1 and built[0].startswith("twice_") and built[0].endswith(".so")
    assert ckernel.load(src, "twice", ctypes.c_int, [ctypes.c_int]) is fn   # cached
    monkeypatch.setattr(ckernel, "_loaded", {})
    _source(tmp_path, "int twice(int x) { return x + x + 1; }\n")   # a new version
    assert ckernel.load(src, "twice", ctypes.c_int, [ctypes.c_int])(1) == 3
    assert len(os.listdir(ckernel.cache_dir())) == 2


def test_no_compiler_or_a_broken_source_gives_none(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(ckernel, "_loaded", {})
    broken = _source(tmp_path, "this is not C\n")
    assert ckernel.load(broken, "twice", ctypes.c_int, [ctypes.c_int]) is None
    assert not any(n.endswith(".so") for n in os.listdir(ckernel.cache_dir()))
    monkeypatch.setattr(ckernel, "_loaded", {})
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(ckernel.shutil, "which", lambda name: None)
    good = str(tmp_path / "other.c")
    open(good, "w").write("int twice(int x) { return 2 * x; }\n")
    assert ckernel.load(good, "twice", ctypes.c_int, [ctypes.c_int]) is None
