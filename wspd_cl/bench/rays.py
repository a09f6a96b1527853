"""Ray throughput of our kernels against Embree on the same rays (`wspd-cl bench-rays` and the
peer section of `wspd-cl bench`).

Three ray sets per scene, traced by every device given and by Embree (embreex):
- `renderer` (any-hit): the shadow rays brute force shoots, as it shoots them — pixel after
  pixel (evenly spaced camera hits, lifted along their normals), each to every VPL of the scene's
  VPL set that faces it and that it faces; ours traces them as the shading kernels do, one
  work-item per pixel looping over its rays (with bvh.h's occluder cache), Embree in this order;
- `random` (any-hit): the same segments in a random order, one work-item per ray;
- `camera` (closest hit): one ray through each pixel centre of the scene's camera, at an image of
  about as many pixels as there are shadow rays.

Both sides are timed the same way: wall time of the whole query (our kernel launch, its run and
the read-back of the answer; Embree's calls on all threads) for rays already in memory — the BVH
or Embree scene build, the kernel build and the upload are excluded on both sides — median of
`repeats` runs after one warm-up run. Embree runs on as many Python threads as the machine has
cores, each tracing one contiguous chunk (embreex releases the GIL inside its loop over rays);
its time on one thread is reported too."""
from __future__ import annotations

import math
import os
import statistics
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ..structures.bvh import build_bvh, sah_cost
from ..device.opencl import Device
from ..base.settings import RenderSettings
from ..tracing.packed_scene import DeviceScene, PackedScene
from ..base.errors import UserError
from ..tracing.ray_queries import RayQueries
from ..tracing.gbuffer import camera_rays, primary_gbuffer
from ..scene.loader import Scene
from ..tracing.vpls import generate_vpls

RAY_SETS = ("renderer", "random", "camera")


@dataclass
class RaySet:
    """name: one of RAY_SETS; query: "any-hit" or "closest-hit"; origins: (R, 3) float32;
    ends: (R, 3) float32, segment ends (any-hit) or unit directions (closest hit); first:
    (G + 1,) int64 offsets of the rays of each pixel (renderer order), or None."""
    name: str
    query: str
    origins: np.ndarray
    ends: np.ndarray
    first: np.ndarray | None = None


def timed(run: Callable[[], object], repeats: int) -> tuple[float, list[float], object]:
    """(median seconds, all runs' seconds, the last answer) of run() after one warm-up call."""
    answer = run()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        answer = run()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times, answer


def shadow_segments(pos: np.ndarray, normal: np.ndarray, vpl_pos: np.ndarray, vpl_normal: np.ndarray,
                    eps: float, n_rays: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Brute force's shadow rays in its order: (n_rays, 3) float32 origins and targets, pixel
    after pixel of evenly spaced hits ((P, 3) pos / normal), each to every VPL ((V, 3)) with both
    cosines positive; origins and targets lifted by eps along their normals; and (G + 1,) offsets
    of each pixel's rays."""
    hits = len(pos)
    pixels = min(hits, max(1, math.ceil(n_rays / len(vpl_pos))))
    while True:
        take = np.linspace(0, hits - 1, pixels).round().astype(np.int64)
        w = vpl_pos[None, :, :] - pos[take, None, :]                        # (P, V, 3)
        faces = ((w * normal[take, None, :]).sum(-1) > 0) & ((w * vpl_normal[None]).sum(-1) < 0)
        px, vp = np.nonzero(faces)                                          # row-major: pixel-major
        if len(px) >= n_rays or pixels == hits:
            break
        pixels = min(hits, 2 * pixels)
    if len(px) == 0:
        raise UserError("no VPL faces any pixel the camera sees, so there are no shadow rays")
    px, vp = px[:n_rays], vp[:n_rays]
    origins = pos[take[px]] + eps * normal[take[px]]
    targets = vpl_pos[vp] + eps * vpl_normal[vp]
    first = np.flatnonzero(np.r_[True, px[1:] != px[:-1], True])
    return origins.astype(np.float32), targets.astype(np.float32), first


def camera_image(scene: Scene, n_rays: int) -> tuple[int, int]:
    """(w, h) of an image of about n_rays pixels in the scene's aspect ratio."""
    aspect = scene.resolution[0] / scene.resolution[1]
    h = max(1, round(math.sqrt(n_rays / aspect)))
    return max(1, round(h * aspect)), h


def ray_sets(scene: Scene, dscene: DeviceScene, n_rays: int, vpl_count: int,
             seed: int, sets: tuple[str, ...] = RAY_SETS) -> list[RaySet]:
    """The scene's ray sets named in sets, in RAY_SETS order (the VPLs and camera hits traced on
    dscene's device)."""
    out = []
    if "camera" in sets:
        co, cd = camera_rays(scene.camera, RenderSettings(resolution=camera_image(scene, n_rays)))
        out.append(RaySet("camera", "closest-hit", co.astype(np.float32), cd.astype(np.float32)))
    if not {"renderer", "random"} & set(sets):
        return out
    vpls, _ = generate_vpls(dscene, replace(scene.settings, vpl_count=vpl_count, seed=seed))
    g = primary_gbuffer(dscene, RenderSettings(resolution=scene.resolution))
    hit = np.flatnonzero(g.pos[:, 3] > 0.5)
    if len(hit) == 0:
        raise UserError(f"{scene.name}: the camera sees no surface, so there are no shadow rays")
    o, t, first = shadow_segments(g.pos[hit, :3], g.normal[hit, :3], vpls.position[:, :3],
                                  vpls.normal[:, :3], dscene.eps, n_rays)
    shuffle = np.random.default_rng(seed).permutation(len(o))
    shadow = [RaySet("renderer", "any-hit", o, t, first),
              RaySet("random", "any-hit", o[shuffle], t[shuffle])]
    return [r for r in shadow if r.name in sets] + out


class EmbreePeer:
    """Embree (embreex, `pip install 'wspd-cl[peer]'`) over the scene's triangles, tracing on
    `threads` Python threads, one contiguous chunk each."""

    def __init__(self, triangles: np.ndarray, eps: float):
        try:
            from embreex import rtcore_scene
            from embreex.mesh_construction import TriangleMesh
        except ImportError:
            raise UserError("--embree needs embreex: pip install 'wspd-cl[peer]'") from None
        self.scene = rtcore_scene.EmbreeScene()
        TriangleMesh(self.scene, np.ascontiguousarray(triangles, dtype=np.float32))
        self.eps = eps
        self.pools: dict[int, ThreadPoolExecutor] = {}

    def query(self, rays: RaySet, threads: int) -> Callable[[], np.ndarray]:
        """A function answering rays on `threads` threads: (R,) bool occluded (any-hit:
        segments shortened by eps at both ends, as ours) or (R,) int32 scene triangle or -1."""
        if rays.query == "any-hit":
            w = (rays.ends - rays.origins).astype(np.float64)
            length = np.linalg.norm(w, axis=1)
            d = (w / np.maximum(length, 1e-30)[:, None]).astype(np.float32)
            o = (rays.origins + self.eps * d).astype(np.float32)
            tfar = np.maximum(length - 2 * self.eps, 0).astype(np.float32)
            kwargs = {"query": "OCCLUDED"}
        else:
            o, d, tfar, kwargs = rays.origins, rays.ends, None, {"query": "INTERSECT"}
        cuts = np.linspace(0, len(o), threads + 1).astype(np.int64)
        chunks = [(o[a:b], d[a:b], None if tfar is None else tfar[a:b])
                  for a, b in zip(cuts[:-1], cuts[1:])]
        if threads not in self.pools:
            self.pools[threads] = ThreadPoolExecutor(threads)
        pool = self.pools[threads]

        def one(chunk):
            co, cd, ct = chunk
            return self.scene.run(co, cd, **kwargs) if ct is None else \
                self.scene.run(co, cd, dists=ct, **kwargs)

        def run():
            answer = np.concatenate(list(pool.map(one, chunks)))
            return answer >= 0 if rays.query == "any-hit" else answer
        return run


def our_query(rq: RayQueries, rays: RaySet, eps: float) -> Callable[[], np.ndarray]:
    """Our kernel on rays, uploaded now: (R,) bool occluded, or (R,) int64 scene triangle or -1."""
    if rays.query == "any-hit":
        run = rq.occluded_query(rays.origins, rays.ends, eps, rays.first)
        return lambda: run().astype(bool)
    run = rq.closest_query(rays.origins, rays.ends)
    return lambda: run()[0]


def ray_throughput(scene: Scene, devices: list[Device], n_rays: int = 1 << 21,
                   vpl_count: int = 4096, repeats: int = 5, seed: int = 0, embree: bool = False,
                   sets: tuple[str, ...] = RAY_SETS, bvh=None, progress=None) -> dict:
    """Throughput of every device (and of Embree with embree=True) on the scene's ray sets.
    Returns {"scene", "triangles", "bvh_build_s", "bvh_nodes", "rows": [...]}, one row per ray
    set and device: M rays/s of the median run, and, with Embree, its M rays/s on all cores and on
    one thread, ours / Embree, and the fraction of rays where the two answers agree."""
    t0 = time.perf_counter()
    if bvh is None:
        bvh = build_bvh(scene.triangles)
    bvh_s = time.perf_counter() - t0
    say = progress or (lambda _msg: None)
    packed = PackedScene.pack(scene, bvh)
    dscenes = [packed.to_device(d) for d in devices]
    chosen = ray_sets(scene, dscenes[0], n_rays, vpl_count, seed, sets)
    eps = dscenes[0].eps
    peer = EmbreePeer(scene.triangles, eps) if embree else None
    cores = os.cpu_count() or 1
    rows = []
    for rays in chosen:
        base = {"scene": scene.name, "rays": rays.name, "query": rays.query, "n_rays": len(rays.origins)}
        reference = None
        if peer is not None:
            e_med, e_times, reference = timed(peer.query(rays, cores), repeats)
            e1_med, _, _ = timed(peer.query(rays, 1), max(1, repeats // 2))
            base |= {"embree_mrays_per_s": len(rays.origins) / e_med / 1e6,
                     "embree_seconds": e_times, "embree_threads": cores,
                     "embree_1thread_mrays_per_s": len(rays.origins) / e1_med / 1e6}
        for device, dscene in zip(devices, dscenes):
            med, times, answer = timed(our_query(RayQueries(dscene), rays, eps), repeats)
            row = {**base, "device": device.name, "seconds": times,
                   "mrays_per_s": len(rays.origins) / med / 1e6}
            if rays.query == "any-hit":
                row["occluded_fraction"] = float(answer.mean())
            else:
                row["hit_fraction"] = float((answer >= 0).mean())
            if reference is not None:
                row["ours_over_embree"] = row["mrays_per_s"] / row["embree_mrays_per_s"]
                row["agreement"] = float((answer == reference).mean())
            rows.append(row)
            say(ray_row_sentence(row))
    return {"scene": scene.name, "triangles": int(len(scene.triangles)), "bvh_build_s": bvh_s,
            "bvh_nodes": int(len(bvh.nodes)), "bvh_sah_cost": sah_cost(bvh), "bvh_depth": bvh.depth,
            "repeats": repeats, "rows": rows}


REFERENCE_BINS = 64     # the reference build: this many bins at every node


def bvh_quality(name: str, triangles: np.ndarray) -> dict:
    """Build time and SAH cost of our BVH (bvh.py) and of the reference build with
    REFERENCE_BINS bins at every node, for the same triangles."""
    t0 = time.perf_counter()
    ours = build_bvh(triangles)
    t1 = time.perf_counter()
    ref = build_bvh(triangles, bins=REFERENCE_BINS, adaptive=False)
    t2 = time.perf_counter()
    return {"scene": name, "triangles": int(len(triangles)), "build_s": t1 - t0,
            "sah_cost": sah_cost(ours), "depth": ours.depth, "reference_bins": REFERENCE_BINS,
            "reference_build_s": t2 - t1, "reference_sah_cost": sah_cost(ref)}


def ray_row_sentence(row: dict) -> str:
    text = (f"{row['scene']} {row['rays']} {row['query']} on {row['device']}: "
            f"{row['mrays_per_s']:.2f} M rays/s ({row['n_rays']} rays)")
    if "embree_mrays_per_s" in row:
        text += (f"; Embree {row['embree_mrays_per_s']:.2f} on {row['embree_threads']} threads "
                 f"({row['embree_1thread_mrays_per_s']:.2f} on one): ours / Embree "
                 f"{row['ours_over_embree']:.2f}, answers agree on {100 * row['agreement']:.3f}%")
    return text
