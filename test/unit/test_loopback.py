"""Loopback by default (issue 15, item 6): env.sh picks 127.0.0.1 unless the user chose an
address, puts the bind shim on LD_PRELOAD and no empty entry on PYTHONPATH; without the
shim, env.sh and RosEnv refuse to start anything (apf_explorer.loopback). No master is
started here: these read env.sh's environment and RosEnv's refusal."""
import os
import subprocess

import pytest

from apf_explorer import ckernel, loopback
from apf_explorer.testing import rosenv

PKG = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ENV_SH = os.path.join(PKG, "env.sh")
#: variables env.sh may set; the test starts from an environment without them
ROS_VARS = ("ROS_IP", "ROS_HOSTNAME", "LD_PRELOAD", "ROS_MASTER_URI")


def _clean_env(**extra):
    env = {k: v for k, v in os.environ.items() if k not in ROS_VARS}
    env.update(extra)
    return env


def sourced(env, script='source "$1"'):
    """(status, {name: value} after the script, stderr) of ``bash -c script`` in ``env``."""
    done = subprocess.run(["bash", "-c", script + '; s=$?; env -0; exit $s', "bash", ENV_SH],
                          env=env, capture_output=True, timeout=120, stdin=subprocess.DEVNULL)
    out = dict(item.split("=", 1) for item in done.stdout.decode().split("\0") if "=" in item)
    return done.returncode, out, done.stderr.decode()


def _shim_entries(value):
    return [p for p in (value or "").split(":") if loopback.SHIM_STEM in os.path.basename(p)]


def test_env_sh_defaults_to_loopback_with_the_shim():
    status, env, err = sourced(_clean_env())
    assert status == 0, err
    assert env["ROS_IP"] == "127.0.0.1" and env["ROS_HOSTNAME"] == "127.0.0.1"
    shims = _shim_entries(env.get("LD_PRELOAD"))
    assert len(shims) == 1 and os.path.exists(shims[0]), env.get("LD_PRELOAD")


@pytest.mark.parametrize("chosen", [{"ROS_IP": "10.11.12.13"},
                                    {"ROS_HOSTNAME": "robot.example"},
                                    {"ROS_IP": "10.11.12.13", "ROS_HOSTNAME": "robot.example"}])
def test_env_sh_keeps_an_address_the_user_chose_and_adds_no_shim(chosen):
    status, env, err = sourced(_clean_env(**chosen))
    assert status == 0, err
    for name in ("ROS_IP", "ROS_HOSTNAME"):
        assert env.get(name) == chosen.get(name), name     # kept, and the other not added
    assert not _shim_entries(env.get("LD_PRELOAD"))


def test_env_sh_keeps_a_loopback_address_the_user_chose_with_the_shim():
    status, env, err = sourced(_clean_env(ROS_HOSTNAME="localhost"))
    assert status == 0, err
    assert env["ROS_HOSTNAME"] == "localhost" and "ROS_IP" not in env
    assert len(_shim_entries(env.get("LD_PRELOAD"))) == 1


@pytest.mark.parametrize("times", [1, 2])
@pytest.mark.parametrize("before", ["", ":", "/opt/x::/opt/y:"])
def test_env_sh_puts_no_empty_or_repeated_entry_on_pythonpath(before, times):
    status, env, err = sourced(_clean_env(PYTHONPATH=before, LD_PRELOAD="/usr/lib/other.so"),
                               script=" && ".join(['source "$1"'] * times))
    assert status == 0, err
    entries = env["PYTHONPATH"].split(":")
    assert "" not in entries, env["PYTHONPATH"]
    assert len(entries) == len(set(entries)), env["PYTHONPATH"]
    assert entries[0] == os.path.join(PKG, "src")
    assert all(p in entries for p in before.split(":") if p)
    preload = env["LD_PRELOAD"].split(":")
    assert preload[0] == "/usr/lib/other.so" and len(_shim_entries(env["LD_PRELOAD"])) == 1


def _cache_without_the_shim(tmp_path):
    """An XDG_CACHE_HOME with this clone's catkin workspace (linked) but no built shim."""
    ws = subprocess.run(["bash", ENV_SH, "--print-ws"], capture_output=True, text=True,
                        check=True).stdout.strip()
    cache = tmp_path / "cache"
    (cache / "apf_explorer").mkdir(parents=True)
    os.symlink(ws, str(cache / "apf_explorer" / os.path.basename(ws)))
    return str(cache)


def test_env_sh_without_a_compiler_refuses_with_one_line_and_sets_nothing(tmp_path):
    env = _clean_env(XDG_CACHE_HOME=_cache_without_the_shim(tmp_path), CC="false",
                     PYTHONPATH="/opt/x")
    status, after, err = sourced(env)
    assert status == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "loopback bind shim" in lines[0] and "refusing" in lines[0], err
    for name in ROS_VARS + ("VIRTUAL_ENV", "PATH", "PYTHONPATH", "CMAKE_PREFIX_PATH"):
        assert after.get(name) == env.get(name), name      # as before: nothing half-done


def test_env_sh_without_a_compiler_still_runs_across_machines(tmp_path):
    env = _clean_env(XDG_CACHE_HOME=_cache_without_the_shim(tmp_path), CC="false",
                     ROS_IP="10.11.12.13")
    status, after, err = sourced(env)
    assert status == 0, err
    assert after["ROS_IP"] == "10.11.12.13" and not _shim_entries(after.get("LD_PRELOAD"))


def test_rosenv_without_the_shim_refuses_before_starting_anything(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", "false")
    before = dict(os.environ)
    with pytest.raises(loopback.LoopbackError) as caught:
        rosenv.RosEnv(log_dir=str(tmp_path / "ros"))
    message = str(caught.value)
    assert "\n" not in message and "refusing to start ROS" in message
    assert "false" in message                      # names the compiler that failed
    assert not (tmp_path / "ros").exists() and dict(os.environ) == before


def test_the_shim_is_preloaded_once_and_last():
    assert loopback.with_shim("", "/c/loopback_bind_1.so") == "/c/loopback_bind_1.so"
    assert (loopback.with_shim("/a.so:/c/loopback_bind_0.so::/b.so", "/c/loopback_bind_1.so")
            == "/a.so:/b.so:/c/loopback_bind_1.so")


@pytest.mark.parametrize("host, expected", [
    ("127.0.0.1", True), ("127.1.2.3", True), ("localhost", True), ("::1", True),
    ("[::1]", True), ("10.0.0.1", False), ("robot.example", False), ("", False)])
def test_is_loopback(host, expected):
    assert loopback.is_loopback(host) is expected


def test_the_shim_turns_a_wildcard_bind_into_loopback(tmp_path):
    """A Python child with the shim preloaded binds '' and :: and gets loopback."""
    lib = loopback.shim_library()
    script = ("import socket\n"
              "a = socket.socket(); a.bind(('', 0)); print(a.getsockname()[0])\n"
              "b = socket.socket(socket.AF_INET6, socket.SOCK_DGRAM); b.bind(('::', 0))\n"
              "print(b.getsockname()[0])\n")
    done = subprocess.run(["python3", "-c", script], capture_output=True, text=True,
                          env=dict(os.environ, LD_PRELOAD=lib), check=True)
    assert done.stdout.split() == ["127.0.0.1", "::1"]


def test_a_failed_build_is_one_line_naming_the_compiler(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    src = tmp_path / "broken.c"
    src.write_text("this is not C\n")
    with pytest.raises(ckernel.BuildError) as caught:
        ckernel.build(str(src))
    assert "\n" not in str(caught.value) and "broken.c" in str(caught.value)
    monkeypatch.setenv("CC", "/nonexistent/cc")
    with pytest.raises(ckernel.BuildError) as caught:
        ckernel.build(str(src))
    assert "/nonexistent/cc" in str(caught.value)
