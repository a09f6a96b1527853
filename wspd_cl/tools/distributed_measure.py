"""The measurements of docs/distributed.md, printed as markdown:

1. what `render --scheduler` sends: per method, the bytes each worker receives once (the scene,
   BVH, VPLs and the method's host structures, pickled as Dask sends them) and the bytes of a
   task's answer, at a small size (measured renders on a LocalCluster) and at 1920x1080 with 1M
   VPLs (prepared on this machine's device and pickled, no render);
2. time on this 2-core machine: one process against a LocalCluster of 1 and 2 workers, the same
   VPL set, the image checked identical.

python -m wspd_cl.tools.distributed_measure [--sizes-only | --timings-only] (about 8 minutes on
2 cores; --help lists the sizes)."""
from __future__ import annotations

import argparse
import pickle
import time

import numpy as np

from ..methods import make_method
from ..pipeline.distributed import RenderJob, shipped
from .common import measured_scene, names, open_device, scene_file, tool_parser

METHODS = ("brute", "lightcuts", "wspd", "wspd-lit", "wspd-tiles")
TIMED = ("brute", "wspd-tiles")
MIB = 2 ** 20
HEADER = ["method", "sent to each worker MiB", "packed scene", "VPLs", "method structures",
          "worker G-buffer + outputs MiB (device)", "pixels per task", "task answer MiB",
          "prepare s"]


def nbytes(obj) -> int:
    return len(pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL))


def sizes(device, scene, resolution, vpl_count, methods):
    """Per method: the job's bytes by part (the packed scene, the VPLs, the rest: the method
    and its structure), and the device memory of a worker's G-buffer and outputs (64 + 24
    bytes per pixel). "prepare s": the BVH, packed scene, VPLs, G-buffer and structure."""
    rows = []
    for method in methods:
        t0 = time.perf_counter()
        ms = measured_scene(device, scene, vpl_count, resolution)
        prep, _ = ms.prepare(make_method(method, seed=0), shading_devices=16)
        build_s = time.perf_counter() - t0
        job = RenderJob("k", shipped(prep))
        total = nbytes(job)
        packed_b, vpl_b = nbytes(prep.packed), nbytes(prep.vpls)
        n = resolution[0] * resolution[1]
        per_task = len(prep.pixels(*prep.batches()[0]))
        rows.append([method, f"{total / MIB:.1f}", f"{packed_b / MIB:.1f}", f"{vpl_b / MIB:.1f}",
                     f"{(total - packed_b - vpl_b) / MIB:.1f}",
                     f"{n * 88 / MIB:.0f}", f"{per_task:,}", f"{per_task * 28 / MIB:.2f}",
                     f"{build_s:.0f}"])
    return rows


def table(header, rows):
    print("| " + " | ".join(header) + " |")
    print("| --- |" + " ---: |" * (len(header) - 1))
    for r in rows:
        print("| " + " | ".join(str(c) for c in r) + " |")


def timings(device, scene, resolution, vpl_count, methods, worker_counts):
    import distributed
    rows = []
    ms = measured_scene(device, scene, vpl_count, resolution)
    for method in methods:
        one = ms.render(make_method(method, seed=0))
        row = [method, f"{one.stats['render_s']:.2f}"]
        for workers in worker_counts:
            with distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                          dashboard_address=None) as cluster, \
                    distributed.Client(cluster) as client:
                first = ms.render_distributed(client, make_method(method, seed=0))
                r = ms.render_distributed(client, make_method(method, seed=0))
            assert np.array_equal(r.image, one.image) and np.array_equal(first.image, one.image)
            d = r.stats["distributed"]
            row += [f"{r.stats['render_s']:.2f} ({first.stats['render_s']:.2f})"]
        row += [d["tasks"], f"{d['bytes_to_each_worker'] / MIB:.1f}",
                f"{d['bytes_per_task_mean'] / 1024:.1f}"]
        rows.append(row)
    return rows


def size(text: str) -> tuple[tuple[int, int], int]:
    """"1920x1080:1000000" -> ((1920, 1080), 1000000)."""
    res, _, vpls = text.partition(":")
    w, h = (int(x) for x in res.lower().split("x"))
    return (w, h), int(vpls)


def parser() -> argparse.ArgumentParser:
    p = tool_parser("wspd_cl.tools.distributed_measure", __doc__)
    only = p.add_mutually_exclusive_group()
    only.add_argument("--sizes-only", action="store_true")
    only.add_argument("--timings-only", action="store_true")
    p.add_argument("--scene", default="sphere_hall")
    p.add_argument("--sizes", type=lambda t: [size(x) for x in names(t)],
                   default=[((1920, 1080), 1_000_000), ((128, 128), 100_000)],
                   help="the sizes' settings, WxH:VPLS,... (default "
                        "1920x1080:1000000,128x128:100000)")
    p.add_argument("--timing", type=size, default=((128, 128), 20_000),
                   help="the timings' setting, WxH:VPLS (default 128x128:20000)")
    p.add_argument("--methods", type=names, default=None,
                   help="the methods (default all five for the sizes, brute and wspd-tiles for "
                        "the timings)")
    p.add_argument("--workers", type=lambda t: [int(x) for x in names(t)], default=[1, 2],
                   help="the clusters' worker counts (default 1,2)")
    return p


def main(argv=None, device=None) -> dict[str, list]:
    """The tables' rows ("sizes": one list per size, "timings"), printed."""
    a = parser().parse_args(argv)
    device = open_device(device)
    hall = scene_file(a.scene)
    out = {}
    if not a.timings_only:
        out["sizes"] = []
        for k, ((w, h), n) in enumerate(a.sizes):
            where = f" ({device.name})" if k == 0 else ""
            print(("\n" if k else "") + f"Sizes, {hall.stem} at {w}x{h} with {n:,} VPLs{where}:\n")
            rows = sizes(device, hall, (w, h), n, a.methods or METHODS)
            table(HEADER, rows)
            out["sizes"].append(rows)
    if a.sizes_only:
        return out
    (w, h), n = a.timing
    print("\nRender seconds (shading, the same VPL set; the second of two distributed renders, "
          "after the workers opened their devices; the first run's in brackets), "
          f"{hall.stem} at {w}x{h} with {n:,} VPLs:\n")
    out["timings"] = timings(device, hall, (w, h), n, a.methods or TIMED, a.workers)
    table(["method", "one process"] + [f"{k} worker{'s' * (k > 1)}" for k in a.workers]
          + ["tasks", "sent to each worker MiB", "task answer KiB"], out["timings"])
    return out


if __name__ == "__main__":
    main()
