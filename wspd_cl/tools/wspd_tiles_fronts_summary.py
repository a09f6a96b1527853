"""The speed-ups of docs/wspd-tiles.md's "The estimate's floor, measured" from the records of
docs/wspd_tiles_corrections_measure.py: per file group (records joined by ','), the fronts
averaged over the seeds (rel. RMSE and p99 means, median seconds) and, per scene, Lightcuts'
seconds over wspd-tiles' (variant "corrections=0") at equal error, the median over the levels
(bench/analysis.equal_error_ratios); printed: the median and worst over the scenes, and the
scenes' rel. RMSE figures.

python docs/wspd_tiles_fronts_summary.py docs/notes/2026-12-22-visible-floor-0.05.json ..."""
import json, sys, statistics
from wspd_cl.bench.analysis import equal_error_ratios
from measure_scene import seed_averaged_fronts
for files in sys.argv[1:]:
    raw = sum((json.load(open(f)) for f in files.split(",")), [])
    a = seed_averaged_fronts(raw, 20000); res = {}
    for metric in ("rel_rmse", "p99"):
        per = {}
        for q in equal_error_ratios(a, "LC", "corrections=0", metric):
            per.setdefault(q["scene"], []).append(q["ratio"])
        v = {s: statistics.median(x) for s, x in per.items()}
        res[metric] = v
    print(files.split("/")[-1], {m: (round(statistics.median(v.values()), 2), round(min(v.values()), 2), len(v)) for m, v in res.items()})
    print("   ", {s: round(x, 2) for s, x in res["rel_rmse"].items()})
