"""Build figures of the clustering structures (`wspd-cl bench-build`): build time, peak memory and
size of the octree + WSPD (against the number of VPLs and epsilon) and of the light tree, and the
light-tree heuristic against the exact greedy build. Writes a markdown report and a JSON file of
every measurement. Speed against accuracy of the methods is `wspd-cl bench` (runner.py)."""
from __future__ import annotations

import platform
import time
import tracemalloc
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..base.settings import RenderSettings
from ..structures.bvh import build_bvh
from ..device.opencl import Device
from ..structures.light_trees_on_device import (build_light_tree_on_device, build_lit_tree_on_device,
                                             prepare_tree_build)
from ..tracing.packed_scene import upload_scene
from ..tracing.scene_setup import set_up_scene
from ..structures.lightcuts_tree import build_light_tree
from ..structures.wspd_lit_tree import build_lit_tree
from ..methods import make_method
from ..methods.base import TREE_BUILDS
from ..images.metrics import relative_error_map, relative_rmse
from ..structures.octree import build_octree
from ..pipeline.render import render
from ..scene.loader import Scene
from ..structures.wspd_pairs import wspd_pairs
from .report import json_text, markdown_table
from .shared import shared_inputs


# The scenes of the device-against-numpy tree quality table (scenes/): the bundled ones and the
# stress cases of degenerate VPL sets.
DEVICE_QUALITY_SCENES = ("cornell_box", "sphere_hall", "lamp_city", "stress/one_vpl",
                         "stress/coincident_vpls", "stress/colinear_vpls", "stress/coplanar_vpls",
                         "stress/extreme_intensities")


def build_figures(scene: Scene, device: Device, sizes, eps_list, progress=print):
    """Octree and WSPD build seconds, peak traced memory and pairs per VPL for each size and eps,
    and the light tree's and the lit tree's build seconds for each size, built by numpy and on
    device (numpy peak memory beside them), on VPL sets of the scene (the first n of one set of
    max(sizes)). Returns (wspd rows, tree rows)."""
    setup = set_up_scene(scene, device, replace(scene.settings, vpl_count=max(sizes), seed=0))
    vpls, device = setup.vpls, setup.dscene.device
    prepare_tree_build(device)
    rows, tree_rows = [], []
    for n in sizes:
        pos, inten, nrm = (a[:n, :3] for a in (vpls.position, vpls.intensity, vpls.normal))
        tree_rows.append(_tree_row(scene, device, pos, inten, nrm))
        r = tree_rows[-1]
        progress(f"build {scene.name} n={n}: light tree numpy {r['light_numpy_s']:.2f} s, "
                 f"device {r['light_device_s']:.2f} s; lit tree numpy {r['lit_numpy_s']:.2f} s, "
                 f"device {r['lit_device_s']:.2f} s")
        t0 = time.perf_counter()
        tree = build_octree(pos, inten, nrm)
        octree_s = time.perf_counter() - t0
        octree_peak = _peak_bytes(build_octree, pos, inten, nrm)
        for eps in eps_list:
            t0 = time.perf_counter()
            w = wspd_pairs(tree, eps)
            wspd_s = time.perf_counter() - t0
            rows.append({"scene": scene.name, "vpls": n, "eps": eps, "octree_nodes": len(tree),
                         "octree_build_s": octree_s, "octree_peak_bytes": octree_peak,
                         "wspd_build_s": wspd_s, "wspd_peak_bytes": _peak_bytes(wspd_pairs, tree, eps),
                         "wspd_pairs": int(len(w.pairs)), "pairs_per_vpl": len(w.pairs) / n,
                         "octree_bytes": int(tree.nbytes), "wspd_bytes": int(w.nbytes)})
            progress(f"build {scene.name} n={n} eps={eps}: octree {octree_s:.2f} s, "
                     f"wspd {wspd_s:.2f} s, {len(w.pairs) / n:.1f} pairs/VPL")
            del w
    return rows, tree_rows


def _tree_row(scene: Scene, device: Device, pos, inten, nrm) -> dict:
    """The light tree's and the lit tree's builds over one VPL set, by numpy and on device:
    wall-clock seconds (device: the whole call, read-back included; kernel seconds beside),
    merge rounds, numpy peak memory (traced in a separate run) and the tree's bytes."""
    n = len(pos)
    row = {"scene": scene.name, "vpls": n}
    t0 = time.perf_counter()
    light = build_light_tree(pos, inten, nrm)
    row["light_numpy_s"] = time.perf_counter() - t0
    row["light_tree_nodes"], row["light_tree_bytes"] = len(light), int(light.nbytes)
    row["light_numpy_peak_bytes"] = _peak_bytes(build_light_tree, pos, inten, nrm)
    del light
    _, times = build_light_tree_on_device(device, pos, inten, nrm)
    row.update(light_device_s=times.wall, light_device_kernel_s=times.kernels,
               light_rounds=times.rounds)
    t0 = time.perf_counter()
    build_lit_tree(pos, inten, nrm)
    row["lit_numpy_s"] = time.perf_counter() - t0
    _, times = build_lit_tree_on_device(device, pos, inten, nrm)
    row.update(lit_device_s=times.wall, lit_device_kernel_s=times.kernels,
               lit_rounds=times.rounds)
    return row


def pixel_tree_figures(scene: Scene, device: Device, resolutions, repeats: int = 3,
                       progress=print) -> list[dict]:
    """wspd-tiles' pixel trees of a whole image (tile TILE) built by numpy (the tree and the
    kernel arrays in slot order, as a launch uploaded them) and by the device kernel
    (kernels/pixel_tree.cl: its seconds, and the wall-clock seconds of the host's tile table,
    the allocations and the kernel), the median of repeats after a warm-up, per resolution."""
    import statistics

    from ..device.opencl import event_seconds
    from ..structures.pixel_tree_kernels import (TREE_ARRAYS, enqueue_pixel_trees, launch_tiles,
                                                 tree_rows)
    from ..tracing.gbuffer import primary_gbuffer
    from ..structures.pixel_tree import TILE, build_pixel_tree, pixel_tree_arrays, tile_count
    dscene = upload_scene(device, scene, build_bvh(scene.triangles))
    device = dscene.device
    rows = []
    for w, h in resolutions:
        g = primary_gbuffer(dscene, RenderSettings(resolution=(w, h)))
        g_arrays, k = g.upload(device), tile_count(w, h, TILE)
        runs = {"numpy_s": [], "device_kernel_s": [], "device_s": []}
        for rep in range(repeats + 1):
            t0 = time.perf_counter()
            pt = build_pixel_tree(g.pos, g.normal, g.albedo, w, h, TILE, tiles=(0, k))
            pixel_tree_arrays(pt)
            [a[pt.order] for a in (g.pos, g.normal, g.albedo)]    # the slot-order gathers
            t1 = time.perf_counter()
            table = launch_tiles(g.hit, w, h, TILE, 0, k)
            n = tree_rows(table)
            out = {name: device.upload(table) if kind == "tile" else device.array(dt, n[kind], row)
                   for name, (kind, dt, row) in TREE_ARRAYS.items()}
            ev = enqueue_pixel_trees(device, g_arrays, w, h, TILE, 0, k, out)
            ev.wait()
            t2 = time.perf_counter()
            if rep:                                   # the first run warms up
                runs["numpy_s"].append(t1 - t0)
                runs["device_kernel_s"].append(event_seconds([ev]))
                runs["device_s"].append(t2 - t1)
        rows.append({"scene": scene.name, "resolution": f"{w}x{h}", "tiles": k,
                     "nodes": int(len(pt)), **{key: statistics.median(v) for key, v in runs.items()}})
        progress(f"pixel trees {w}x{h}: numpy {rows[-1]['numpy_s']:.3f} s, device "
                 f"{rows[-1]['device_s']:.3f} s")
    return rows


def device_tree_quality(scenes, device: Device, n_vpls: int, resolution, progress=print,
                        methods=("lightcuts", "wspd-lit", "wspd-tiles")) -> list[dict]:
    """The device-built trees against the numpy ones: per scene (n_vpls VPLs, or the scene's own
    count where it sets fewer) and method at its defaults, shadow rays and clusters per pixel and
    the error against brute force on one VPL set, for each build."""
    rows = []
    for scene in scenes:
        n = min(n_vpls, scene.settings.vpl_count)
        common, ref = _reference(scene, device, n, resolution)
        for name in methods:
            for build in TREE_BUILDS:
                r = render(scene, device, make_method(name, seed=scene.settings.seed,
                                                      tree_build=build), **common)
                rows.append({"scene": scene.name, "vpls": n, "method": name, "build": build,
                             "structure_build_s": r.stats["structure_build_s"],
                             "shadow_rays_per_pixel": r.stats["shadow_rays_per_pixel"],
                             "clusters_mean": r.stats["clusters_per_pixel"]["mean"],
                             "rel_rmse": relative_rmse(r.image, ref.image),
                             "rel_err_p99": float(np.percentile(
                                 relative_error_map(r.image, ref.image), 99))})
                progress(f"tree quality {scene.name} {name} {build}: "
                         f"{rows[-1]['shadow_rays_per_pixel']:.1f} rays/px, "
                         f"rel. RMSE {rows[-1]['rel_rmse']:.4f}")
    return rows


def _peak_bytes(fn, *args) -> int:
    """Peak memory traced while fn(*args) runs (a separate run: tracing slows numpy down)."""
    tracemalloc.start()
    try:
        fn(*args)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def _reference(scene: Scene, device: Device, n_vpls: int, resolution):
    """The render arguments every method shares (one VPL set, one BVH, the scene's clamp) and
    the brute-force render on them."""
    common = shared_inputs(device, scene, build_bvh(scene.triangles), n_vpls, resolution)
    return common, render(scene, device, make_method("brute"), **common)


def tree_quality(scene: Scene, device: Device, n_vpls: int = 2000, resolution=(32, 32),
                 windows=(2, 8, 32), error: float = 0.02, progress=print) -> list[dict]:
    """The light-tree heuristic against the exact greedy agglomeration: build seconds, mean cut
    size and relative RMSE of lightcuts at `error` on one VPL set."""
    from functools import partial

    from ..structures.lightcuts_tree import build_light_tree_greedy
    from ..methods.lightcuts import Lightcuts
    common, ref = _reference(scene, device, n_vpls, resolution)
    builders = [(f"locally ordered, window {w}", partial(build_light_tree, window=w)) for w in windows]
    builders.append(("exact greedy", build_light_tree_greedy))
    rows = []
    for name, builder in builders:
        r = render(scene, device, Lightcuts(error, n_vpls, tree_builder=builder), **common)
        rows.append({"scene": scene.name, "vpls": n_vpls, "builder": name, "error": error,
                     "light_tree_build_s": r.stats["structure_build_s"],
                     "cut_mean": r.stats["clusters_per_pixel"]["mean"],
                     "cut_p95": r.stats["clusters_per_pixel"]["p95"],
                     "shadow_rays_per_pixel": r.stats["shadow_rays_per_pixel"],
                     "rel_rmse": relative_rmse(r.image, ref.image)})
        progress(f"tree quality {name}: cut {rows[-1]['cut_mean']:.0f}, "
                 f"build {rows[-1]['light_tree_build_s']:.2f} s")
    return rows


def markdown(build_rows, tree_rows, quality_rows, device_quality_rows, pixel_rows,
             device: Device, command: str) -> str:
    """The report's markdown: the rows of build_figures, tree_quality, device_tree_quality and
    pixel_tree_figures as tables (sizes in MiB); command: the command line that measured them."""
    mib = 2 ** 20
    lines = ["# Build figures of the clustering structures", "",
             f"Measured with `{command}` on {time.strftime('%Y-%m-%d')}: {device.name}, "
             f"{platform.processor() or platform.machine()}, Python {platform.python_version()}. "
             "Build times are single runs over the first n VPLs of one VPL set of the scene, by "
             "numpy on the host or by OpenCL kernels on the device (wall-clock seconds of the "
             "whole call, read-back of the tree included; the kernels' own seconds beside); "
             "numpy peak memory is traced (tracemalloc) in a separate run. The tree-quality rows "
             "render on one VPL set against its brute-force image. Speed against accuracy of "
             "the methods: [results.md](results.md) (`wspd-cl bench`).", "",
             "## Light tree and lit tree: device against numpy", ""]
    lines += markdown_table(
        ["scene", "VPLs", "light tree numpy s", "device s (kernels)", "×", "lit tree numpy s",
         "device s (kernels)", "×", "numpy peak MiB", "tree MiB"],
        [[r["scene"], r["vpls"], f"{r['light_numpy_s']:.2f}",
          f"{r['light_device_s']:.2f} ({r['light_device_kernel_s']:.2f})",
          f"{r['light_numpy_s'] / r['light_device_s']:.1f}", f"{r['lit_numpy_s']:.2f}",
          f"{r['lit_device_s']:.2f} ({r['lit_device_kernel_s']:.2f})",
          f"{r['lit_numpy_s'] / r['lit_device_s']:.1f}",
          f"{r['light_numpy_peak_bytes'] / mib:.0f}", f"{r['light_tree_bytes'] / mib:.0f}"]
         for r in tree_rows])
    lines += ["", "## Pixel trees of a whole image (wspd-tiles, tile 8): device against numpy", "",
              "Median of 3 after a warm-up. numpy: the tree and the kernel arrays in slot order, "
              "as a launch built them before; device: the host's table of tile offsets, the "
              "allocations and the kernel (its own seconds beside).", ""]
    lines += markdown_table(
        ["scene", "resolution", "tiles", "nodes", "numpy s", "device s (kernel)", "×"],
        [[r["scene"], r["resolution"], r["tiles"], r["nodes"], f"{r['numpy_s']:.3f}",
          f"{r['device_s']:.3f} ({r['device_kernel_s']:.3f})",
          f"{r['numpy_s'] / r['device_s']:.1f}"] for r in pixel_rows])
    lines += ["", "## Tree quality: device-built trees against numpy-built ones", "",
              "Each method at its defaults on one VPL set, the trees built both ways; the "
              "representatives differ (each build draws its own from the seed), so rays and "
              "errors differ by about what another seed gives.", ""]
    lines += markdown_table(
        ["scene", "VPLs", "method", "build", "rays/pixel", "clusters/pixel", "rel. RMSE",
         "p99 rel. error"],
        [[r["scene"], r["vpls"], r["method"], r["build"], f"{r['shadow_rays_per_pixel']:.1f}",
          f"{r['clusters_mean']:.1f}", f"{r['rel_rmse']:.4f}", f"{r['rel_err_p99']:.4f}"]
         for r in device_quality_rows])
    lines += ["", "## Octree + WSPD build (numpy, host)", ""]
    lines += markdown_table(["scene", "VPLs", "eps", "octree s", "WSPD s", "pairs/VPL",
                     "peak MiB (octree / WSPD)", "structure MiB"],
                    [[r["scene"], r["vpls"], r["eps"], f"{r['octree_build_s']:.2f}",
                      f"{r['wspd_build_s']:.2f}", f"{r['pairs_per_vpl']:.1f}",
                      f"{r['octree_peak_bytes'] / mib:.0f} / {r['wspd_peak_bytes'] / mib:.0f}",
                      f"{(r['octree_bytes'] + r['wspd_bytes']) / mib:.0f}"] for r in build_rows])
    lines += ["", "## Light tree: the numpy heuristic against the exact greedy build", ""]
    lines += markdown_table(["scene", "VPLs", "builder", "build s", "cut mean / p95 (error 0.02)",
                     "rays/pixel", "rel. RMSE"],
                    [[r["scene"], r["vpls"], r["builder"], f"{r['light_tree_build_s']:.2f}",
                      f"{r['cut_mean']:.0f} / {r['cut_p95']:.0f}", f"{r['shadow_rays_per_pixel']:.0f}",
                      f"{r['rel_rmse']:.4f}"] for r in quality_rows])
    return "\n".join(lines) + "\n"


def write_report(path: Path, json_path: Path, build_rows, tree_rows, quality_rows,
                 device_quality_rows, pixel_rows, device, command) -> None:
    """The report (path, markdown) and every row as JSON (json_path), renamed into place
    together."""
    from ..images.files import atomic_outputs
    with atomic_outputs(path, json_path) as (t_md, t_json):
        t_md.write_text(markdown(build_rows, tree_rows, quality_rows, device_quality_rows,
                                 pixel_rows, device, command))
        t_json.write_text(json_text({"build": build_rows, "trees": tree_rows,
                                     "light_tree_quality": quality_rows,
                                     "device_tree_quality": device_quality_rows,
                                     "pixel_trees": pixel_rows}))
