"""`wspd-cl bench --resolutions` and `bench --family`: error-time fronts where users render.

Both sweep each compared method's knob on one VPL set per scene, against a brute-force
reference that, above `sampled_points` gather points, renders a stratified subset of the pixels
only
(images/sampled.py: every method renders the whole image; its relative RMSE and p99 are
estimated on the subset, with 99.9 % intervals). From the fronts: the default method's speed-up
over Lightcuts and over Stochastic Lightcuts at equal error (analysis.equal_error_ratios: shading
seconds and time to image), per resolution and scene.

- --resolutions: the bundled scenes at 128x128, 512x512 and 1920x1080 (a wider image shows more
  of the scene: the camera's vertical field of view is kept), 1 gather point per pixel;
- --family: the generated family (scenes/family) at 128x128, at 1 and 16 gather points per
  pixel; per scene the speed-up, and its median and worst over the family.

Writes the "Resolutions" or the "Scene family" section of the results page (the rest of the page
is kept) and fronts-*.csv / .json beside it."""
from __future__ import annotations

import statistics
import time
from dataclasses import dataclass, replace

import numpy as np

from ..images.sampled import stratified_pixels
from ..methods import DEFAULT_METHOD, make_method
from ..pipeline.render import check_image_fits, render
from ..structures.bvh import build_bvh
from .analysis import equal_error_ratios
from .records import CSV_COLUMNS, BenchResult, Reference, brute_record
from .report import json_text, markdown_table, number, records_csv, write_section
from .shared import run_meta, shared_inputs

PEERS = ("lightcuts", "slc")               # the baselines of the speed-ups
FRONT_COLUMNS = CSV_COLUMNS[:CSV_COLUMNS.index("resolution") + 1] + ["spp"] + \
    CSV_COLUMNS[CSV_COLUMNS.index("resolution") + 1:]
METRICS = (("rel_rmse", "rel. RMSE"), ("rel_err_p99", "p99 rel. error"))
TIMES = (("render_s", "shading"), ("total_s", "time to image"))


# the knob values above FrontsPlan.large_above gather points, where one render costs minutes:
# measured at 1920x1080 with 100,000 VPLs on 2 cores (Cornell box; the other bundled scenes 1.5-2.5x
# that), lightcuts takes 58 s at its default and 290 s at error 0.002, slc 443 s at its default
# cut of 256 (about linear in the cut), wspd-tiles 14 s; so slc's default is left out there
LARGE_SWEEPS = {"lightcuts": (0.02, 0.05, 0.2), "wspd-tiles": (0.005, 0.02, 0.05, 0.2),
                "slc": (8, 32, 64)}


@dataclass(frozen=True)
class FrontsPlan:
    """settings: the (width, height, spp) of each front; vpls: every render's; methods: the
    compared ones (DEFAULT_METHOD and PEERS); sampled_points: the most gather points the
    reference renders (brute force's cost is in them): above, sampled_points // spp stratified
    pixels (their seed: sample_seed); large_above: above this many gather points each
    method's knob takes large_sweeps' values (by method) and each setting runs once; up to it,
    the bench's sweeps (with the default) and repeats."""
    settings: tuple = ((128, 128, 1), (512, 512, 1), (1920, 1080, 1))
    vpls: int = 100_000
    methods: tuple = (DEFAULT_METHOD, *PEERS)
    sampled_points: int = 16384
    sample_seed: int = 0
    large_above: int = 128 * 128
    large_sweeps: tuple = tuple(LARGE_SWEEPS.items())

    def knobs(self, bench, method: str, gather_points: int) -> list:
        if gather_points <= self.large_above:
            return bench.plan.knobs(method)
        return sorted(dict(self.large_sweeps)[method])


RESOLUTIONS_PLAN = FrontsPlan()
FAMILY_PLAN = FrontsPlan(settings=((96, 96, 1), (96, 96, 16)), vpls=20_000,
                         sampled_points=96 * 96, large_above=96 * 96)
QUICK_RESOLUTIONS_PLAN = FrontsPlan(settings=((16, 16, 1), (40, 24, 1)), vpls=1500,
                                    sampled_points=256, large_above=256)
QUICK_FAMILY_PLAN = FrontsPlan(settings=((16, 16, 1), (16, 16, 4)), vpls=1000,
                               sampled_points=256, large_above=256)


def check_fronts_plan(device, plan: FrontsPlan) -> None:
    """UserErrors before anything renders: a resolution the device cannot hold (or a kernel
    index), with the plan's VPLs."""
    from ..base.settings import RenderSettings
    for w, h, spp in plan.settings:
        check_image_fits(device, RenderSettings.made("bench", {"resolution": "--resolutions"},
                                                     vpl_count=plan.vpls, resolution=(w, h),
                                                     spp=spp), plan.vpls)


def fronts_bench(bench, scenes, plan: FrontsPlan, kind: str) -> BenchResult:
    """The fronts of plan on bench's device, cache and BenchPlan (its knob sweeps and repeats):
    records of sweep "knob" with their resolution and spp; kind: "resolutions" or "family"."""
    check_fronts_plan(bench.device, plan)
    result = BenchResult(meta=run_meta(bench.device, scenes, bench.plan))
    result.meta["fronts_plan"] = {**vars(plan), "kind": kind}
    once = replace(bench.plan, repeat=1)
    for scene in scenes:
        bvh = build_bvh(scene.triangles)
        base = shared_inputs(bench.device, scene, bvh, plan.vpls, plan.settings[0][:2])
        for w, h, spp in plan.settings:
            common = {**base, "settings": replace(base["settings"], resolution=(w, h), spp=spp)}
            ref = sampled_reference(bench, scene, common, plan)
            result.records.append({**brute_record("knob", scene, ref, common), "spp": spp})
            n = w * h * spp
            runner = bench if n <= plan.large_above else bench.with_plan(once)
            for method in plan.methods:
                for knob in plan.knobs(bench, method, n):
                    rec, _ = runner._measure("knob", scene, method, knob, common, ref,
                                             split_shadow_rays=False)
                    result.records.append({**rec, "spp": spp})
    result.meta["bench_s"] = time.perf_counter() - bench.t0
    return result


def sampled_reference(bench, scene, common: dict, plan: FrontsPlan) -> Reference:
    """Brute force over the whole image up to plan.sampled_points gather points
    (Bench._reference), over sampled_points // spp stratified pixels above (cached like the
    whole ones)."""
    settings = common["settings"]
    w, h = settings.resolution
    if w * h * settings.spp <= plan.sampled_points:
        return bench._reference(scene, common)
    pixels = stratified_pixels(w, h, max(1, plan.sampled_points // settings.spp),
                               plan.sample_seed)
    key = bench.cache.key(scene, common["vpls"], (w, h), settings.clamp, bench.device,
                          settings.spp, pixels)
    hit = bench.cache.load(key)
    if hit is not None:
        bench._log(f"{scene.name} {w}x{h}: sampled reference from the cache")
        return Reference(hit[0], hit[1], True, pixels)
    bench._log(f"{scene.name} {len(common['vpls'])} VPLs: brute force over {len(pixels)} of "
               f"the {w}x{h} image's pixels" + (f" x {settings.spp} spp" if settings.spp > 1 else ""))
    r = render(scene, bench.device, make_method("brute"), progress=True, **common, pixels=pixels)
    stats = {**r.stats, "render_s_no_shadow_rays": None}
    bench.cache.store(key, r.image, stats)
    return Reference(r.image, stats, False, pixels)


# --------------------------------------------------------------------------- the verdicts

def speedups(records: list[dict], peer: str, metric: str, time_key: str) -> list[dict]:
    """Per (resolution, spp, scene): peer's seconds over the default method's at equal metric,
    the median over the error levels both fronts reach (analysis.equal_error_ratios), with the
    levels' range."""
    out = []
    for key in dict.fromkeys((r["resolution"], r["spp"]) for r in records):
        rows = [r for r in records if (r["resolution"], r["spp"]) == key]
        by_scene: dict[str, list[float]] = {}
        for q in equal_error_ratios(rows, peer, DEFAULT_METHOD, metric, time=time_key):
            by_scene.setdefault(q["scene"], []).append(q["ratio"])
        out += [{"resolution": key[0], "spp": key[1], "scene": s, "ratio": statistics.median(v),
                 "low": min(v), "high": max(v)} for s, v in by_scene.items()]
    return out


def summary(rows: list[dict]) -> list[dict]:
    """Per (resolution, spp): the median and the worst (least) speed-up over the scenes."""
    out = []
    for key in dict.fromkeys((r["resolution"], r["spp"]) for r in rows):
        v = [r["ratio"] for r in rows if (r["resolution"], r["spp"]) == key]
        worst = min(rows, key=lambda r: r["ratio"] if (r["resolution"], r["spp"]) == key
                    else float("inf"))
        out.append({"resolution": key[0], "spp": key[1], "median": statistics.median(v),
                    "worst": worst["ratio"], "worst_scene": worst["scene"], "scenes": len(v)})
    return out


def _setting(r) -> str:
    return r["resolution"] + (f" x {r['spp']} spp" if r["spp"] > 1 else "")


def fronts_block(result: BenchResult, assets: str, command: str, kind: str) -> str:
    """The "Resolutions" or "Scene family" section of the results page."""
    meta, recs = result.meta, result.records
    plan = meta["fronts_plan"]
    title = "Resolutions" if kind == "resolutions" else "Scene family"
    chart = f"fronts-{kind}.png"
    lines = ["", f"## {title}", "",
             f"Generated by `{command}` on {meta['date']} ({meta['bench_s'] / 60:.1f} minutes, "
             f"{meta['device']}). {plan['vpls']:,} VPLs, one VPL set per scene for every method "
             f"and setting; each method's knob swept (above {plan['large_above']:,} gather "
             "points: " + ", ".join(f"{m} {', '.join(f'{v:g}' for v in vals)}"
                                    for m, vals in plan["large_sweeps"])
             + ", one run each). The reference: brute "
             f"force over every pixel up to {plan['sampled_points']:,} gather points, over "
             f"{plan['sampled_points']:,} / spp stratified pixels above (errors estimated there, "
             f"99.9 % intervals in [{assets}/fronts-{kind}.csv]({assets}/fronts-{kind}.csv)). "
             f"Speed-up: a baseline's seconds over {DEFAULT_METHOD}'s at equal error, the median "
             "over the error levels both fronts reach (> 1: the default method is faster).", "",
             f"![speed-up over the baselines]({assets}/{chart})", ""]
    for metric, label in METRICS:
        for time_key, what in TIMES:
            rows = []
            for peer in PEERS:
                per = speedups(recs, peer, metric, time_key)
                for s in summary(per):
                    rows.append([_setting(s), peer, s["scenes"], f"{s['median']:.2f}",
                                 f"{s['worst']:.2f} ({s['worst_scene']})"])
            lines += [f"**At equal {label}, {what}:**", ""]
            lines += markdown_table(["setting", "over", "scenes", "median speed-up",
                                     "worst (scene)"], rows) if rows else \
                ["(No error level both fronts reach.)"]
            lines.append("")
    lines += [f"Per scene, at equal rel. RMSE, shading (the range over the error levels in "
              "brackets):", ""]
    per = {peer: speedups(recs, peer, "rel_rmse", "render_s") for peer in PEERS}
    keys = list(dict.fromkeys((r["resolution"], r["spp"], r["scene"]) for p in per.values()
                              for r in p))
    table = []
    for key in keys:
        cells = []
        for peer in PEERS:
            hit = [r for r in per[peer] if (r["resolution"], r["spp"], r["scene"]) == key]
            cells.append(f"{hit[0]['ratio']:.2f} ({hit[0]['low']:.2f}-{hit[0]['high']:.2f})"
                         if hit else "-")
        table.append([key[2], _setting({"resolution": key[0], "spp": key[1]}), *cells])
    lines += markdown_table(["scene", "setting", *[f"over {p}" for p in PEERS]], table)
    lines += ["", "Each method at its default (error with its 99.9 % interval where sampled):", ""]
    lines += markdown_table(
        ["scene", "setting", "method", "shading s", "time to image s", "rel. RMSE",
         "p99 rel. error"],
        [[r["scene"], _setting(r), r["method"], f"{r['render_s']:.2f}", f"{r['total_s']:.2f}",
          _interval(r, "rel_rmse"), _interval(r, "rel_err_p99")]
         for r in recs if r["default"] and r["method"] != "brute"])
    return "\n".join(lines) + "\n"


def _interval(r: dict, metric: str) -> str:
    lo, hi = r.get(f"{metric}_low"), r.get(f"{metric}_high")
    if not r.get("reference_pixels") or lo is None:
        return number(r[metric])
    return f"{number(r[metric])} [{number(lo)}, {number(hi)}]"


def speedup_chart(records: list[dict], path) -> None:
    """The median speed-up over the scenes against the setting's gather points, one line per
    baseline and time (shading, time to image), at equal rel. RMSE; the worst scene dotted."""
    from .charts import COLOURS, _figure
    fig, (ax,) = _figure(1, width=6.5)
    for peer in PEERS:
        for time_key, what, style in (("render_s", "shading", "-"), ("total_s", "time to image", "--")):
            rows = summary(speedups(records, peer, "rel_rmse", time_key))
            if not rows:
                continue
            x = [int(np.prod([int(v) for v in s["resolution"].split("x")])) * s["spp"]
                 for s in rows]
            ax.plot(x, [s["median"] for s in rows], style, marker="o", color=COLOURS[peer],
                    label=f"over {peer}, {what} (median)")
            if time_key == "render_s":
                ax.plot(x, [s["worst"] for s in rows], ":", color=COLOURS[peer],
                        label=f"over {peer}, shading (worst scene)")
    ax.axhline(1, color="grey", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("gather points (pixels x spp)")
    ax.set_ylabel(f"speed-up of {DEFAULT_METHOD} at equal rel. RMSE")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, format="png")


def write_fronts(path, result: BenchResult, command: str) -> list:
    """The section of result's kind on the results page (path; the rest is kept), its chart,
    CSV and JSON."""
    from .report import FAMILY_END, FAMILY_START, RESOLUTIONS_END, RESOLUTIONS_START
    kind = result.meta["fronts_plan"]["kind"]
    start, end = ((RESOLUTIONS_START, RESOLUTIONS_END) if kind == "resolutions"
                  else (FAMILY_START, FAMILY_END))
    assets = path.with_suffix("").name
    files = {f"fronts-{kind}.png": lambda p: speedup_chart(result.records, p),
             f"fronts-{kind}.csv": lambda p: p.write_text(records_csv(result.records,
                                                                       FRONT_COLUMNS)),
             f"fronts-{kind}.json": lambda p: p.write_text(json_text(
                 {"meta": result.meta, "records": result.records}))}
    return write_section(path, start, end, fronts_block(result, assets, command, kind), files)
