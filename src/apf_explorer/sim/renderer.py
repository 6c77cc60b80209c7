"""The camera rendered in a second process, so it runs on the other core.

PyBullet holds the interpreter lock while it renders (about 60 ms of CPU for a 640 x 480
frame with TinyRenderer, the simulator's largest cost), so in-process rendering stops
physics and every publisher for that long. `RenderProcess` starts a child process with
its own PyBullet client holding the static world (the camera never sees the robot that
carries it: it looks forward from the chassis' front face), sends it the camera pose,
and receives the rgb and depth images through shared memory. The simulator keeps
stepping while a frame renders; a frame is stamped with the simulated time of its pose.
"""
import math
import multiprocessing as mp
from multiprocessing import shared_memory

import numpy as np


def _render_loop(conn, world_path, cache_dir, width, height, hfov, near, far, shm_name):
    import pybullet as pb
    from apf_explorer.sim import sdf, world as world_builder
    from apf_explorer.sim.sensors import CameraModel
    client = pb.connect(pb.DIRECT)
    world_builder.build_world(client, sdf.load_world(world_path), cache_dir)
    cam = CameraModel(width, height, hfov, near, far)
    projection = pb.computeProjectionMatrixFOV(math.degrees(cam.vfov), width / height, near, far)
    shm = shared_memory.SharedMemory(name=shm_name)
    rgb = np.ndarray((height, width, 3), np.uint8, buffer=shm.buf, offset=0)
    depth = np.ndarray((height, width), np.float32, buffer=shm.buf, offset=rgb.nbytes)
    conn.send("ready")
    try:
        while True:
            request = conn.recv()
            if request is None:
                break
            eye, target, up = request
            view = pb.computeViewMatrix(eye, target, up)
            _, _, rgba, zbuf, _ = pb.getCameraImage(
                width, height, view, projection, renderer=pb.ER_TINY_RENDERER,
                flags=pb.ER_NO_SEGMENTATION_MASK, physicsClientId=client)
            rgb[:] = np.asarray(rgba, np.uint8).reshape(height, width, 4)[:, :, :3]
            depth[:] = cam.linear_depth(np.asarray(zbuf, np.float32).reshape(height, width))
            conn.send("done")
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        del rgb, depth
        shm.close()
        pb.disconnect(client)


class RenderProcess:
    """Asynchronous camera rendering in a child process (one frame in flight at a time)."""

    def __init__(self, world_path, cache_dir, camera, start_timeout=60.0):
        self.camera = camera
        size = camera.width * camera.height * (3 + 4)
        self._shm = shared_memory.SharedMemory(create=True, size=size)
        self._rgb = np.ndarray((camera.height, camera.width, 3), np.uint8, buffer=self._shm.buf)
        self._depth = np.ndarray((camera.height, camera.width), np.float32,
                                 buffer=self._shm.buf, offset=self._rgb.nbytes)
        ctx = mp.get_context("spawn")   # never fork a process holding PyBullet and rospy
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_render_loop, daemon=True, name="apf_renderer",
                                 args=(child, world_path, cache_dir, camera.width,
                                       camera.height, camera.hfov, camera.near, camera.far,
                                       self._shm.name))
        self._proc.start()
        child.close()
        if not self._conn.poll(start_timeout) or self._conn.recv() != "ready":
            self.close()
            raise RuntimeError("the camera render process did not start")
        self.pending = None          # the stamp of the frame being rendered

    def request(self, stamp, eye, target, up):
        """Start rendering the frame seen from this pose; the previous one must be collected."""
        if self.pending is not None:
            raise RuntimeError("a frame is still being rendered")
        self._conn.send((list(map(float, eye)), list(map(float, target)), list(map(float, up))))
        self.pending = stamp

    def ready(self):
        return self.pending is not None and self._conn.poll()

    def collect(self, timeout=None):
        """(stamp, rgb copy, depth copy) of the frame in flight, waiting for it if needed."""
        if self.pending is None:
            return None
        if not self._conn.poll(timeout):
            return None
        if self._conn.recv() != "done":
            raise RuntimeError("the camera render process failed")
        stamp, self.pending = self.pending, None
        return stamp, self._rgb.copy(), self._depth.copy()

    def close(self):
        try:
            self._conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self._proc.join(5.0)
        if self._proc.is_alive():
            self._proc.terminate()
        del self._rgb, self._depth
        self._shm.close()
        self._shm.unlink()
