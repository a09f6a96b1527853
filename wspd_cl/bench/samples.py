"""`wspd-cl bench --samples`: gather points per pixel (--spp). Per scene one VPL set serves
every method at every spp. Measured: each method's render time at its default as spp grows, at
a resolution where brute force is not needed (the cost growth with samples, beside the growth
with VPLs of the main bench); at a smaller resolution, where brute force at the same spp (the
same gather points) is affordable as the reference, each method's error at its default at each
spp and every method's knob swept at front_spp (the equal-error fronts); the picture of edges at
spp 1 and front_spp; and, where Mitsuba 3 is installed, brute force at spp 1 and front_spp
against the path-traced truth with pixel-centre rays and with a box filter over the pixel (what
--spp integrates). Writes the "Samples per pixel" section of the results page and samples.csv /
.json beside it."""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from ..base.settings import RenderSettings
from ..structures.bvh import build_bvh
from ..methods import make_method
from ..images.metrics import compare_images
from ..pipeline.render import render
from .analysis import equal_error_ratios
from .plan import default_knob
from .records import CSV_COLUMNS, BenchResult, brute_record, timing_record
from .report import (SAMPLES_END, SAMPLES_START, json_text, markdown_table, number, records_csv,
                     write_section)
from .shared import run_meta, shared_inputs, with_spp

SAMPLES_CSV, SAMPLES_JSON = "samples.csv", "samples.json"
FRONT_CHART, EDGES = "samples-front-rmse.png", "samples-edges.png"
SAMPLES_COLUMNS = CSV_COLUMNS[:CSV_COLUMNS.index("resolution") + 1] + ["spp"] + \
    CSV_COLUMNS[CSV_COLUMNS.index("resolution") + 1:]
HEAD, PEER = "wspd-tiles", "lightcuts"    # the default method and the baseline of the ratios


@dataclass(frozen=True)
class SamplesPlan:
    """spp: the counts of the errors at the defaults, each against brute force at that spp;
    front_spp: the spp of the knob sweeps; resolution (width, height in pixels): theirs;
    timing_spp, timing_resolution: the counts and the resolution of the render times at the
    defaults (no reference); vpls: every render's; edge_resolution: the edge picture's;
    truth_spp: Mitsuba's samples per pixel of each truth (0: no truth comparison)."""
    spp: tuple[int, ...] = (1, 4, 16)
    front_spp: int = 16
    resolution: tuple[int, int] = (32, 32)
    timing_spp: tuple[int, ...] = (1, 4, 16, 64)
    timing_resolution: tuple[int, int] = (64, 64)
    vpls: int = 50_000
    edge_resolution: tuple[int, int] = (128, 128)
    truth_spp: int = 32768


QUICK_SAMPLES_PLAN = SamplesPlan(spp=(1, 4), front_spp=4, resolution=(12, 12),
                                 timing_spp=(1, 4), timing_resolution=(16, 16), vpls=600,
                                 edge_resolution=(16, 16), truth_spp=0)


def samples_bench(bench, scenes, plan: SamplesPlan, truth_cache: Path | None) -> BenchResult:
    """The sweep of plan on bench's device, cache and BenchPlan (its methods, knobs and
    repeats): records of sweep "spp" (the defaults at each spp, against brute force), "knob"
    (front_spp's knob sweeps) and "timing" (the defaults' render times at timing_resolution,
    no error), meta["edges"] (the edge picture's images) and meta["truth"] (rows against
    Mitsuba)."""
    result = BenchResult(meta=run_meta(bench.device, scenes, bench.plan))
    result.meta["samples_plan"] = dict(vars(plan))
    result.meta["truth"] = []
    for scene in scenes:
        bvh = build_bvh(scene.triangles)
        common = shared_inputs(bench.device, scene, bvh, plan.vpls, plan.resolution)
        refs = {}
        for spp in plan.spp:
            c = with_spp(common, spp)
            refs[spp] = ref = bench._reference(scene, c)
            sweep = "knob" if spp == plan.front_spp else "spp"
            result.records.append(brute_record(sweep, scene, ref, c))
            for method in bench.plan.methods:
                if method != "brute":
                    knobs = bench.plan.knobs(method) if sweep == "knob" else [default_knob(method)]
                    result.records += [bench._measure(sweep, scene, method, knob, c, ref)[0]
                                       for knob in knobs]
        timing = shared_inputs(bench.device, scene, bvh, plan.vpls, plan.timing_resolution)
        result.records += [_timed(bench, scene, method, default_knob(method),
                                  with_spp(timing, spp))
                           for spp in plan.timing_spp for method in bench.plan.methods
                           if method != "brute"]
        if plan.truth_spp and plan.front_spp in refs:
            result.meta["truth"] += _against_truth(bench, scene, common, refs, plan, truth_cache)
    result.meta["edges"] = _edges(bench, scenes[0], plan)
    result.meta["bench_s"] = time.perf_counter() - bench.t0
    return result


def _timed(bench, scene, method_name: str, knob, common: dict) -> dict:
    """The record (sweep "timing") of a setting without a reference: its times and counts."""
    method = make_method(method_name, seed=scene.settings.seed,
                         **bench.plan.method_params(method_name, knob))
    first = render(scene, bench.device, method, **common)
    runs = [first] + [render(scene, bench.device, method, **common, structure=first.structure)
                      for _ in range(bench.plan.repeat - 1)]
    rec = timing_record("timing", scene, method_name, knob, common, first.stats,
                        [r.stats["render_s"] for r in runs], first.stats["structure_build_s"])
    bench._log(f"{scene.name} {method_name} at {common['settings'].spp} spp, "
               f"{rec['resolution']}: render "
               f"{rec['render_s']:.2f} s, {rec['shadow_rays_per_pixel']:.0f} rays/px (times only)")
    return {**rec, "rel_rmse": None, "rel_err_p99": None}


def _against_truth(bench, scene, common, refs, plan: SamplesPlan, cache: Path | None) -> list:
    """Brute force at spp 1 and front_spp against Mitsuba's truths, centre and box."""
    from ..truth.mitsuba import render_truth
    s = scene.settings
    rows = []
    truths = {f: render_truth(scene, plan.resolution, plan.truth_spp, s.max_bounces, 0, cache,
                              pixel_filter=f)[0] for f in ("centre", "box")}
    for spp in sorted({1, plan.front_spp} & set(refs)):
        for name, truth in truths.items():
            m = compare_images(truth.image, refs[spp].image)
            rows.append({"scene": scene.name, "spp": spp, "truth": name, "noise": truth.noise,
                         "rel_rmse": m["relative_rmse"], "flip": m["flip"]})
            bench._log(f"{scene.name} brute at {spp} spp against the {name} truth: rel. RMSE "
                       f"{m['relative_rmse']:.4f}, FLIP {number(m['flip'], '.3f')}")
    return rows


def _edges(bench, scene, plan: SamplesPlan) -> dict:
    """The default method's images of scene at spp 1 and front_spp (edge_resolution)."""
    s = scene.settings
    out = {}
    for spp in (1, plan.front_spp):
        r = render(scene, bench.device, make_method(HEAD, seed=s.seed),
                   RenderSettings(vpl_count=plan.vpls, max_bounces=s.max_bounces, clamp=s.clamp,
                                  seed=s.seed, resolution=plan.edge_resolution, spp=spp))
        out[spp] = {"image": r.image, "render_s": r.stats["render_s"]}
    return {"scene": scene.name, "images": out}


def growth_rows(records: list[dict], spp_counts) -> list[dict]:
    """Per scene and method, its default's render seconds at each spp and their ratio to spp 1."""
    rows = []
    defaults = [r for r in records if r["default"] or r["method"] == "brute"]
    for key in dict.fromkeys((r["scene"], r["method"]) for r in defaults):
        by_spp = {r["spp"]: r for r in defaults if (r["scene"], r["method"]) == key}
        base = by_spp.get(1)
        rows.append({"scene": key[0], "method": key[1], "render_s": {
            n: by_spp[n]["render_s"] for n in spp_counts if n in by_spp},
            "growth": {n: by_spp[n]["render_s"] / base["render_s"]
                       for n in spp_counts if n in by_spp and base and base["render_s"] > 0},
            "rel_rmse": {n: by_spp[n]["rel_rmse"] for n in spp_counts if n in by_spp},
            "rays": {n: by_spp[n]["shadow_rays_per_pixel"] for n in spp_counts if n in by_spp}})
    return rows


def samples_block(result: BenchResult, assets: str, command: str) -> str:
    """The "Samples per pixel" section of the results page."""
    meta, recs = result.meta, result.records
    given = meta["samples_plan"]
    plan = SamplesPlan(**{k: tuple(v) if isinstance(v, list) else v for k, v in given.items()})
    (w, h), (tw, th) = plan.resolution, plan.timing_resolution
    lines = ["", "## Samples per pixel (--spp)", "",
             f"Generated by `{command}` on {meta['date']} ({meta['bench_s'] / 60:.1f} minutes, "
             f"{meta['device']}). {plan.vpls} VPLs, one VPL set per scene for every method and "
             "spp; spp gather points per pixel (stratified, jittered, box-filtered). Every run: "
             f"[{assets}/{SAMPLES_CSV}]({assets}/{SAMPLES_CSV}).", "",
             "### Cost growth with samples, at the defaults", "",
             f"Render seconds (shading, median of {meta['plan']['repeat']}) at {tw}x{th} pixels, "
             "their growth over spp 1 in brackets (no reference here: brute force's cost is "
             "linear in spp by construction):", ""]
    timing = growth_rows([r for r in recs if r["sweep"] == "timing"], plan.timing_spp)
    lines += markdown_table(
        ["scene", "method"] + [f"{n} spp" for n in plan.timing_spp]
        + [f"rays/pixel at {max(plan.timing_spp)} spp"],
        [[r["scene"], r["method"]]
         + [f"{r['render_s'][n]:.3f} ({r['growth'].get(n, 0):.1f}x)" if n in r["render_s"]
            else "" for n in plan.timing_spp]
         + [f"{r['rays'][max(r['rays'])]:.0f}"] for r in timing])
    lines += _growth_verdict(timing, plan)
    errors = growth_rows([r for r in recs if r["sweep"] in ("spp", "knob")], plan.spp)
    lines += ["", "### Error at the defaults, against brute force at the same spp", "",
              f"At {w}x{h} pixels (brute force, the reference, took "
              f"{_brute_seconds(recs, plan.front_spp):.1f} s at {plan.front_spp} spp over the "
              "scenes): rel. RMSE, and the render seconds with their growth over spp 1:", ""]
    lines += markdown_table(
        ["scene", "method"] + [f"RMSE {n} spp" for n in plan.spp] + [f"{n} spp s" for n in plan.spp],
        [[r["scene"], r["method"]]
         + [number(r["rel_rmse"].get(n)) for n in plan.spp]
         + [f"{r['render_s'][n]:.3f} ({r['growth'].get(n, 0):.1f}x)" if n in r["render_s"]
            else "" for n in plan.spp] for r in errors if r["method"] != "brute"])
    lines += _equal_error_lines(recs, plan, assets)
    lines += _truth_lines(meta.get("truth", []), plan)
    edges = meta.get("edges")
    if edges:
        e = edges["images"]
        lines += ["", f"### Edges at 1 and {plan.front_spp} spp", "",
                  f"`{edges['scene']}` with {HEAD} at its defaults, {plan.edge_resolution[0]}x"
                  f"{plan.edge_resolution[1]}, {plan.vpls} VPLs: render "
                  + ", ".join(f"{e[n]['render_s']:.2f} s at {n} spp" for n in sorted(e)) + ".",
                  "", f"![edges at 1 and {plan.front_spp} spp]({assets}/{EDGES})"]
    return "\n".join(lines) + "\n"


def _brute_seconds(recs: list[dict], spp: int) -> float:
    """The brute-force references' render seconds at spp, summed over the scenes."""
    return sum(r["render_s"] for r in recs if r["method"] == "brute" and r["spp"] == spp)


def _growth_verdict(rows: list[dict], plan: SamplesPlan) -> list[str]:
    """A line per scene for the default method and the baseline: their growth at front_spp."""
    n = plan.front_spp
    out = [""]
    for r in rows:
        if r["method"] in (HEAD, PEER) and n in r["growth"]:
            out.append(f"- {r['scene']}: {r['method']} at {n} spp costs "
                       f"{r['growth'][n]:.1f}x its time at 1 spp ({r['rays'][n] / max(r['rays'][1], 1e-9):.1f}x "
                       f"the shadow rays per pixel).")
    return out


def _equal_error_lines(recs: list[dict], plan: SamplesPlan, assets: str) -> list[str]:
    front = [r for r in recs if r["sweep"] == "knob" and r.get("spp") == plan.front_spp]
    lines = ["", f"### Equal error at {plan.front_spp} spp", "",
             f"Each method's knob swept at {plan.front_spp} spp against brute force at "
             f"{plan.front_spp} spp; {PEER}'s seconds over {HEAD}'s at equal error (interpolated "
             "log-log on each front; > 1: the default method is faster), shading and time to "
             "image (structure build + shading):", "",
             f"![error against render time at {plan.front_spp} spp]({assets}/{FRONT_CHART})", ""]
    table = []
    for metric, label in (("rel_rmse", "rel. RMSE"), ("rel_err_p99", "p99 rel. error")):
        for time_key, what in (("render_s", "shading"), ("total_s", "time to image")):
            for q in equal_error_ratios(front, PEER, HEAD, metric, time=time_key):
                table.append([q["scene"], label, what, number(q["error"]), f"{q[PEER]:.3f}",
                              f"{q[HEAD]:.3f}", f"{q['ratio']:.2f}"])
    if table:
        lines += markdown_table(["scene", "metric", "seconds", "error", f"{PEER} s", f"{HEAD} s",
                                 "ratio"], table)
    else:
        lines.append("(No error level both fronts reach.)")
    return lines


def _truth_lines(rows: list[dict], plan: SamplesPlan) -> list[str]:
    if not rows:
        return []
    lines = ["", "### Against the path-traced truth", "",
             f"Brute force (the VPL image itself) against Mitsuba 3's truth at {plan.truth_spp} "
             "samples per pixel through the pixel centre (*centre*, the integral of spp 1) and "
             "through random points of the pixel (*box*, the integral of --spp > 1):", ""]
    lines += markdown_table(["scene", "brute spp", "truth", "truth noise", "rel. RMSE", "FLIP"],
                            [[r["scene"], r["spp"], r["truth"], number(r["noise"]),
                              number(r["rel_rmse"]), number(r["flip"], ".3f")] for r in rows])
    return lines


def edges_picture(path, edges: dict) -> None:
    """The edge picture: the images side by side, and a 4x nearest-neighbour crop of each."""
    from ..images.files import tonemap_srgb8
    from .charts import _exposure, _figure
    images = edges["images"]
    fig, axes = _figure(2 * len(images), width=3.2, height=3.4)
    exposure = _exposure(images[max(images)]["image"])
    h, w = images[max(images)]["image"].shape[:2]
    crop = (slice(h // 4, h // 2), slice(w // 4, w // 2))
    for k, n in enumerate(sorted(images)):
        rgb = tonemap_srgb8(images[n]["image"], exposure)
        for j, (img, what) in enumerate(((rgb, "image"), (rgb[crop], "crop"))):
            ax = axes[2 * k + j]
            ax.imshow(img, interpolation="nearest")
            ax.set_title(f"{n} spp ({what})", fontsize=9)
            ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, format="png")


def write_samples(path: Path, result: BenchResult, command: str) -> list[Path]:
    """The Samples section of the results page (path; the rest of it is kept) and, in its
    assets folder, the front chart, the edge picture, CSV and JSON."""
    from .charts import error_chart
    assets = path.with_suffix("").name
    front = [r for r in result.records if r["sweep"] == "knob"]
    files = {FRONT_CHART: lambda p: error_chart(front, p),
             SAMPLES_CSV: lambda p: p.write_text(records_csv(result.records, SAMPLES_COLUMNS)),
             SAMPLES_JSON: lambda p: p.write_text(json_text(
                 {"meta": {k: v for k, v in result.meta.items() if k != "edges"},
                  "records": result.records}))}
    if result.meta.get("edges"):
        files[EDGES] = lambda p: edges_picture(p, result.meta["edges"])
    return write_section(path, SAMPLES_START, SAMPLES_END,
                         samples_block(result, assets, command), files)
