"""Fronts over representatives' seeds (docs/notes/2026-12-22-wspd-tiles.md, "Corrected
estimates" and "The estimate's floor"): per scene one VPL set (seed 0) and brute force once;
for seeds 0..S-1 and --error 0.01, 0.02, 0.04, Lightcuts and each wspd-tiles variant; per
(variant, knob) the mean over seeds of rel. RMSE and p99 and the median shading seconds, and
the worst seed's heaviest 8x8 tile (its mean rays per pixel over the median of the pixels that
trace rays); printed per scene and variant: at 0.02 the ratios to Lightcuts', and the median
speed-up over Lightcuts at equal rel. RMSE and at equal p99 (bench/analysis.equal_error_ratios
over the seed-averaged fronts). Records to OUT.json.

python -m wspd_cl.tools.wspd_tiles_corrections_measure RES VPLS SEEDS VARIANTS OUT.json \
    SCENE.toml ...
VARIANTS as wspd_cl.tools.wspd_tiles_seeds_measure's (e.g. "corrections=0;corrections=2"); 96
20000 4 with two variants takes about 2 minutes per scene on 2 cores."""
from __future__ import annotations

import argparse

import json
import statistics

import numpy as np

from ..bench.analysis import equal_error_ratios
from ..methods import make_method
from .common import each_scene, image_errors, numbers, open_device, tile_ratio, tool_parser

KNOBS = (0.01, 0.02, 0.04)


def parser() -> argparse.ArgumentParser:
    p = tool_parser("wspd_cl.tools.wspd_tiles_corrections_measure", __doc__,
                    "resolution vpls seeds variants out scenes")
    p.add_argument("--knobs", type=numbers, default=list(KNOBS),
                   help="the --error values (default 0.01,0.02,0.04; the summary needs 0.02)")
    return p


def main(argv=None, device=None) -> list[dict]:
    """The per-seed records (also written to OUT.json), with the summary printed."""
    a = parser().parse_args(argv)
    recs = []
    for ms in each_scene(a, open_device(device)):
        res = a.resolution
        ref = ms.render(make_method("brute")).image
        raw = []
        for seed in range(a.seeds):
            for e in a.knobs:
                for label, kw in {"LC": None, **a.variants}.items():
                    if kw is None:
                        m = make_method("lightcuts", seed=seed, error=e)
                    else:
                        m = make_method("wspd-tiles", seed=seed, error=e, **kw)
                    r = ms.render(m)
                    rmse, p99 = image_errors(ref, r.image)
                    raw.append({"tile_ratio": tile_ratio(r.rays.reshape(res, res)),
                                "scene": ms.name, "seed": seed, "method": label, "knob": e,
                                "rmse": rmse, "p99": p99,
                                "s": r.stats["render_s"],
                                "rays": r.stats["shadow_rays_per_pixel"]})
        agg = []
        for label in ["LC", *a.variants]:
            for e in a.knobs:
                sub = [r for r in raw if r["method"] == label and r["knob"] == e]
                agg.append({"scene": ms.name, "vpls": a.vpls, "method": label, "knob": e,
                            "sweep": "knob", "rel_rmse": float(np.mean([r["rmse"] for r in sub])),
                            "p99": float(np.mean([r["p99"] for r in sub])),
                            "render_s": float(np.median([r["s"] for r in sub])),
                            "rays": float(np.mean([r["rays"] for r in sub])),
                            "tile_ratio": float(np.max([r["tile_ratio"] for r in sub]))})
        recs += raw
        with open(a.out, "w") as f:
            json.dump(recs, f)
        lc = next(x for x in agg if x["method"] == "LC" and x["knob"] == 0.02)

        def med(v):
            return f"{statistics.median(v):.2f}" if v else "-"
        for label in a.variants:
            t = next(x for x in agg if x["method"] == label and x["knob"] == 0.02)
            rr = [x["ratio"] for x in equal_error_ratios(agg, "LC", label, "rel_rmse")]
            rp = [x["ratio"] for x in equal_error_ratios(agg, "LC", label, "p99")]
            print(f"{ms.name} {label}: @0.02 rmse/LC {t['rel_rmse'] / lc['rel_rmse']:.2f} "
                  f"p99/LC {t['p99'] / lc['p99']:.2f} s/LC {t['render_s'] / lc['render_s']:.2f} "
                  f"rays {t['rays']:.0f} (LC {lc['rays']:.0f}), worst tile "
                  f"{t['tile_ratio']:.1f}x the median rays (LC {lc['tile_ratio']:.1f}x); "
                  f"speed-up @equal rmse {med(rr)} @equal p99 {med(rp)}", flush=True)
    return recs


if __name__ == "__main__":
    main()
