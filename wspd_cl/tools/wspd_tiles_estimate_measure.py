"""The estimate behind wspd-tiles' thresholds against the truth (docs/wspd-tiles.md): per scene
(96x96, 20,000 VPLs, one VPL set), the quantiles of the pixels' estimate L (the "estimate"
diagnostic) over brute force's luminance, where the squared error of wspd-tiles and of
Lightcuts sits (the top 1 % of pixels), their signed mean error, and L over the truth, rays
and clusters in wspd-tiles' worst pixels.

python docs/wspd_tiles_estimate_measure.py SCENE.toml ... (about 20 s per scene on 2 cores)."""
import sys
import numpy as np
from wspd_cl.device.opencl import Device, select_device
from wspd_cl.scene.loader import load_scene
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.tracing.packed_scene import DeviceScene
from wspd_cl.tracing.vpls import generate_vpls
from wspd_cl.methods import make_method
from wspd_cl.pipeline.render import render
from wspd_cl.base.settings import RenderSettings
from wspd_cl.base.arrays import LUMINANCE
dev = Device.open(select_device())
for path in sys.argv[1:]:
    scene = load_scene(path); bvh = build_bvh(scene.triangles)
    vpls, _ = generate_vpls(dev, DeviceScene.upload(dev, scene, bvh), 20000, scene.settings.max_bounces, 0)
    st = RenderSettings(vpl_count=20000, max_bounces=scene.settings.max_bounces, clamp=scene.settings.clamp, seed=0, resolution=(96, 96))
    go = lambda m: render(scene, dev, m, st, vpls=vpls, bvh=bvh)
    ref = go(make_method("brute")); t = go(make_method("wspd-tiles")); lc = go(make_method("lightcuts"))
    em = None
    lr = (ref.image @ LUMINANCE).ravel(); lt = (t.image @ LUMINANCE).ravel(); ll = (lc.image @ LUMINANCE).ravel()
    est = t.diagnostics["estimate"].ravel()
    hit = lr > 0
    ratio = est[hit] / lr[hit]
    print(path, "estimate/ref quantiles 1,10,50,90,99:", np.round(np.percentile(ratio, [1, 10, 50, 90, 99]), 3))
    # where does the squared error sit
    et, el = (t.image - ref.image), (lc.image - ref.image)
    se_t, se_l = (et ** 2).sum(-1).ravel(), (el ** 2).sum(-1).ravel()
    order = np.argsort(-se_t)
    top = order[: len(order) // 100]
    print("  tiles SE share of top 1% px:", se_t[top].sum() / se_t.sum(), " LC SE share of its top 1%:", np.sort(se_l)[::-1][: len(order)//100].sum() / se_l.sum())
    print("  total SE tiles/LC", se_t.sum() / se_l.sum(), " signed mean err tiles, LC (rel):", (lt - lr).sum() / lr.sum(), (ll - lr).sum() / lr.sum())
    print("  est/ref at top-1% px quantiles 10,50,90:", np.round(np.percentile(est[top] / np.maximum(lr[top], 1e-30), [10, 50, 90]), 3),
          " rays there tiles/LC:", t.rays.ravel()[top].mean(), lc.rays.ravel()[top].mean(), " clusters tiles/LC:", t.clusters.ravel()[top].mean(), lc.clusters.ravel()[top].mean())
