"""Every wspd-cl kernel once, on tiny inputs: the workload of the oclgrind validation test.

`python tests/kernel_tour.py OUT.npz` runs it on the default device and writes the outputs;
under `oclgrind --data-races --log LOG python tests/kernel_tour.py OUT.npz` the only device is
oclgrind's simulator, which checks every memory access and reports data races into LOG.
tests/test_oclgrind.py compares those outputs with the same tour on PoCL."""
from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from wspd_cl.base.settings import RenderSettings  # noqa: E402
from wspd_cl.base.arrays import padded4  # noqa: E402
from wspd_cl.structures.bvh import build_bvh  # noqa: E402
from wspd_cl.device.opencl import Device, select_device  # noqa: E402
from wspd_cl.structures.octree_arrays import list_clusters, octree_structure_arrays  # noqa: E402
from wspd_cl.tracing.packed_scene import upload_scene  # noqa: E402
from wspd_cl.tracing.gbuffer import primary_gbuffer  # noqa: E402
from wspd_cl.methods import METHOD_NAMES, METHODS, make_method  # noqa: E402
from wspd_cl.structures.octree import build_octree  # noqa: E402
from wspd_cl.structures.pixel_tree import build_pixel_tree, pixel_tree_arrays  # noqa: E402
from wspd_cl.tracing.ray_queries import RayQueries  # noqa: E402
from wspd_cl.pipeline.render import render  # noqa: E402
from wspd_cl.scene.loader import load_scene  # noqa: E402
from wspd_cl.tracing.vpls import generate_vpls  # noqa: E402
from wspd_cl.structures.wspd_pairs import wspd_pairs  # noqa: E402

# (scene file, VPLs, resolution): the Cornell box in two pixel batches (256, the smallest batch,
# and a partial one of 24: the batch offsets are exercised), zero-area / needle triangles, and
# mirrors, glass and a cut-out (kernels/include/surface.h; the -DWSPD_CL_CUTOUTS build). The trees that
# kernels build (light tree, lit tree, pixel trees: ploc.cl, lit_build.cl, pixel_tree.cl and
# pyopencl's scans and sorts) are built on the device in the first case only and by the numpy
# builders in the others: under oclgrind they took half the tour's three minutes, and the other
# cases are there for the BVH and surface paths
DEVICE_TREE_CASE = "cornell"
CASES = {"cornell": ("scenes/cornell_box.toml", 48, (20, 14)),
         "degenerate": ("scenes/stress/degenerate_triangles.toml", 24, (8, 8)),
         "specular": ("scenes/stress/specular_cutout.toml", 24, (8, 8))}
QUERIES = 24


def tile_estimates(device: Device, lit_arrays: dict, g, order: np.ndarray, tiles: np.ndarray,
                   cols: int, rows: int, dmin2: float) -> np.ndarray:
    """wspd_tiles.cl tile_estimates: U per slot of the tiles ((k, 4) int32: root, first slot,
    hit slots, slots) over the G-buffer g's gather points in slot order (order: (n,) int32 the
    gather point of each slot), sharing over cols x rows gather points per pixel."""
    out = device.array(np.float32, len(order))
    device.programs.kernel("wspd_tiles.cl", "tile_estimates")(
        device.queue, (len(tiles),), n_tiles=len(tiles), tiles=device.upload(tiles),
        order=device.upload(order),
        **{k: device.upload(np.ascontiguousarray(a[order]))
           for k, a in (("s_pos", g.pos), ("s_normal", g.normal), ("s_albedo", g.albedo))},
        grid_width=g.width, gather_cols=cols, gather_rows=rows,
        **{k: device.upload(np.ascontiguousarray(lit_arrays[k]))
           for k in ("vpl_pos", "vpl_normal", "lit_nodes", "top")},
        top_size=len(lit_arrays["top"]), dmin2=dmin2, u=out).wait()
    return device.read(out)


def tour(base: Device) -> dict[str, np.ndarray]:
    """Run every kernel; returns its outputs by name (images (h, w, 3) float32, counts, ...) and,
    under "kernels", the names of the kernels it fetched from device.programs."""
    out: dict[str, np.ndarray] = {}
    used: set[str] = set()
    tracked = set()

    def track(dev: Device) -> Device:       # the kernels fetched from dev.programs, by name
        if id(dev.programs) not in tracked:
            tracked.add(id(dev.programs))
            fetch = dev.programs.kernel

            def kernel(filename, name):
                used.add(name)
                return fetch(filename, name)
            dev.programs.kernel = kernel
        return dev
    rng = np.random.default_rng(0)
    for case, (path, n_vpls, res) in CASES.items():
        with warnings.catch_warnings():   # the degenerate case's zero-area triangles are dropped
            warnings.simplefilter("ignore", UserWarning)
            scene = load_scene(ROOT / path)
        bvh = build_bvh(scene.triangles)
        dscene = upload_scene(base, scene, bvh)
        device = track(dscene.device)                  # the cut-out case: its builds
        vpls, _ = generate_vpls(dscene, RenderSettings(vpl_count=n_vpls, max_bounces=2,
                                                       seed=0))                   # vpl.cl
        out[f"{case}/vpl_position"] = vpls.position
        trees = {} if case == DEVICE_TREE_CASE else {"tree_build": "numpy"}

        def method_of(name, **params):
            return make_method(name, **params, **{k: v for k, v in trees.items()
                                                  if k in METHODS[name].params})
        for name in METHOD_NAMES:                                        # primary.cl, shading
            method = method_of(name, **({"max_cut": 16} if "max_cut" in METHODS[name].params
                                        else {}))
            r = render(scene, device, method,
                       RenderSettings(vpl_count=n_vpls, max_bounces=2, clamp=0.01, seed=0,
                                      resolution=res),
                       vpls=vpls, bvh=bvh, ray_budget=1)       # the smallest batches
            out[f"{case}/{name}/image"], out[f"{case}/{name}/clusters"] = r.image, r.clusters
            out[f"{case}/{name}/batches"] = np.array(r.stats["devices"][0]["batches"])

        lo, hi = scene.bounds
        points = lo + rng.random((QUERIES, 3)) * (hi - lo)
        pos = vpls.position[:, :3].astype(np.float64)
        tree = build_octree(pos, vpls.intensity[:, :3])
        for cut in (False, True):                                                # wspd_list.cl
            arrays = octree_structure_arrays(tree, None if cut else wspd_pairs(tree, 0.5), vpls)
            lists = list_clusters(device, {k: device.upload(a) for k, a in arrays.items()},
                                  points, 0.5, cut, capacity=4)                 # and regrow
            table = np.full((QUERIES, max(map(len, lists))), -1, np.int32)
            for i, c in enumerate(lists):
                table[i, :len(c)] = np.sort(c)
            out[f"{case}/clusters_cut{int(cut)}"] = table

        lt = method_of("lightcuts").build(vpls, device)                             # node_bounds
        arrays = lt.arrays
        normals = rng.normal(size=(QUERIES, 3))
        nodes = rng.integers(0, len(lt.tree), QUERIES).astype(np.int32)
        bound = device.array(np.float32, QUERIES)
        device.programs.kernel("lightcuts.cl", "node_bounds")(
            device.queue, (QUERIES,), points=device.upload(padded4(points)),
            normals=device.upload(padded4(normals / np.linalg.norm(normals, axis=1,
                                                                      keepdims=True))),
            node_ids=device.upload(nodes), n=QUERIES,
            **{k: device.upload(arrays[k]) for k in ("lt_lo", "lt_hi", "lt_cone")},
            dmin2=1e-4 * scene.diagonal ** 2, out=bound)
        out[f"{case}/node_bounds"] = device.read(bound)

        lit = method_of("wspd-tiles").build(vpls, device)                          # tile_pair_bounds
        g = primary_gbuffer(dscene, RenderSettings(resolution=res))
        pixel_tree = build_pixel_tree(g.pos, g.normal, g.albedo, *res)
        roots = pixel_tree.tile_root              # whole tiles: the same pixels on any device
        roots = roots[roots >= 0]
        pairs = np.c_[roots[rng.integers(0, len(roots), QUERIES)],
                      rng.integers(0, len(lit.tree), QUERIES)].astype(np.int32)
        pair_bound = device.array(np.float32, QUERIES)
        device.programs.kernel("wspd_tiles.cl", "tile_pair_bounds")(
            device.queue, (QUERIES,), pairs=device.upload(pairs), n=QUERIES,
            pix_nodes=device.upload(pixel_tree_arrays(pixel_tree)["pix_nodes"]),
            lit_nodes=device.upload(lit.arrays["lit_nodes"]),
            dmin2=1e-4 * scene.diagonal ** 2, out=pair_bound)
        out[f"{case}/pair_bounds"] = device.read(pair_bound)
        g4 = primary_gbuffer(dscene, RenderSettings(resolution=res, spp=4))      # tile_estimates
        hit = np.flatnonzero(g4.hit)                     # one tile: at most 16 x 16 points
        hit = hit[(hit % g4.width < 16) & (hit // g4.width < 16)].astype(np.int32)
        out[f"{case}/tile_estimates"] = tile_estimates(
            device, lit.arrays, g4, hit, np.array([[0, 0, len(hit), len(hit)]], np.int32), 2, 2,
            1e-4 * scene.diagonal ** 2)

        rays = RayQueries(dscene)                                                # trace.cl
        dirs = rng.normal(size=(QUERIES, 3))
        hit, t = rays.closest(points, dirs / np.linalg.norm(dirs, axis=1, keepdims=True))
        out[f"{case}/closest_hit"], out[f"{case}/closest_t"] = hit, t
        out[f"{case}/occluded"] = rays.occluded(points, pos[rng.integers(0, len(pos), QUERIES)],
                                              1e-4 * scene.diagonal)
    out["kernels"] = np.array(sorted(used))
    return out


if __name__ == "__main__":
    device = Device.open(select_device(None))
    result = tour(device)
    result["device"] = np.array(device.name)
    np.savez(sys.argv[1], **result)
