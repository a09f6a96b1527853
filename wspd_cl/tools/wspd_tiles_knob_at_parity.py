"""Which wspd-tiles knob reaches Lightcuts' error at its default, per setting of a bench fronts
record (docs/results/fronts-family.csv or fronts-resolutions.csv): per scene, resolution and spp
the largest swept `--error` whose rel. RMSE and p99 rel. error are both at most LIMIT x those of
Lightcuts at its default (LIMIT 1.2 and 1.0), with wspd-tiles' shading seconds there over
Lightcuts'; then how often each knob is the answer, and the time ratios' median and largest.
The default knob meets the 1.2x aim on a setting where the printed knob is 0.02 or above.

python -m wspd_cl.tools.wspd_tiles_knob_at_parity docs/results/fronts-family.csv"""
from __future__ import annotations

import argparse
import collections
import csv
import statistics

from .common import tool_parser

LIMITS = (1.2, 1.0)


def parser() -> argparse.ArgumentParser:
    p = tool_parser("wspd_cl.tools.wspd_tiles_knob_at_parity", __doc__)
    p.add_argument("fronts", help="a bench fronts CSV (docs/results/fronts-*.csv)")
    return p


def main(argv=None) -> dict[tuple, dict]:
    """Per setting (scene, resolution, spp): {limit: (knob, seconds over Lightcuts') or None},
    with the lines and the counts printed."""
    a = parser().parse_args(argv)
    with open(a.fronts, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["sweep"] == "knob"]
    settings = collections.defaultdict(list)
    for r in rows:
        settings[(r["scene"], r["resolution"], r["spp"])].append(r)
    answers, ratios = collections.Counter(), collections.defaultdict(list)
    out = {}
    for key, runs in sorted(settings.items()):
        lc = next(r for r in runs if r["method"] == "lightcuts" and r["default"] == "True")
        tiles = sorted((r for r in runs if r["method"] == "wspd-tiles"),
                       key=lambda r: -float(r["knob"]))
        line, found = [], {}
        for limit in LIMITS:
            ok = [r for r in tiles if float(r["rel_rmse"]) <= limit * float(lc["rel_rmse"])
                  and float(r["rel_err_p99"]) <= limit * float(lc["rel_err_p99"])]
            if not ok:
                line.append(f"{limit}x: no swept knob")
                found[limit] = None
                continue
            ratio = float(ok[0]["render_s"]) / float(lc["render_s"])
            spp = key[2]
            answers[(spp, limit, ok[0]["knob"])] += 1
            ratios[(spp, limit)].append(ratio)
            found[limit] = (float(ok[0]["knob"]), ratio)
            line.append(f"{limit}x: --error {ok[0]['knob']} at {ratio:.2f}x Lightcuts' seconds")
        out[key] = found
        print(" ".join(key), "|", " | ".join(line))
    for (spp, limit, knob), n in sorted(answers.items()):
        print(f"spp {spp}, within {limit}x: --error {knob} on {n} scenes")
    for (spp, limit), v in sorted(ratios.items()):
        print(f"spp {spp}, within {limit}x: seconds over Lightcuts' median "
              f"{statistics.median(v):.2f}, largest {max(v):.2f}")
    return out


if __name__ == "__main__":
    main()
