"""wspd-tiles' error at its default knob against Lightcuts' over representatives' seeds
(docs/wspd-tiles.md, "The knob over seeds"): per scene one VPL set (seed 0) and brute force once;
for seeds 0..S-1 (the seed of both methods' light trees), Lightcuts and each wspd-tiles variant
at their defaults; printed per scene and variant: the mean over seeds of rel. RMSE and p99 over
Lightcuts' means, rays per pixel, shading seconds over Lightcuts', and the per-seed rel. RMSE
ratios. The records go to OUT.json.

python docs/wspd_tiles_seeds_measure.py RES VPLS SEEDS VARIANTS OUT.json SCENE.toml ...
VARIANTS: wspd-tiles parameters, ';' between variants (e.g. "corrections=0;corrections=1");
96 20000 4 with one variant takes about 30 s per scene on 2 cores.
python docs/wspd_tiles_seeds_measure.py --table OUT.json: the records' Markdown table."""
import sys, json
import numpy as np
from wspd_cl.device.opencl import Device, select_device
from wspd_cl.methods import make_method
from measure_scene import measured_scene, parse_variants
from wspd_cl.images.metrics import compare_images


def table(recs):
    """Markdown: per scene and variant, LC's mean rel. RMSE and p99 over the seeds, the variant's
    means over LC's, and the per-seed rel. RMSE ratios' range."""
    rows = ["| scene | LC rel. RMSE | LC p99 | variant | rel. RMSE / LC | p99 / LC | per seed: rel. RMSE / LC |",
            "| --- | ---: | ---: | --- | ---: | ---: | ---: |"]
    for name in dict.fromkeys(r["scene"] for r in recs):
        sub = [r for r in recs if r["scene"] == name]
        lc = [r for r in sub if r["v"] == "LC"]
        for v in dict.fromkeys(r["v"] for r in sub if r["v"] != "LC"):
            t = [r for r in sub if r["v"] == v]
            per = [a["rmse"] / b["rmse"] for a, b in zip(t, lc)]
            rows.append(f"| {name} | {np.mean([r['rmse'] for r in lc]):.4f} | {np.mean([r['p99'] for r in lc]):.4f} | {v} "
                        f"| {np.mean([r['rmse'] for r in t]) / np.mean([r['rmse'] for r in lc]):.2f} "
                        f"| {np.mean([r['p99'] for r in t]) / np.mean([r['p99'] for r in lc]):.2f} "
                        f"| {min(per):.2f}–{max(per):.2f} |")
    return "\n".join(rows)


if sys.argv[1] == "--table":
    print(table(json.load(open(sys.argv[2]))))
    sys.exit()
dev = Device.open(select_device())
res, N, S = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
variants = parse_variants(sys.argv[4])
out = sys.argv[5]
recs = []
for path in sys.argv[6:]:
    name, go = measured_scene(dev, path, N, res)
    ref = go(make_method("brute")).image
    for seed in range(S):
        for label, (meth, kw) in {"LC": ("lightcuts", {}), **{v: ("wspd-tiles", kw) for v, kw in variants.items()}}.items():
            r = go(make_method(meth, seed=seed, **kw)); m = compare_images(ref, r.image)
            recs.append({"scene": name, "seed": seed, "v": label, "rmse": m["relative_rmse"], "p99": m["relative_error"]["p99"],
                         "rays": r.stats["shadow_rays_per_pixel"], "s": r.stats["render_s"]})
    json.dump(recs, open(out, "w"))
    sub = [r for r in recs if r["scene"] == name]
    mean = lambda v, k: np.mean([r[k] for r in sub if r["v"] == v])
    print(name, "LC rmse %.4f p99 %.4f rays %.0f s %.2f" % (mean("LC", "rmse"), mean("LC", "p99"), mean("LC", "rays"), mean("LC", "s")))
    for v in variants:
        print("  ", v, "rmse/LC %.2f p99/LC %.2f rays %.0f s/LC %.2f  per-seed rmse/LC %s" % (
            mean(v, "rmse") / mean("LC", "rmse"), mean(v, "p99") / mean("LC", "p99"), mean(v, "rays"), mean(v, "s") / mean("LC", "s"),
            " ".join("%.2f" % (a["rmse"] / b["rmse"]) for a, b in zip([r for r in sub if r["v"] == v], [r for r in sub if r["v"] == "LC"]))), flush=True)
print()
print(table(recs))
