"""Which threshold of wspd-tiles matches Lightcuts' default error at each count of gather points
(docs/notes/2026-12-24-wspd-tiles-spp-knob.md): per scene one VPL set and BVH, brute force at
RES x RES pixels and 1, 4 and 16 gather points each, Lightcuts at its default, and wspd-tiles at
`--error t` (the fraction of a pixel's estimate a pair's bound may reach) swept down from 0.02
until its rel. RMSE and p99 rel. error are both at most Lightcuts'. Printed per scene and spp:
the largest t within 1.2x and within 1.0x of Lightcuts' (both measures), wspd-tiles' shading
seconds there over Lightcuts'; then per spp the median over the scenes of t at 1.0x over t at
1 spp (what a rule t = error x f(spp) would need f to be; 1 / sqrt(spp) if the errors of a
pixel's gather points averaged out independently under Lightcuts and not at all under
wspd-tiles). Records to OUT.json.

python -m wspd_cl.tools.wspd_tiles_spp_knob_measure RES VPLS OUT.json SCENE.toml ...
(32 20000: about 2 minutes per scene on 2 cores)."""
from __future__ import annotations

import argparse

import json
import math
import statistics

from ..methods import make_method
from .common import each_scene, image_errors, numbers, open_device, tool_parser

SPPS = (1, 4, 16)
THRESHOLDS = (0.02, 0.014, 0.01, 0.007, 0.005, 0.0035, 0.0025)
LIMITS = (1.2, 1.0)


def measured(r, ref):
    return (*image_errors(ref, r.image), r.stats["render_s"])


def parser() -> argparse.ArgumentParser:
    p = tool_parser("wspd_cl.tools.wspd_tiles_spp_knob_measure", __doc__,
                    "resolution vpls out scenes")
    p.add_argument("--spps", type=lambda t: numbers(t, int), default=list(SPPS),
                   help="gather points per pixel (default 1,4,16; the first is the base)")
    p.add_argument("--thresholds", type=numbers, default=list(THRESHOLDS),
                   help="wspd-tiles' --error values, largest first")
    return p


def main(argv=None, device=None) -> list[dict]:
    """The records (also written to OUT.json), with the summary printed."""
    a = parser().parse_args(argv)
    recs, parity = [], {}
    for ms in each_scene(a, open_device(device)):
        for spp in a.spps:
            ref = ms.render(make_method("brute"), spp=spp).image
            lc = measured(ms.render(make_method("lightcuts"), spp=spp), ref)
            found = {}
            for t in a.thresholds:
                m = measured(ms.render(make_method("wspd-tiles", error=t), spp=spp), ref)
                recs.append({"scene": ms.name, "spp": spp, "threshold": t, "rmse": m[0],
                             "p99": m[1], "s": m[2], "lc_rmse": lc[0], "lc_p99": lc[1],
                             "lc_s": lc[2]})
                for limit in LIMITS:
                    if limit not in found and m[0] <= limit * lc[0] and m[1] <= limit * lc[1]:
                        found[limit] = (t, m[2] / lc[2])
                if 1.0 in found:
                    break
            parity[(ms.name, spp)] = found
            text = " | ".join(f"{limit}x: t {found[limit][0]} at {found[limit][1]:.2f}x LC's s"
                              if limit in found else f"{limit}x: none swept" for limit in LIMITS)
            print(f"{ms.name} spp {spp}: LC rel. RMSE {lc[0]:.4f} p99 {lc[1]:.4f} | {text}",
                  flush=True)
        with open(a.out, "w") as f:
            json.dump(recs, f)
    base = a.spps[0]
    for spp in a.spps[1:]:
        for limit in LIMITS:
            q = [parity[(s, spp)][limit][0] / parity[(s, base)][limit][0] for s, p in parity
                 if p == spp and limit in parity[(s, spp)] and limit in parity[(s, base)]]
            if q:
                print(f"spp {spp}, within {limit}x: t over t at {base} spp median "
                      f"{statistics.median(q):.2f} "
                      f"(range {min(q):.2f}-{max(q):.2f}, {len(q)} scenes; 1/sqrt(spp) = "
                      f"{1 / math.sqrt(spp):.2f})")
    return recs


if __name__ == "__main__":
    main()
