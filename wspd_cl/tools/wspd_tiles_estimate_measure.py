"""The estimate behind wspd-tiles' thresholds against the truth
(docs/notes/2026-12-22-wspd-tiles.md, "The check inside a node"): per scene (96x96, 20,000
VPLs, one VPL set), the quantiles of the pixels' estimate L (the "estimate" diagnostic) over
brute force's luminance, where the squared error of wspd-tiles and of Lightcuts sits (the top
1 % of pixels), their signed mean error, and L over the truth, rays and clusters in
wspd-tiles' worst pixels.

python -m wspd_cl.tools.wspd_tiles_estimate_measure SCENE.toml ... [--resolution N] [--vpls N]
(about 20 s per scene on 2 cores)."""
from __future__ import annotations

import argparse

import numpy as np

from ..base.arrays import LUMINANCE
from ..methods import make_method
from .common import each_scene, open_device, tool_parser


def parser() -> argparse.ArgumentParser:
    p = tool_parser("wspd_cl.tools.wspd_tiles_estimate_measure", __doc__, "scenes")
    p.add_argument("--resolution", type=int, default=96, help="pixels on a side (default 96)")
    p.add_argument("--vpls", type=int, default=20_000)
    return p


def main(argv=None, device=None) -> dict[str, dict]:
    """Per scene the figures printed, by name."""
    a = parser().parse_args(argv)
    out = {}
    for ms in each_scene(a, open_device(device)):
        ref, t, lc = (ms.render(make_method(m)) for m in ("brute", "wspd-tiles", "lightcuts"))
        lr, lt, ll = ((x.image @ LUMINANCE).ravel() for x in (ref, t, lc))
        est = t.diagnostics["estimate"].ravel()
        hit = lr > 0
        ratio = est[hit] / lr[hit]
        f = {"estimate_over_ref": np.percentile(ratio, [1, 10, 50, 90, 99])}
        print(ms.name, "estimate/ref quantiles 1,10,50,90,99:", np.round(f["estimate_over_ref"], 3))
        # where does the squared error sit
        et, el = (t.image - ref.image), (lc.image - ref.image)
        se_t, se_l = (et ** 2).sum(-1).ravel(), (el ** 2).sum(-1).ravel()
        order = np.argsort(-se_t)
        top = order[: len(order) // 100]
        f["tiles_top_share"] = se_t[top].sum() / se_t.sum()
        f["lc_top_share"] = np.sort(se_l)[::-1][: len(order) // 100].sum() / se_l.sum()
        print("  tiles SE share of top 1% px:", f["tiles_top_share"],
              " LC SE share of its top 1%:", f["lc_top_share"])
        f["se_tiles_over_lc"] = se_t.sum() / se_l.sum()
        f["signed_mean_error"] = ((lt - lr).sum() / lr.sum(), (ll - lr).sum() / lr.sum())
        print("  total SE tiles/LC", f["se_tiles_over_lc"],
              " signed mean err tiles, LC (rel):", *f["signed_mean_error"])
        f["top_estimate_over_ref"] = np.percentile(est[top] / np.maximum(lr[top], 1e-30),
                                                   [10, 50, 90])
        f["top_rays"] = (t.rays.ravel()[top].mean(), lc.rays.ravel()[top].mean())
        f["top_clusters"] = (t.clusters.ravel()[top].mean(), lc.clusters.ravel()[top].mean())
        print("  est/ref at top-1% px quantiles 10,50,90:", np.round(f["top_estimate_over_ref"], 3),
              " rays there tiles/LC:", *f["top_rays"], " clusters tiles/LC:", *f["top_clusters"])
        out[ms.name] = f
    return out


if __name__ == "__main__":
    main()
