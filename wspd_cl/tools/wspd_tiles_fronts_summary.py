"""The speed-ups of wspd-tiles' "estimate's floor" (docs/notes/2026-12-22-wspd-tiles.md) from the
records of wspd_cl.tools.wspd_tiles_corrections_measure: per file group (records joined by ','),
the fronts averaged over the seeds (rel. RMSE and p99 means, median seconds) and, per scene,
Lightcuts' seconds over wspd-tiles' (variant "corrections=0") at equal error, the median over the
levels (bench/analysis.equal_error_ratios); printed: the median and worst over the scenes, and
the scenes' rel. RMSE figures.

python -m wspd_cl.tools.wspd_tiles_fronts_summary docs/notes/2026-12-22-visible-floor-0.05.json ..."""
from __future__ import annotations

import argparse
import json
import statistics

from ..bench.analysis import equal_error_ratios
from .common import seed_averaged_fronts, tool_parser


def parser() -> argparse.ArgumentParser:
    p = tool_parser("wspd_cl.tools.wspd_tiles_fronts_summary", __doc__)
    p.add_argument("groups", nargs="+", help="record files, ',' between the files of a group")
    p.add_argument("--vpls", type=int, default=20_000, help="the records' VPL count")
    return p


def main(argv=None) -> dict[str, dict]:
    """Per group: {metric: {scene: median speed-up}}, with the summary printed."""
    a = parser().parse_args(argv)
    out = {}
    for files in a.groups:
        raw = []
        for name in files.split(","):
            with open(name) as f:
                raw += json.load(f)
        fronts = seed_averaged_fronts(raw, a.vpls)
        res = {}
        for metric in ("rel_rmse", "p99"):
            per = {}
            for q in equal_error_ratios(fronts, "LC", "corrections=0", metric):
                per.setdefault(q["scene"], []).append(q["ratio"])
            res[metric] = {s: statistics.median(x) for s, x in per.items()}
        print(files.split("/")[-1], {m: (round(statistics.median(v.values()), 2),
                                         round(min(v.values()), 2), len(v))
                                     for m, v in res.items() if v})
        print("   ", {s: round(x, 2) for s, x in res["rel_rmse"].items()})
        out[files] = res
    return out


if __name__ == "__main__":
    main()
