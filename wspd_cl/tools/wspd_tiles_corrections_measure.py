"""Fronts over representatives' seeds (docs/wspd-tiles.md, "Corrected estimates, measured"): per
scene one VPL set (seed 0) and brute force once; for seeds 0..S-1 and --error 0.01, 0.02, 0.04,
Lightcuts and each wspd-tiles variant; per (variant, knob) the mean over seeds of rel. RMSE and
p99 and the median shading seconds, and the worst seed's heaviest 8x8 tile (its mean rays per
pixel over the median of the pixels that trace rays); printed per scene and variant: at 0.02 the ratios to
Lightcuts', and the median speed-up over Lightcuts at equal rel. RMSE and at equal p99
(bench/analysis.equal_error_ratios over the seed-averaged fronts). Records to OUT.json.

python docs/wspd_tiles_corrections_measure.py RES VPLS SEEDS VARIANTS OUT.json SCENE.toml ...
VARIANTS as docs/wspd_tiles_seeds_measure.py (e.g. "corrections=0;corrections=2"); 96 20000 4
with two variants takes about 2 minutes per scene on 2 cores."""
import sys, json, statistics
import numpy as np
from wspd_cl.device.opencl import Device, select_device
from wspd_cl.methods import make_method
from measure_scene import measured_scene, parse_variants
from wspd_cl.images.metrics import compare_images
from wspd_cl.bench.analysis import equal_error_ratios
dev = Device.open(select_device())
res, N, S = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
variants = parse_variants(sys.argv[4])
out = sys.argv[5]
KNOBS = (0.01, 0.02, 0.04)
recs = []
for path in sys.argv[6:]:
    name, go = measured_scene(dev, path, N, res)
    ref = go(make_method("brute")).image
    raw = []
    for seed in range(S):
        for e in KNOBS:
            for label, kw in {"LC": None, **variants}.items():
                if kw is None:
                    m = make_method("lightcuts", seed=seed, error=e)
                else:
                    m = make_method("wspd-tiles", seed=seed, error=e, **kw)
                r = go(m); c = compare_images(ref, r.image)
                rays = r.rays.reshape(res, res).astype(float)
                worst_tile = rays[:res // 8 * 8, :res // 8 * 8].reshape(res // 8, 8, res // 8, 8).mean(axis=(1, 3)).max()
                raw.append({"tile_ratio": worst_tile / max(np.median(rays[rays > 0]), 1.0), "scene": name, "seed": seed, "method": label, "knob": e, "rmse": c["relative_rmse"],
                            "p99": c["relative_error"]["p99"], "s": r.stats["render_s"], "rays": r.stats["shadow_rays_per_pixel"]})
    agg = []
    for label in ["LC", *variants]:
        for e in KNOBS:
            sub = [r for r in raw if r["method"] == label and r["knob"] == e]
            agg.append({"scene": name, "vpls": N, "method": label, "knob": e, "sweep": "knob",
                        "rel_rmse": float(np.mean([r["rmse"] for r in sub])), "p99": float(np.mean([r["p99"] for r in sub])),
                        "render_s": float(np.median([r["s"] for r in sub])), "rays": float(np.mean([r["rays"] for r in sub])),
                        "tile_ratio": float(np.max([r["tile_ratio"] for r in sub]))})
    recs += raw
    json.dump(recs, open(out, "w"))
    lc = next(a for a in agg if a["method"] == "LC" and a["knob"] == 0.02)
    for label in variants:
        t = next(a for a in agg if a["method"] == label and a["knob"] == 0.02)
        rr = [x["ratio"] for x in equal_error_ratios(agg, "LC", label, "rel_rmse")]
        rp = [x["ratio"] for x in equal_error_ratios(agg, "LC", label, "p99")]
        med = lambda v: f"{statistics.median(v):.2f}" if v else "-"
        print(f"{name} {label}: @0.02 rmse/LC {t['rel_rmse']/lc['rel_rmse']:.2f} p99/LC {t['p99']/lc['p99']:.2f} s/LC {t['render_s']/lc['render_s']:.2f} rays {t['rays']:.0f} (LC {lc['rays']:.0f}), worst tile {t['tile_ratio']:.1f}x the median rays (LC {lc['tile_ratio']:.1f}x); speed-up @equal rmse {med(rr)} @equal p99 {med(rp)}", flush=True)
