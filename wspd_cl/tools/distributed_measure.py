"""The measurements of docs/distributed.md, printed as markdown:

1. what `render --scheduler` sends: per method, the bytes each worker receives once (the scene,
   BVH, VPLs and the method's host structures, pickled as Dask sends them) and the bytes of a
   task's answer, at a small size (measured renders on a LocalCluster) and at 1920x1080 with 1M
   VPLs (prepared on this machine's device and pickled, no render);
2. time on this 2-core machine: one process against a LocalCluster of 1 and 2 workers, the same
   VPL set, the image checked identical.

python docs/distributed_measure.py [--sizes-only | --timings-only] (about 8 minutes on 2 cores)."""
import pickle
import sys
import time

import numpy as np

from wspd_cl.base.settings import RenderSettings
from wspd_cl.device.opencl import Device, select_device
from wspd_cl.pipeline.distributed import RenderJob, render_distributed, shipped
from wspd_cl.methods import make_method
from wspd_cl.pipeline.render import prepare_render, render
from wspd_cl.scene.loader import load_scene

METHODS = ("brute", "lightcuts", "wspd", "wspd-lit", "wspd-tiles")
MIB = 2 ** 20


def nbytes(obj) -> int:
    return len(pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL))


def timings_only() -> bool:
    return "--timings-only" in sys.argv


def sizes(device, scene, resolution, vpl_count):
    """Per method: the job's bytes by part, and the device memory of a worker's G-buffer and
    outputs (64 + 24 bytes per pixel)."""
    rows = []
    for method in METHODS:
        t0 = time.perf_counter()
        prep, _ = prepare_render(scene, [device], make_method(method, seed=0),
                                 RenderSettings(vpl_count=vpl_count, max_bounces=2, clamp=0.01,
                                                seed=0, resolution=resolution),
                                 shading_devices=16)
        build_s = time.perf_counter() - t0
        job = RenderJob("k", shipped(prep))
        total = nbytes(job)
        scene_b, bvh_b, vpl_b = nbytes(prep.scene), nbytes(prep.bvh), nbytes(prep.vpls)
        n = resolution[0] * resolution[1]
        per_task = len(prep.pixels(*prep.batches()[0]))
        rows.append([method, f"{total / MIB:.1f}", f"{scene_b / MIB:.1f}", f"{bvh_b / MIB:.1f}",
                     f"{vpl_b / MIB:.1f}", f"{(total - scene_b - bvh_b - vpl_b) / MIB:.1f}",
                     f"{n * 88 / MIB:.0f}", f"{per_task:,}", f"{per_task * 28 / MIB:.2f}",
                     f"{build_s:.0f}"])
    return rows


def table(header, rows):
    print("| " + " | ".join(header) + " |")
    print("| --- |" + " ---: |" * (len(header) - 1))
    for r in rows:
        print("| " + " | ".join(str(c) for c in r) + " |")


def timings(device, scene, resolution, vpl_count):
    import distributed
    rows = []
    for method in ("brute", "wspd-tiles"):
        one = render(scene, device, make_method(method, seed=0),
                     RenderSettings(vpl_count=vpl_count, max_bounces=2, clamp=0.01, seed=0,
                                    resolution=resolution))
        row = [method, f"{one.stats['render_s']:.2f}"]
        for workers in (1, 2):
            with distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                          dashboard_address=None) as cluster, \
                    distributed.Client(cluster) as client:
                kw = dict(settings=RenderSettings(vpl_count=vpl_count, max_bounces=2, clamp=0.01,
                                                  seed=0, resolution=resolution),
                          vpls=one.vpls)
                first = render_distributed(scene, client, device, make_method(method, seed=0), **kw)
                r = render_distributed(scene, client, device, make_method(method, seed=0), **kw)
            assert np.array_equal(r.image, one.image) and np.array_equal(first.image, one.image)
            d = r.stats["distributed"]
            row += [f"{r.stats['render_s']:.2f} ({first.stats['render_s']:.2f})"]
        row += [d["tasks"], f"{d['bytes_to_each_worker'] / MIB:.1f}",
                f"{d['bytes_per_task_mean'] / 1024:.1f}"]
        rows.append(row)
    return rows


def main():
    device = Device.open(select_device(None))
    hall = load_scene("scenes/sphere_hall.toml")
    header = ["method", "sent to each worker MiB", "scene", "BVH", "VPLs", "method structures",
              "worker G-buffer + outputs MiB (device)", "pixels per task", "task answer MiB",
              "prepare s"]
    if not timings_only():
        print(f"Sizes, sphere_hall at 1920x1080 with 1M VPLs ({device.name}):\n")
        table(header, sizes(device, hall, (1920, 1080), 1_000_000))
        print("\nSizes, sphere_hall at 128x128 with 100k VPLs:\n")
        table(header, sizes(device, hall, (128, 128), 100_000))
    if "--sizes-only" in sys.argv:
        return
    print("\nRender seconds (shading, the same VPL set; the second of two distributed renders, "
          "after the workers opened their devices; the first run's in brackets), sphere_hall at "
          "128x128 with 20k VPLs:\n")
    table(["method", "one process", "1 worker", "2 workers", "tasks", "sent to each worker MiB",
           "task answer KiB"], timings(device, hall, (128, 128), 20_000))


if __name__ == "__main__":
    main()
