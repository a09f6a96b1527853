"""Gather points (docs/wspd-tiles.md, "Many gather points"): per scene one VPL set and BVH,
brute force at 1 and at SPP gather points per pixel, and for seeds 0..S-1 and --error 0.01,
0.02, 0.04 Lightcuts and wspd-tiles at both; printed per scene: each method's cost at SPP over
its cost at 1 spp (median shading seconds at 0.02), and wspd-tiles' median speed-up over
Lightcuts at equal rel. RMSE (bench/analysis.equal_error_ratios over the seed-averaged fronts)
at 1 spp and at SPP. Records to OUT.json.

python docs/wspd_tiles_spp_measure.py RES VPLS SPP SEEDS OUT.json SCENE.toml ...
(48 20000 16 2: about 3 minutes per scene on 2 cores)."""
import json, statistics, sys
from wspd_cl.bench.analysis import equal_error_ratios
from wspd_cl.device.opencl import Device, select_device
from wspd_cl.images.metrics import compare_images
from wspd_cl.methods import make_method
from measure_scene import measured_scene, seed_averaged_fronts
dev = Device.open(select_device())
res, N, SPP, S, out = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
KNOBS = (0.01, 0.02, 0.04)
recs = []
for path in sys.argv[6:]:
    name, render_at = measured_scene(dev, path, N, res)
    for spp in (1, SPP):
        go = lambda m: render_at(m, spp=spp)
        ref = go(make_method("brute")).image
        for seed in range(S):
            for e in KNOBS:
                for label, meth in (("LC", "lightcuts"), ("tiles", "wspd-tiles")):
                    r = go(make_method(meth, seed=seed, error=e))
                    c = compare_images(ref, r.image)
                    recs.append({"scene": name, "spp": spp, "seed": seed, "knob": e, "method": label,
                                 "rmse": c["relative_rmse"], "p99": c["relative_error"]["p99"],
                                 "s": r.stats["render_s"]})
    json.dump(recs, open(out, "w"))
    sub = [r for r in recs if r["scene"] == name]
    med = lambda spp, meth: statistics.median(r["s"] for r in sub if r["spp"] == spp and r["method"] == meth and r["knob"] == 0.02)
    speed = {}
    for spp in (1, SPP):
        agg = seed_averaged_fronts([r for r in sub if r["spp"] == spp], N)
        q = equal_error_ratios(agg, "LC", "tiles", "rel_rmse")
        speed[spp] = statistics.median(x["ratio"] for x in q) if q else float("nan")
    print(f"{name}: {SPP} spp / 1 spp cost: tiles {med(SPP, 'tiles') / med(1, 'tiles'):.2f}x, LC "
          f"{med(SPP, 'LC') / med(1, 'LC'):.2f}x; speed-up over LC at equal rel. RMSE: 1 spp "
          f"{speed[1]:.2f}x, {SPP} spp {speed[SPP]:.2f}x", flush=True)
