"""The stability section's table over the representatives' seed (wspd_cl/bench/seeds.py): one
record per (scene, method, seed) that matches a render of its own, summaries that are the
medians and maxima of the records, and a table row per (scene, method)."""
import statistics

import numpy as np

from conftest import SCENES
from wspd_cl.images.cache import ReferenceCache
from wspd_cl.bench.plan import QUICK_PLAN, plan_with
from wspd_cl.bench.runner import Bench
from wspd_cl.bench.seeds import over_seeds_lines, seed_sweep, summarize
from wspd_cl.bench.shared import shared_inputs
from wspd_cl.methods import make_method
from wspd_cl.images.metrics import relative_rmse
from wspd_cl.pipeline.render import render
from wspd_cl.scene.loader import load_scene


def test_seed_sweep_records_summaries_and_table(dev, tmp_path):
    plan = plan_with(QUICK_PLAN, methods=("brute", "lightcuts", "wspd-tiles"))
    bench = Bench(dev, plan, ReferenceCache(tmp_path), progress=lambda message: None)
    scene = load_scene(SCENES / "cornell_box.toml")
    seeds = (0, 1, 2)
    records = seed_sweep(bench, [scene], seeds)
    assert [(r["method"], r["seed"]) for r in records] == \
        [(m, s) for m in ("lightcuts", "wspd-tiles") for s in seeds]

    # a record is that of its own render on the same VPLs (the sweep's VPL set is the scene's)
    from wspd_cl.structures.bvh import build_bvh
    common = shared_inputs(dev, scene, build_bvh(scene.triangles), max(plan.vpls),
                           plan.resolution)
    ref = render(scene, dev, make_method("brute"), **common).image
    r = render(scene, dev, make_method("wspd-tiles", seed=1), **common)
    rec = next(x for x in records if x["method"] == "wspd-tiles" and x["seed"] == 1)
    rays = r.rays.ravel().astype(np.float64)
    assert rec["rays_per_pixel"] == rays.mean() and rec["rays_p99"] == np.percentile(rays, 99)
    assert rec["rel_rmse"] == relative_rmse(r.image, ref) and rec["rel_rmse"] > 0

    rows = summarize(records)
    assert [(x["scene"], x["method"]) for x in rows] == [("cornell_box", "lightcuts"),
                                                         ("cornell_box", "wspd-tiles")]
    for row in rows:
        runs = [x for x in records if x["method"] == row["method"]]
        for field in ("rays_per_pixel", "render_s", "rel_rmse", "rel_err_p99"):
            values = [x[field] for x in runs]
            assert row[f"{field}_median"] == statistics.median(values)
            assert row[f"{field}_max"] == max(values)
        worst = max(runs, key=lambda x: x["rays_per_pixel"])
        assert row["seeds"] == 3 and row["worst_seed"] == worst["seed"]
        assert row["worst_seed_rays_p99"] == worst["rays_p99"]
    lines = over_seeds_lines(records)
    table = [x for x in lines if x.startswith("| cornell_box |")]
    assert len(table) == 2 and all(f"(seed {row['worst_seed']})" in t
                                   for row, t in zip(rows, table))
    assert over_seeds_lines([]) == []
