"""The measurements of docs/wspd-tiles.md's "check inside a node": per scene, one VPL set and BVH
for every run, brute force as the reference, Lightcuts and wspd-tiles (at each --check-spacing
given, and without shared visibility) swept over error 0.005-0.1; printed per scene and
variant: rel. RMSE and p99 at error 0.02 over Lightcuts' at 0.02, the median speed-up over
Lightcuts at equal rel. RMSE and at equal p99 (bench/analysis.equal_error_ratios, shading
seconds of single runs), rays per pixel. The records go to OUT.json.

python docs/wspd_tiles_check_measure.py RES VPLS SPACINGS OUT.json SCENE.toml ...
(e.g. 96 20000 0,16,8,4 /tmp/check.json scenes/family/family_05.toml: about 40 s per scene at
96x96 on 2 cores)."""
import sys, json, statistics
import numpy as np
from wspd_cl.device.opencl import Device, select_device
from wspd_cl.scene.loader import load_scene
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.tracing.packed_scene import DeviceScene
from wspd_cl.tracing.vpls import generate_vpls
from wspd_cl.methods import make_method
from wspd_cl.pipeline.render import render
from wspd_cl.base.settings import RenderSettings
from wspd_cl.images.metrics import compare_images
from wspd_cl.bench.analysis import equal_error_ratios

res, nv = int(sys.argv[1]), int(sys.argv[2])
spacings = [int(x) for x in sys.argv[3].split(",")]
out_path, scenes = sys.argv[4], sys.argv[5:]
dev = Device.open(select_device())
LC_ERR = (0.005, 0.01, 0.02, 0.05, 0.1)
TILE_ERR = (0.005, 0.01, 0.02, 0.05, 0.1)
records = []
for path in scenes:
    scene = load_scene(path)
    name = path.split("/")[-1].removesuffix(".toml")
    bvh = build_bvh(scene.triangles)
    vpls, _ = generate_vpls(dev, DeviceScene.upload(dev, scene, bvh), nv,
                            scene.settings.max_bounces, 0)
    st = RenderSettings(vpl_count=nv, max_bounces=scene.settings.max_bounces,
                        clamp=scene.settings.clamp, seed=0, resolution=(res, res))
    go = lambda m: render(scene, dev, m, st, vpls=vpls, bvh=bvh)
    ref = go(make_method("brute")).image
    def rec(method, label, knob, r):
        m = compare_images(ref, r.image)
        d = {"scene": name, "vpls": nv, "method": label, "knob": knob, "sweep": "knob",
             "render_s": r.stats["render_s"], "rel_rmse": m["relative_rmse"],
             "rel_err_p99": m["relative_error"]["p99"],
             "rays": r.stats["shadow_rays_per_pixel"]}
        records.append(d)
        print(json.dumps(d), flush=True)
    for e in LC_ERR:
        rec("lightcuts", "lightcuts", e, go(make_method("lightcuts", error=e)))
    for s in spacings:
        for e in TILE_ERR:
            rec("wspd-tiles", f"tiles-s{s}", e, go(make_method("wspd-tiles", error=e, check_spacing=s)))
    for e in (0.02,):
        rec("wspd-tiles", "tiles-noshare", e,
            go(make_method("wspd-tiles", error=e, shared_visibility=False)))
json.dump(records, open(out_path, "w"))
print("\nscene  variant  rmse/LC@0.02  p99/LC  speed-up@equal rmse (median)  @equal p99  rays")
for name in dict.fromkeys(r["scene"] for r in records):
    lc = next(r for r in records if r["scene"] == name and r["method"] == "lightcuts" and r["knob"] == 0.02)
    for label in [f"tiles-s{s}" for s in spacings] + ["tiles-noshare"]:
        t = next(r for r in records if r["scene"] == name and r["method"] == label and r["knob"] == 0.02)
        sub = [r for r in records if r["scene"] == name and r["method"] in ("lightcuts", label)]
        rr = [x["ratio"] for x in equal_error_ratios(sub, "lightcuts", label, "rel_rmse")]
        rp = [x["ratio"] for x in equal_error_ratios(sub, "lightcuts", label, "rel_err_p99")]
        med = lambda v: f"{statistics.median(v):.2f}" if v else "-"
        print(f"{name} {label} {t['rel_rmse']/lc['rel_rmse']:.2f} {t['rel_err_p99']/lc['rel_err_p99']:.2f} "
              f"{med(rr)} {med(rp)} {t['rays']:.0f} (LC {lc['rays']:.0f})")
