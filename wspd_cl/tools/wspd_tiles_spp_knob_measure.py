"""Which threshold of wspd-tiles matches Lightcuts' default error at each count of gather points
(docs/wspd-tiles.md, "Many gather points"): per scene one VPL set and BVH, brute force at RES x RES
pixels and 1, 4 and 16 gather points each, Lightcuts at its default, and wspd-tiles at
`--error t` (the fraction of a pixel's estimate a pair's bound may reach) swept down from 0.02
until its rel. RMSE and p99 rel. error are both at most Lightcuts'. Printed per scene and spp:
the largest t within 1.2x and within 1.0x of Lightcuts' (both measures), wspd-tiles' shading
seconds there over Lightcuts'; then per spp the median over the scenes of t at 1.0x over t at
1 spp (what a rule t = error x f(spp) would need f to be; 1 / sqrt(spp) if the errors of a
pixel's gather points averaged out independently under Lightcuts and not at all under
wspd-tiles). Records to OUT.json.

python docs/wspd_tiles_spp_knob_measure.py RES VPLS OUT.json SCENE.toml ...
(32 20000: about 2 minutes per scene on 2 cores)."""
import json, math, statistics, sys
from wspd_cl.device.opencl import Device, select_device
from wspd_cl.images.metrics import compare_images
from wspd_cl.methods import make_method
from measure_scene import measured_scene
dev = Device.open(select_device())
res, N, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
SPPS = (1, 4, 16)
THRESHOLDS = (0.02, 0.014, 0.01, 0.007, 0.005, 0.0035, 0.0025)
recs, parity = [], {}


def measured(r, ref):
    c = compare_images(ref, r.image)
    return c["relative_rmse"], c["relative_error"]["p99"], r.stats["render_s"]


for path in sys.argv[4:]:
    name, render_at = measured_scene(dev, path, N, res)
    for spp in SPPS:
        ref = render_at(make_method("brute"), spp=spp).image
        lc = measured(render_at(make_method("lightcuts"), spp=spp), ref)
        found = {}
        for t in THRESHOLDS:
            m = measured(render_at(make_method("wspd-tiles", error=t), spp=spp), ref)
            recs.append({"scene": name, "spp": spp, "threshold": t, "rmse": m[0], "p99": m[1],
                         "s": m[2], "lc_rmse": lc[0], "lc_p99": lc[1], "lc_s": lc[2]})
            for limit in (1.2, 1.0):
                if limit not in found and m[0] <= limit * lc[0] and m[1] <= limit * lc[1]:
                    found[limit] = (t, m[2] / lc[2])
            if 1.0 in found:
                break
        parity[(name, spp)] = found
        text = " | ".join(f"{limit}x: t {found[limit][0]} at {found[limit][1]:.2f}x LC's s"
                          if limit in found else f"{limit}x: none swept" for limit in (1.2, 1.0))
        print(f"{name} spp {spp}: LC rel. RMSE {lc[0]:.4f} p99 {lc[1]:.4f} | {text}", flush=True)
    json.dump(recs, open(out, "w"))
for spp in SPPS[1:]:
    for limit in (1.2, 1.0):
        q = [parity[(s, spp)][limit][0] / parity[(s, 1)][limit][0] for s, p in parity
             if p == spp and limit in parity[(s, spp)] and limit in parity[(s, 1)]]
        if q:
            print(f"spp {spp}, within {limit}x: t over t at 1 spp median "
                  f"{statistics.median(q):.2f} "
                  f"(range {min(q):.2f}-{max(q):.2f}, {len(q)} scenes; 1/sqrt(spp) = "
                  f"{1 / math.sqrt(spp):.2f})")
