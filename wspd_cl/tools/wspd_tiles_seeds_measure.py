"""wspd-tiles' error at its default knob against Lightcuts' over representatives' seeds
(docs/notes/2026-12-22-knob-over-seeds.md, docs/notes/2026-12-22-wspd-tiles.md "The knob over
seeds"): per scene one VPL set (seed 0) and brute force once; for seeds 0..S-1 (the seed of
both methods' light trees), Lightcuts and each wspd-tiles variant at their defaults; printed per
scene and variant: the mean over seeds of rel. RMSE and p99 over Lightcuts' means, rays per
pixel, shading seconds over Lightcuts', and the per-seed rel. RMSE ratios. The records go to
OUT.json.

python -m wspd_cl.tools.wspd_tiles_seeds_measure RES VPLS SEEDS VARIANTS OUT.json SCENE.toml ...
VARIANTS: wspd-tiles parameters, ';' between variants (e.g. "corrections=0;corrections=1");
96 20000 4 with one variant takes about 30 s per scene on 2 cores.
python -m wspd_cl.tools.wspd_tiles_seeds_measure --table OUT.json: the records' Markdown table."""
from __future__ import annotations

import argparse

import json

import numpy as np

from ..methods import make_method
from .common import each_scene, image_errors, open_device, tool_parser


def table(recs: list[dict]) -> str:
    """Markdown: per scene and variant, LC's mean rel. RMSE and p99 over the seeds, the variant's
    means over LC's, and the per-seed rel. RMSE ratios' range."""
    rows = ["| scene | LC rel. RMSE | LC p99 | variant | rel. RMSE / LC | p99 / LC | per seed: rel. RMSE / LC |",
            "| --- | ---: | ---: | --- | ---: | ---: | ---: |"]
    for name in dict.fromkeys(r["scene"] for r in recs):
        sub = [r for r in recs if r["scene"] == name]
        lc = [r for r in sub if r["v"] == "LC"]
        for v in dict.fromkeys(r["v"] for r in sub if r["v"] != "LC"):
            t = [r for r in sub if r["v"] == v]
            per = [x["rmse"] / y["rmse"] for x, y in zip(t, lc)]
            lc_rmse, lc_p99 = np.mean([r["rmse"] for r in lc]), np.mean([r["p99"] for r in lc])
            rows.append(f"| {name} | {lc_rmse:.4f} | {lc_p99:.4f} | {v} "
                        f"| {np.mean([r['rmse'] for r in t]) / lc_rmse:.2f} "
                        f"| {np.mean([r['p99'] for r in t]) / lc_p99:.2f} "
                        f"| {min(per):.2f}–{max(per):.2f} |")
    return "\n".join(rows)


def parser() -> argparse.ArgumentParser:
    p = tool_parser("wspd_cl.tools.wspd_tiles_seeds_measure", __doc__,
                    "resolution vpls seeds variants out scenes")
    p.epilog = "--table OUT.json: print the records' table only"
    return p


def main(argv=None, device=None) -> list[dict]:
    """The records (also written to OUT.json; with --table, read from it), table printed."""
    import sys
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["--table"]:
        with open(argv[1]) as f:
            recs = json.load(f)
        print(table(recs))
        return recs
    a = parser().parse_args(argv)
    recs = []
    for ms in each_scene(a, open_device(device)):
        ref = ms.render(make_method("brute")).image
        runs = {"LC": ("lightcuts", {}), **{v: ("wspd-tiles", kw) for v, kw in a.variants.items()}}
        for seed in range(a.seeds):
            for label, (meth, kw) in runs.items():
                r = ms.render(make_method(meth, seed=seed, **kw))
                rmse, p99 = image_errors(ref, r.image)
                recs.append({"scene": ms.name, "seed": seed, "v": label, "rmse": rmse, "p99": p99,
                             "rays": r.stats["shadow_rays_per_pixel"], "s": r.stats["render_s"]})
        with open(a.out, "w") as f:
            json.dump(recs, f)
        sub = [r for r in recs if r["scene"] == ms.name]

        def mean(v, k):
            return np.mean([r[k] for r in sub if r["v"] == v])
        print(ms.name, "LC rmse %.4f p99 %.4f rays %.0f s %.2f" % (
            mean("LC", "rmse"), mean("LC", "p99"), mean("LC", "rays"), mean("LC", "s")))
        lc = [r for r in sub if r["v"] == "LC"]
        for v in a.variants:
            per_seed = " ".join("%.2f" % (x["rmse"] / y["rmse"])
                                for x, y in zip([r for r in sub if r["v"] == v], lc))
            print("  ", v, "rmse/LC %.2f p99/LC %.2f rays %.0f s/LC %.2f  per-seed rmse/LC %s" % (
                mean(v, "rmse") / mean("LC", "rmse"), mean(v, "p99") / mean("LC", "p99"),
                mean(v, "rays"), mean(v, "s") / mean("LC", "s"), per_seed), flush=True)
    print()
    print(table(recs))
    return recs


if __name__ == "__main__":
    main()
