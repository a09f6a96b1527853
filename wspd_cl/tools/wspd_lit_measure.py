"""Two measurements of docs/wspd-lit.md, printed as markdown tables:

1. the normal-cone widths of the clusters pixels use on lamp_city (wspd-lit, lightcuts, wspd);
2. what the estimate's error costs: wspd-lit with its coarse-cut estimate against wspd-lit given
   the brute-force value of each pixel as its estimate, on the bundled scenes.

Same VPLs, BVH, clamp and device for every method (the bench's shared inputs), PoCL by default
($WSPD_CL_DEVICE picks another). About 5 minutes on 2 cores with the bench's references cached
(python docs/wspd_lit_measure.py [RESOLUTION] [--estimate-only]; resolution 128 by default,
as the bench's)."""
import statistics
import sys

import numpy as np

from wspd_cl.base.arrays import LUMINANCE
from wspd_cl.images.cache import ReferenceCache
from wspd_cl.bench.shared import shared_inputs
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.device.opencl import Device, select_device
from wspd_cl.structures.octree_arrays import list_clusters
from wspd_cl.methods import make_method
from wspd_cl.methods.lightcuts import Lightcuts
from wspd_cl.methods.wspd_lit import WspdLit
from wspd_cl.images.metrics import relative_error_map, relative_rmse
from wspd_cl.pipeline.render import primary_gbuffer, render
from wspd_cl.tracing.packed_scene import DeviceScene
from wspd_cl.scene.loader import load_scene

RES = int(next((a for a in sys.argv[1:] if a.isdigit()), 128))
N = 100_000
ERRORS = (0.01, 0.02, 0.05)


def inputs(dev, name):
    scene = load_scene(f"scenes/{name}.toml")
    common = shared_inputs(dev, scene, build_bvh(scene.triangles), N, (RES, RES))
    cache = ReferenceCache(ReferenceCache.default_folder())
    key = cache.key(scene, common["vpls"], common["resolution"], common["clamp"], dev)
    hit = cache.load(key)
    ref = hit[0] if hit else render(scene, dev, make_method("brute"), **common).image
    return scene, common, ref


def percentiles(angles_deg, weights):
    order = np.argsort(angles_deg)
    cum = np.cumsum(weights[order]) / weights.sum()
    return [angles_deg[order][np.searchsorted(cum, q)] for q in (0.5, 0.9, 0.99)]


def cone_widths(dev):
    scene, common, ref = inputs(dev, "lamp_city")
    g = primary_gbuffer(dev, DeviceScene.upload(dev, scene, common["bvh"]), scene, RES, RES)
    pix = np.flatnonzero(g.hit)[::7]                      # a spread subset of the pixels
    rows = []
    lit = WspdLit(record_cuts=4000)
    r = render(scene, dev, lit, **common)
    cuts = [c[:e] for c, e in zip(r.diagnostics["cut_nodes"][pix], r.diagnostics["cut_entries"][pix])]
    nodes = np.concatenate([c[c >= 0] for c in cuts])
    tree = r.structure.tree
    nodes = nodes[~tree.exact[nodes]]
    rows.append(("wspd-lit (error 0.02)", np.degrees(tree.cone_angle[nodes]),
                 tree.luminance[nodes]))
    lc = Lightcuts(record_cuts=1000)
    r = render(scene, dev, lc, **common)
    t = r.structure.tree
    nodes = np.concatenate([r.diagnostics["cut_nodes"][i, :r.clusters.ravel()[i]] for i in pix])
    nodes = nodes[t.left[nodes] >= 0]
    rows.append(("lightcuts (error 0.02)", np.degrees(t.cone_angle[nodes]), t.luminance[nodes]))
    w = make_method("wspd")
    built = render(scene, dev, w, **common).structure
    lists = list_clusters(dev, built.to_device(dev), g.pos[pix, :3], w.eps, cut=False)
    nodes = np.concatenate(lists)
    t = built.tree
    nodes = nodes[~t.is_leaf[nodes]]
    cone = np.where(t.cone_cos[nodes] <= -1, 180.0, np.degrees(np.arccos(t.cone_cos[nodes])))
    rows.append(("wspd (eps 0.5)", cone, t.luminance[nodes]))
    print(f"\nNormal-cone half-angles of the clusters (not single VPLs) pixels use, lamp_city, "
          f"{N} VPLs, every 7th lit pixel of {RES}x{RES} (degrees; 180: the normals span more "
          "than a half-space):\n")
    print("| method | clusters | median | p90 | p99 | > 90° | luminance-weighted median | p90 |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for name, a, lum in rows:
        p = np.percentile(a, [50, 90, 99])
        pw = percentiles(a, np.maximum(lum, 1e-30))
        print(f"| {name} | {len(a)} | {p[0]:.1f} | {p[1]:.1f} | {p[2]:.1f} | "
              f"{100 * (a > 90).mean():.1f} % | {pw[0]:.1f} | {pw[1]:.1f} |")


def estimate_cost(dev):
    print(f"\nThe estimate's cost: wspd-lit with its coarse-cut estimate against the brute-force "
          f"value as the estimate (median render s of 3, rel. RMSE, p99, rays/pixel), {N} VPLs, "
          f"{RES}x{RES}:\n")
    print("| scene | error | coarse estimate | exact estimate | estimate / exact, median (p5–p95) |")
    print("| --- | ---: | --- | --- | --- |")
    for name in ("cornell_box", "sphere_hall", "lamp_city"):
        scene, common, ref = inputs(dev, name)
        g = primary_gbuffer(dev, DeviceScene.upload(dev, scene, common["bvh"]), scene, RES, RES)
        reflected = ref.reshape(-1, 3) - g.emission[:, :3]      # the estimate excludes emission
        lum = np.maximum(reflected @ LUMINANCE, 0).astype(np.float32)
        for error in ERRORS:
            cells = []
            for k, method in enumerate((WspdLit(error=error),
                                        WspdLit(error=error, given_estimate=lum))):
                runs = [render(scene, dev, method, **common) for _ in range(3)]
                im = runs[0].image
                cells.append(f"{statistics.median(r.stats['render_s'] for r in runs):.2f} s, "
                             f"{relative_rmse(im, ref):.4f}, "
                             f"{np.percentile(relative_error_map(im, ref), 99):.4f}, "
                             f"{runs[0].stats['shadow_rays_per_pixel']:.0f}")
                if k == 0:
                    est = runs[0].diagnostics["estimate"]
            hit = lum > 0
            q = np.percentile(est[hit] / lum[hit], [5, 50, 95])
            print(f"| {name} | {error:g} | {cells[0]} | {cells[1]} | {q[1]:.2f} ({q[0]:.2f}–{q[2]:.2f}) |")


if __name__ == "__main__":
    device = Device.open(select_device(None))
    if "--estimate-only" not in sys.argv:
        cone_widths(device)
    estimate_cost(device)
