"""The knob over seeds at a large size (docs/notes/2026-12-22-knob-over-seeds.md): per scene one
VPL set, brute force over COUNT stratified pixels (wspd_cl/images/sampled.py), Lightcuts and
wspd-tiles at their defaults for seeds 0..S-1 over the whole image (with --variants, or
$WSPD_TILES_VARIANTS, "k=v,...;k=v" as in wspd_cl.tools.common.parse_variants, wspd-tiles also
with each variant's options); per seed the sampled rel. RMSE and p99 with their intervals (to
OUT.json); printed per variant: wspd-tiles' means over the seeds over Lightcuts', its shading
seconds over Lightcuts', and the per-seed rel. RMSE ratios.

python -m wspd_cl.tools.wspd_tiles_seeds512_measure RES VPLS SEEDS COUNT OUT.json SCENE.toml ...
(512 20000 3 16384: about 3 minutes per scene and variant on 2 cores)."""
from __future__ import annotations

import argparse

import json
import os

import numpy as np

from ..images.sampled import sampled_error_percentile, sampled_relative_rmse, stratified_pixels
from ..methods import make_method
from .common import each_scene, open_device, parse_variants, tool_parser


def parser() -> argparse.ArgumentParser:
    p = tool_parser("wspd_cl.tools.wspd_tiles_seeds512_measure", __doc__,
                    "resolution vpls seeds")
    p.add_argument("count", type=int, help="the stratified pixels of the reference")
    p.add_argument("out", help="the records' JSON file")
    p.add_argument("scenes", nargs="+", help="scene files")
    p.add_argument("--variants", default=None,
                   help="wspd-tiles' variants beside its default (default $WSPD_TILES_VARIANTS)")
    return p


def main(argv=None, device=None) -> list[dict]:
    """The per-seed records (also written to OUT.json), with the summary printed."""
    a = parser().parse_args(argv)
    text = os.environ.get("WSPD_TILES_VARIANTS", "") if a.variants is None else a.variants
    variants = {"tiles": {}} | {"tiles " + k: v for k, v in parse_variants(text).items()}
    res = a.resolution
    recs = []
    for ms in each_scene(a, open_device(device)):
        px = stratified_pixels(res, res, a.count, 0)
        ref = ms.render(make_method("brute"), pixels=px).image.reshape(-1, 3)
        assert len(ref) == len(px)
        for seed in range(a.seeds):
            for label, meth, kw in (("LC", "lightcuts", {}),
                                    *((v, "wspd-tiles", o) for v, o in variants.items())):
                r = ms.render(make_method(meth, seed=seed, **kw))
                t = r.image.reshape(-1, 3)[px]
                e, p = sampled_relative_rmse(t, ref), sampled_error_percentile(t, ref)
                recs.append({"scene": ms.name, "seed": seed, "v": label, "rmse": e.value,
                             "rmse_lo": e.low, "rmse_hi": e.high, "p99": p.value,
                             "p99_lo": p.low, "p99_hi": p.high, "s": r.stats["render_s"]})
        with open(a.out, "w") as f:
            json.dump(recs, f)
        sub = [r for r in recs if r["scene"] == ms.name]

        def m(v, k):
            return np.mean([r[k] for r in sub if r["v"] == v])
        lc = [r for r in sub if r["v"] == "LC"]
        for v in variants:
            per_seed = " ".join(f"{x['rmse'] / y['rmse']:.2f}"
                                for x, y in zip([r for r in sub if r["v"] == v], lc))
            print(f"{ms.name} {res}^2: LC rmse {m('LC', 'rmse'):.4f} p99 {m('LC', 'p99'):.4f} "
                  f"s {m('LC', 's'):.1f}; {v}/LC rmse {m(v, 'rmse') / m('LC', 'rmse'):.2f} "
                  f"p99 {m(v, 'p99') / m('LC', 'p99'):.2f} s {m(v, 's') / m('LC', 's'):.2f}; "
                  f"per seed rmse/LC {per_seed}", flush=True)
    return recs


if __name__ == "__main__":
    main()
