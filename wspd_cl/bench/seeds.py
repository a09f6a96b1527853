"""The stability section's worst case over the representatives' seed (`wspd-cl bench --stress`
on its default cases): every method at its default on each bundled scene, one fixed VPL set
per scene, rendered with SEEDS seeds (the seed of the clusters' representatives; it changes
nothing for a method without them), against brute force on the same VPLs. A seed whose cost
or error runs away shows up as the max over the seeds and as the p99 over the pixels of the
worst seed's rays."""
from __future__ import annotations

import statistics

import numpy as np

from ..structures.bvh import build_bvh
from ..methods import make_method
from ..images.metrics import relative_error_map, relative_rmse
from ..pipeline.render import render
from .plan import default_knob
from .report import markdown_table, number
from .shared import shared_inputs

SEEDS = tuple(range(8))


def seed_record(scene: str, method: str, seed: int, result, ref: np.ndarray) -> dict:
    """One render's figures: rays per pixel (mean, p99 over the pixels), render s, rel. RMSE
    and the p99 of the relative error against ref."""
    rays = np.asarray(result.rays, np.float64).ravel()
    return {"scene": scene, "method": method, "seed": int(seed),
            "rays_per_pixel": float(rays.mean()), "rays_p99": float(np.percentile(rays, 99)),
            "render_s": float(result.stats["render_s"]),
            "rel_rmse": relative_rmse(result.image, ref),
            "rel_err_p99": float(np.percentile(relative_error_map(result.image, ref), 99))}


def seed_sweep(bench, scenes, seeds=SEEDS) -> list[dict]:
    """seed_record of every (scene, method but brute, seed) of bench's plan (its largest VPL
    count, its resolution), the reference from bench's cache."""
    records = []
    for scene in scenes:
        bvh = build_bvh(scene.triangles)
        common = shared_inputs(bench.device, scene, bvh, max(bench.plan.vpls),
                               bench.plan.resolution)
        ref = bench._reference(scene, common)
        for name in bench.plan.methods:
            if name == "brute":
                continue
            params = bench.plan.method_params(name, default_knob(name))
            for seed in seeds:
                r = render(scene, bench.device, make_method(name, seed=seed, **params), **common)
                records.append(seed_record(scene.name, name, seed, r, ref.image))
            bench._log(f"{scene.name} {name} over {len(seeds)} seeds: rays/px "
                       f"{max(x['rays_per_pixel'] for x in records[-len(seeds):]):.0f} at worst")
    return records


def summarize(records: list[dict]) -> list[dict]:
    """Per (scene, method), in the order first seen: the seeds' count; median and max over the
    seeds of rays per pixel, render s, rel. RMSE and p99 error; the p99 over the pixels of the
    rays of the seed with the most rays per pixel (worst_seed)."""
    out = []
    for key in dict.fromkeys((r["scene"], r["method"]) for r in records):
        runs = [r for r in records if (r["scene"], r["method"]) == key]
        worst = max(runs, key=lambda r: r["rays_per_pixel"])
        row = {"scene": key[0], "method": key[1], "seeds": len(runs),
               "worst_seed": worst["seed"], "worst_seed_rays_p99": worst["rays_p99"]}
        for field in ("rays_per_pixel", "render_s", "rel_rmse", "rel_err_p99"):
            values = [r[field] for r in runs]
            row[f"{field}_median"], row[f"{field}_max"] = statistics.median(values), max(values)
        out.append(row)
    return out


def over_seeds_lines(records: list[dict]) -> list[str]:
    """The stability section's table over the seeds (no lines without records)."""
    if not records:
        return []
    rows = summarize(records)
    lines = ["", "### Over the representatives' seed", "",
             f"Each bundled scene with one VPL set, every method at its default rendered with "
             f"{rows[0]['seeds']} seeds of the clusters' representatives (`--seed`; a method "
             "without them renders the same each time), against brute force on the same VPLs: "
             "the median and the max over the seeds, and the p99 over the pixels of the rays "
             "of the seed that traced the most. *max / median*: of the rays per pixel.", ""]
    lines += markdown_table(
        ["scene", "method", "rays/pixel median", "max", "max / median", "p99 over pixels (worst "
         "seed)", "render s median", "max", "rel. RMSE median", "max", "p99 rel. error median",
         "max"],
        [[r["scene"], r["method"], f"{r['rays_per_pixel_median']:.1f}",
          f"{r['rays_per_pixel_max']:.1f}",
          f"{r['rays_per_pixel_max'] / r['rays_per_pixel_median']:.2f}"
          if r["rays_per_pixel_median"] > 0 else "-",
          f"{r['worst_seed_rays_p99']:.0f} (seed {r['worst_seed']})",
          f"{r['render_s_median']:.3f}", f"{r['render_s_max']:.3f}",
          number(r["rel_rmse_median"]), number(r["rel_rmse_max"]),
          number(r["rel_err_p99_median"]), number(r["rel_err_p99_max"])] for r in rows])
    return lines
