"""Gather points (docs/wspd-tiles.md, "What holds now"; docs/notes/2026-12-22-wspd-tiles.md):
per scene one VPL set and BVH, brute force at 1 and at SPP gather points per pixel, and for
seeds 0..S-1 and --error 0.01, 0.02, 0.04 Lightcuts and wspd-tiles at both; printed per scene:
each method's cost at SPP over its cost at 1 spp (median shading seconds at 0.02), and
wspd-tiles' median speed-up over Lightcuts at equal rel. RMSE (bench/analysis.equal_error_ratios
over the seed-averaged fronts) at 1 spp and at SPP. Records to OUT.json.

python -m wspd_cl.tools.wspd_tiles_spp_measure RES VPLS SPP SEEDS OUT.json SCENE.toml ...
(48 20000 16 2: about 3 minutes per scene on 2 cores)."""
from __future__ import annotations

import argparse

import json
import statistics

from ..bench.analysis import equal_error_ratios
from ..methods import make_method
from .common import (ARGUMENTS, each_scene, image_errors, open_device, seed_averaged_fronts,
                     tool_parser)

KNOBS = (0.01, 0.02, 0.04)


def parser() -> argparse.ArgumentParser:
    p = tool_parser("wspd_cl.tools.wspd_tiles_spp_measure", __doc__, "resolution vpls")
    p.add_argument("spp", type=int, help="the gather points per pixel compared with 1")
    for name in ("seeds", "out", "scenes"):
        p.add_argument(name, **ARGUMENTS[name])
    return p


def main(argv=None, device=None) -> list[dict]:
    """The records (also written to OUT.json), with the summary printed."""
    a = parser().parse_args(argv)
    recs = []
    for ms in each_scene(a, open_device(device)):
        for spp in (1, a.spp):
            ref = ms.render(make_method("brute"), spp=spp).image
            for seed in range(a.seeds):
                for e in KNOBS:
                    for label, meth in (("LC", "lightcuts"), ("tiles", "wspd-tiles")):
                        r = ms.render(make_method(meth, seed=seed, error=e), spp=spp)
                        rmse, p99 = image_errors(ref, r.image)
                        recs.append({"scene": ms.name, "spp": spp, "seed": seed, "knob": e,
                                     "method": label, "rmse": rmse, "p99": p99,
                                     "s": r.stats["render_s"]})
        with open(a.out, "w") as f:
            json.dump(recs, f)
        sub = [r for r in recs if r["scene"] == ms.name]

        def med(spp, meth):
            return statistics.median(r["s"] for r in sub if r["spp"] == spp
                                     and r["method"] == meth and r["knob"] == 0.02)
        speed = {}
        for spp in (1, a.spp):
            fronts = seed_averaged_fronts([r for r in sub if r["spp"] == spp], a.vpls)
            q = equal_error_ratios(fronts, "LC", "tiles", "rel_rmse")
            speed[spp] = statistics.median(x["ratio"] for x in q) if q else float("nan")
        print(f"{ms.name}: {a.spp} spp / 1 spp cost: tiles "
              f"{med(a.spp, 'tiles') / med(1, 'tiles'):.2f}x, "
              f"LC {med(a.spp, 'LC') / med(1, 'LC'):.2f}x; speed-up over LC at equal rel. RMSE: "
              f"1 spp {speed[1]:.2f}x, {a.spp} spp {speed[a.spp]:.2f}x", flush=True)
    return recs


if __name__ == "__main__":
    main()
