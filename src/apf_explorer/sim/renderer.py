"""The camera's two renderers, and rendering in a second process.

Renderers (both give ``render_view(eye, target, up) -> (rgb, depth)``: rgb H x W x 3
uint8, depth H x W float32 metres along the optical axis, NaN where nothing is drawn):

- ``raycast``: :class:`apf_explorer.sim.raycam.RayCamera`, numpy, for worlds of upright
  boxes and cylinders (``raycam.unsupported(world)`` says why not otherwise);
- ``pybullet``: :class:`PyBulletCamera`, PyBullet's TinyRenderer on a client holding the
  world, for any world, more than ten times the CPU per frame (both measured in
  sim/raycam.py's docstring; test/unit/test_raycam.py compares their images).

PyBulletCamera fixes two things of the plain ``getCameraImage`` call: TinyRenderer
samples pixel (c, r) at (c - w/2, r - (h/2 - 1)) from the optical axis, half a pixel off
the camera_info's principal point ((w - 1)/2, (h - 1)/2), so :func:`pybullet_projection`
moves its projection by that half pixel (both renderers then draw the published
camera_info's camera, pixel for pixel the same); and its cleared depth buffer reads
slightly below 1 (19.9995 m at a 20 m far plane), so :func:`pybullet_depth` turns the far
plane into NaN as ``CameraModel.linear_depth`` means to.

:class:`RenderProcess` runs either renderer in a child process, so that a frame renders
on the other core while the simulator steps on: it sends the camera pose, the child
draws the static world (the camera never sees the robot that carries it: it looks
forward from the chassis' front face, inside the near plane), and the rgb and depth
images come back through shared memory. A frame is stamped with the simulated time of
its pose; the node decides how long the simulation may run ahead before it waits for
the frame (``~camera_latency``).
"""
import math
import multiprocessing as mp
from multiprocessing import shared_memory

import numpy as np

RENDERERS = ("raycast", "pybullet")
FAR_FRACTION = 0.9999     # depth beyond this fraction of the far plane: nothing drawn


def pybullet_projection(camera):
    """OpenGL projection matrix (16 floats, column-major, as PyBullet takes it) of a
    ``sensors.CameraModel``, with TinyRenderer's half-pixel offset taken out: pixel (c, r)
    then sees the direction ((c - cx) / fx, (r - cy) / fy) of the camera_info."""
    f = 1.0 / math.tan(camera.vfov / 2.0)
    aspect = camera.width / camera.height
    near, far = camera.near, camera.far
    shift_x = 1.0 - 2.0 * camera.cx / camera.width
    shift_y = 2.0 * (camera.cy - camera.height / 2.0 + 1.0) / camera.height
    return [f / aspect, 0.0, 0.0, 0.0,
            0.0, f, 0.0, 0.0,
            shift_x, shift_y, (far + near) / (near - far), -1.0,
            0.0, 0.0, 2.0 * far * near / (near - far), 0.0]


def pybullet_depth(camera, zbuffer):
    """Metric depth [m] from TinyRenderer's depth buffer, NaN where nothing was drawn."""
    depth = camera.linear_depth(zbuffer)
    depth[depth >= FAR_FRACTION * camera.far] = np.nan
    return depth


class PyBulletCamera:
    """TinyRenderer images of the bodies in PyBullet client ``client``."""

    def __init__(self, client, camera):
        self.client, self.camera = client, camera
        self._projection = pybullet_projection(camera)

    def render_view(self, eye, target, up):
        import pybullet as pb
        cam = self.camera
        view = pb.computeViewMatrix(list(map(float, eye)), list(map(float, target)),
                                    list(map(float, up)))
        _, _, rgba, zbuf, _ = pb.getCameraImage(
            cam.width, cam.height, view, self._projection, renderer=pb.ER_TINY_RENDERER,
            flags=pb.ER_NO_SEGMENTATION_MASK, physicsClientId=self.client)
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(cam.height, cam.width, 4)
        zbuf = np.asarray(zbuf, dtype=np.float32).reshape(cam.height, cam.width)
        return np.ascontiguousarray(rgba[:, :, :3]), pybullet_depth(cam, zbuf)


def _render_loop(conn, kind, world_path, cache_dir, width, height, hfov, near, far, shm_name,
                 texture_filter="nearest"):
    from apf_explorer.worlds.sdf_reader import load_world
    from apf_explorer.sim.sensors import CameraModel
    cam = CameraModel(width, height, hfov, near, far)
    world = load_world(world_path)
    client = None
    if kind == "raycast":                  # numpy: no PyBullet client in this process
        from apf_explorer.sim.raycam import RayCamera
        drawer = RayCamera(world, cam, texture_filter=texture_filter)
    else:
        import pybullet as pb
        from apf_explorer.sim import world as world_builder
        client = pb.connect(pb.DIRECT)
        world_builder.build_world(client, world, cache_dir)
        drawer = PyBulletCamera(client, cam)
    shm = shared_memory.SharedMemory(name=shm_name)
    rgb = np.ndarray((height, width, 3), np.uint8, buffer=shm.buf, offset=0)
    depth = np.ndarray((height, width), np.float32, buffer=shm.buf, offset=rgb.nbytes)
    conn.send("ready")
    try:
        while True:
            request = conn.recv()
            if request is None:
                break
            rgb[:], depth[:] = drawer.render_view(*request)
            conn.send("done")
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        del rgb, depth
        shm.close()
        if client is not None:
            import pybullet as pb
            pb.disconnect(client)


class RenderProcess:
    """Asynchronous camera rendering in a child process (one frame in flight at a time).

    kind: 'raycast' (the world must be one raycam supports) or 'pybullet';
    texture_filter: raycast's (raycam.TEXTURE_FILTERS).
    """

    def __init__(self, world_path, cache_dir, camera, kind="pybullet", start_timeout=60.0,
                 texture_filter="nearest"):
        if kind not in RENDERERS:
            raise ValueError("renderer %r: expected one of %s" % (kind, ", ".join(RENDERERS)))
        self.camera, self.kind = camera, kind
        size = camera.width * camera.height * (3 + 4)
        self._shm = shared_memory.SharedMemory(create=True, size=size)
        self._rgb = np.ndarray((camera.height, camera.width, 3), np.uint8, buffer=self._shm.buf)
        self._depth = np.ndarray((camera.height, camera.width), np.float32,
                                 buffer=self._shm.buf, offset=self._rgb.nbytes)
        ctx = mp.get_context("spawn")   # never fork a process holding PyBullet and rospy
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_render_loop, daemon=True, name="apf_renderer",
                                 args=(child, kind, world_path, cache_dir, camera.width,
                                       camera.height, camera.hfov, camera.near, camera.far,
                                       self._shm.name, texture_filter))
        self._proc.start()
        child.close()
        if not self._conn.poll(start_timeout) or self._conn.recv() != "ready":
            self.close()
            raise RuntimeError("the camera render process did not start")
        self.pending = None          # the stamp of the frame being rendered

    @property
    def pid(self):
        return self._proc.pid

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
