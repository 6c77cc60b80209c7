"""rviz smoke test: rviz/mission.rviz loads under Xvfb with every display's plugin, no
errors about the configuration in rviz's log, and a screenshot is saved."""
import os
import shutil
import subprocess
import time

import pytest

from apf_explorer.testing.probe import wait_until

RVIZ_CONFIG = os.path.join(os.path.dirname(__file__), "..", "..", "rviz", "mission.rviz")
# rviz asks rospack for every package exporting plugins; Debian has no media_export
KNOWN_NOISE = ("no such package media_export", "librospack]: error while executing command")


def free_display():
    for n in range(90, 200):
        if not os.path.exists("/tmp/.X11-unix/X%d" % n) and not os.path.exists("/tmp/.X%d-lock" % n):
            return ":%d" % n
    raise RuntimeError("no free X display number")


@pytest.mark.skipif(shutil.which("rviz") is None or shutil.which("Xvfb") is None,
                    reason="rviz or Xvfb not installed (make setup installs both)")
def test_rviz_loads_mission_config(ros_env, start_sim, tmp_path):
    display = free_display()
    xvfb = ros_env.run(["Xvfb", display, "-screen", "0", "1400x900x24", "-nolisten", "tcp"],
                       "xvfb.log")
    sim, _ = start_sim("sim_rviz", real_time_factor="1")
    odom = ros_env.launch("odometry.launch", log_name="odometry_rviz.log")
    env = dict(ros_env.env, DISPLAY=display)
    paths = subprocess.Popen(["rosrun", "apf_explorer", "path_publisher"], env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)
    log_path = tmp_path / "rviz.log"
    with open(log_path, "wb") as log:
        rviz = subprocess.Popen(["rviz", "-d", os.path.abspath(RVIZ_CONFIG)], env=env,
                                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        wait_until(lambda: rviz.poll() is not None or b"OpenGl version" in log_path.read_bytes(),
                   180, "rviz to start (its OpenGL context)")
        time.sleep(10.0)           # load the config, let the displays subscribe and draw
        assert rviz.poll() is None, log_path.read_text()
        shot = tmp_path / "rviz.png"
        subprocess.run("xwd -root -display %s -silent | convert xwd:- %s" % (display, shot),
                       shell=True, check=True, timeout=60)
        assert shot.stat().st_size > 10000
        errors = [line for line in log_path.read_text(errors="replace").splitlines()
                  if ("ERROR" in line or "Error" in line or "could not be loaded" in line)
                  and not any(noise in line for noise in KNOWN_NOISE)]
        assert not errors, "\n".join(errors)
        print("rviz screenshot: %s" % shot)
    finally:
        for proc in (rviz, paths):
            ros_env.terminate(proc)
        ros_env.terminate(odom)
        ros_env.terminate(sim)
        ros_env.terminate(xvfb)
