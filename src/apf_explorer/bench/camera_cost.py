"""CPU time per frame of the ray-cast camera (sim/raycam.py) with each texture filter.

The simulator's camera (640 x 480, hfov 1.047 rad) in worlds/rooms.world, from --poses
random poses at the camera's height (0.1 m) inside the 20 x 20 m area, each rendered
--repeat times per filter, the filters interleaved pose by pose so that the machine's
load touches both alike. CPU time of the rendering thread (time.thread_time) per frame:
median, 90th percentile and worst, per filter, and the median of the per-pose
differences against nearest. Writes bench/results/camera_cost.json.

    bench/camera_cost [--poses 40] [--repeat 2] [--filters nearest,trilinear] [--numpy]
"""
import argparse
import json
import math
import os
import time

from apf_explorer.bench import PKG_DIR, RESULTS_DIR

EYE_Z = 0.1    # [m] the camera link above the ground (URDF)


def main(argv=None):
    import numpy as np
    from apf_explorer.sim import raycam
    from apf_explorer.worlds.sdf_reader import load_world
    from apf_explorer.sim.sensors import CameraModel

    ap = argparse.ArgumentParser(prog="bench/camera_cost", description=__doc__.split("\n\n")[0])
    ap.add_argument("--poses", type=int, default=40)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--filters", default=",".join(getattr(raycam, "TEXTURE_FILTERS", ("nearest",))))
    ap.add_argument("--numpy", action="store_true", help="the numpy version, not the C kernel")
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args(argv)
    filters = args.filters.split(",")
    world = load_world(os.path.join(PKG_DIR, "worlds", "rooms.world"))
    camera = CameraModel(640, 480, 1.047, 0.1, 20.0)
    cams = {}
    for name in filters:
        kwargs = {} if name == "nearest" and not hasattr(raycam, "TEXTURE_FILTERS") \
            else {"texture_filter": name}
        cams[name] = raycam.RayCamera(world, camera, use_kernel=not args.numpy, **kwargs)
    rng = np.random.default_rng(args.seed)
    poses = [((rng.uniform(-9.5, 9.5), rng.uniform(-9.5, 9.5), EYE_Z),
              rng.uniform(-math.pi, math.pi)) for _ in range(args.poses)]
    for cam in cams.values():            # warm-up: kernel build, first-touch buffers
        cam.render(*poses[0])
    times = {name: [] for name in filters}
    per_pose = {name: [] for name in filters}
    for eye, yaw in poses:
        for name in filters:
            best = []
            for _ in range(args.repeat):
                t0 = time.thread_time()
                cams[name].render(eye, yaw)
                best.append(1e3 * (time.thread_time() - t0))
            times[name].extend(best)
            per_pose[name].append(min(best))
    load = os.getloadavg()
    out = {"poses": args.poses, "repeat": args.repeat, "kernel": not args.numpy,
           "load_average": load, "filters": {}}
    print("camera 640 x 480, rooms.world, %d poses x %d, %s; load average %.1f %.1f %.1f"
          % (args.poses, args.repeat, "numpy" if args.numpy else "C kernel", *load))
    for name in filters:
        t = np.array(times[name])
        row = {"median_ms": float(np.median(t)), "p90_ms": float(np.percentile(t, 90)),
               "max_ms": float(t.max())}
        if name != filters[0]:
            d = np.array(per_pose[name]) - np.array(per_pose[filters[0]])
            row["median_extra_ms"] = float(np.median(d))
        out["filters"][name] = row
        print("  %-10s median %5.2f ms, p90 %5.2f ms, worst %5.2f ms%s" % (
            name, row["median_ms"], row["p90_ms"], row["max_ms"],
            ", median extra over %s %+.2f ms" % (filters[0], row["median_extra_ms"])
            if "median_extra_ms" in row else ""))
    os.makedirs(RESULTS_DIR, exist_ok=True)
    with open(os.path.join(RESULTS_DIR, "camera_cost.json"), "w") as f:
        json.dump(out, f, indent=1)
    return 0
