"""The measurements of wspd-tiles' "check inside a node" at 96²
(docs/notes/2026-12-22-wspd-tiles.md): per scene, one VPL set and BVH for every run, brute
force as the reference, Lightcuts and wspd-tiles (at each --check-spacing given, and without
shared visibility) swept over error 0.005-0.1; printed per scene and variant: rel. RMSE and p99 at error 0.02 over Lightcuts' at
0.02, the median speed-up over Lightcuts at equal rel. RMSE and at equal p99
(bench/analysis.equal_error_ratios, shading seconds of single runs), rays per pixel. The
records go to OUT.json.

python -m wspd_cl.tools.wspd_tiles_check_measure RES VPLS SPACINGS OUT.json SCENE.toml ...
(e.g. 96 20000 0,16,8,4 /tmp/check.json scenes/family/family_05.toml: about 40 s per scene at
96x96 on 2 cores)."""
from __future__ import annotations

import argparse

import json
import statistics

from ..bench.analysis import equal_error_ratios
from ..methods import make_method
from .common import each_scene, image_errors, numbers, open_device, tool_parser

ERRORS = (0.005, 0.01, 0.02, 0.05, 0.1)


def parser() -> argparse.ArgumentParser:
    p = tool_parser("wspd_cl.tools.wspd_tiles_check_measure", __doc__, "resolution vpls")
    p.add_argument("spacings", type=lambda t: numbers(t, int),
                   help="--check-spacing values, e.g. 0,16,8,4")
    p.add_argument("out", help="the records' JSON file")
    p.add_argument("scenes", nargs="+", help="scene files")
    p.add_argument("--errors", type=numbers, default=list(ERRORS),
                   help="the --error sweep of both methods (default 0.005,0.01,0.02,0.05,0.1; "
                        "the summary needs 0.02)")
    return p


def main(argv=None, device=None) -> list[dict]:
    """The records (also written to OUT.json), with the summary printed."""
    a = parser().parse_args(argv)
    records = []
    for ms in each_scene(a, open_device(device)):
        ref = ms.render(make_method("brute")).image

        def rec(method, label, knob, r):
            rmse, p99 = image_errors(ref, r.image)
            d = {"scene": ms.name, "vpls": a.vpls, "method": label, "knob": knob,
                 "sweep": "knob", "render_s": r.stats["render_s"],
                 "rel_rmse": rmse, "rel_err_p99": p99,
                 "rays": r.stats["shadow_rays_per_pixel"]}
            records.append(d)
            print(json.dumps(d), flush=True)
        for e in a.errors:
            rec("lightcuts", "lightcuts", e, ms.render(make_method("lightcuts", error=e)))
        for s in a.spacings:
            for e in a.errors:
                rec("wspd-tiles", f"tiles-s{s}", e,
                    ms.render(make_method("wspd-tiles", error=e, check_spacing=s)))
        rec("wspd-tiles", "tiles-noshare", 0.02,
            ms.render(make_method("wspd-tiles", error=0.02, shared_visibility=False)))
    with open(a.out, "w") as f:
        json.dump(records, f)
    print("\nscene  variant  rmse/LC@0.02  p99/LC  speed-up@equal rmse (median)  @equal p99  rays")

    def med(v):
        return f"{statistics.median(v):.2f}" if v else "-"
    for name in dict.fromkeys(r["scene"] for r in records):
        lc = next(r for r in records
                  if r["scene"] == name and r["method"] == "lightcuts" and r["knob"] == 0.02)
        for label in [f"tiles-s{s}" for s in a.spacings] + ["tiles-noshare"]:
            t = next(r for r in records
                     if r["scene"] == name and r["method"] == label and r["knob"] == 0.02)
            sub = [r for r in records if r["scene"] == name and r["method"] in ("lightcuts", label)]
            rr = [x["ratio"] for x in equal_error_ratios(sub, "lightcuts", label, "rel_rmse")]
            rp = [x["ratio"] for x in equal_error_ratios(sub, "lightcuts", label, "rel_err_p99")]
            print(f"{name} {label} {t['rel_rmse'] / lc['rel_rmse']:.2f} "
                  f"{t['rel_err_p99'] / lc['rel_err_p99']:.2f} {med(rr)} {med(rp)} "
                  f"{t['rays']:.0f} (LC {lc['rays']:.0f})")
    return records


if __name__ == "__main__":
    main()
