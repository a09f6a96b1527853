"""The knob over seeds at a large size (docs/notes/2026-12-22-knob-over-seeds.md): per scene one
VPL set, brute force over COUNT stratified pixels (wspd_cl/images/sampled.py), Lightcuts and
wspd-tiles at their defaults for seeds 0..S-1 over the whole image (with WSPD_TILES_VARIANTS,
"k=v,...;k=v" as in measure_scene.parse_variants, wspd-tiles also with each variant's options);
per seed the sampled rel. RMSE and p99 with their intervals (to OUT.json); printed per variant:
wspd-tiles' means over the seeds over Lightcuts', its shading seconds over Lightcuts', and the
per-seed rel. RMSE ratios.

python docs/wspd_tiles_seeds512_measure.py RES VPLS SEEDS COUNT OUT.json SCENE.toml ...
(512 20000 3 16384: about 3 minutes per scene and variant on 2 cores)."""
import os, sys, json
import numpy as np
from wspd_cl.device.opencl import Device, select_device
from wspd_cl.methods import make_method
from measure_scene import measured_scene, parse_variants
from wspd_cl.images.sampled import stratified_pixels, sampled_relative_rmse, sampled_error_percentile
dev = Device.open(select_device())
variants = {"tiles": {}} | {"tiles " + k: v for k, v in
                           parse_variants(os.environ.get("WSPD_TILES_VARIANTS", "")).items() if k}
res, N, S, count, out = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
recs = []
for path in sys.argv[6:]:
    name, go = measured_scene(dev, path, N, res)
    px = stratified_pixels(res, res, count, 0)
    ref = go(make_method("brute"), pixels=px).image.reshape(-1, 3)
    assert len(ref) == len(px)
    for seed in range(S):
        for label, meth, kw in (("LC", "lightcuts", {}),
                                *((v, "wspd-tiles", o) for v, o in variants.items())):
            r = go(make_method(meth, seed=seed, **kw))
            t = r.image.reshape(-1, 3)[px]
            e, p = sampled_relative_rmse(t, ref), sampled_error_percentile(t, ref)
            recs.append({"scene": name, "seed": seed, "v": label, "rmse": e.value, "rmse_lo": e.low, "rmse_hi": e.high,
                         "p99": p.value, "p99_lo": p.low, "p99_hi": p.high, "s": r.stats["render_s"]})
    json.dump(recs, open(out, "w"))
    sub = [r for r in recs if r["scene"] == name]
    m = lambda v, k: np.mean([r[k] for r in sub if r["v"] == v])
    for v in variants:
        print(f"{name} {res}^2: LC rmse {m('LC','rmse'):.4f} p99 {m('LC','p99'):.4f} s {m('LC','s'):.1f}; {v}/LC rmse {m(v,'rmse')/m('LC','rmse'):.2f} "
              f"p99 {m(v,'p99')/m('LC','p99'):.2f} s {m(v,'s')/m('LC','s'):.2f}; per seed rmse/LC " +
              " ".join(f"{a['rmse']/b['rmse']:.2f}" for a, b in zip([r for r in sub if r['v']==v], [r for r in sub if r['v']=='LC'])), flush=True)
