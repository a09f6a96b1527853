"""The results page of `wspd-cl bench`: docs/results.md with its charts, and every record as CSV
and JSON in the folder beside it (docs/results/). The answers to the project's questions are
computed from the records (interpolated on each method's error-time front); a hand-written
discussion between the DISCUSSION markers survives regeneration."""
from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from .bench import BenchResult

DISCUSSION_START = "<!-- discussion: hand-written, kept when wspd-cl bench regenerates this page -->"
DISCUSSION_END = "<!-- /discussion -->"
STABILITY_START = "<!-- stability: written by wspd-cl bench --stress, kept by wspd-cl bench -->"
STABILITY_END = "<!-- /stability -->"
DEVICES_START = ("<!-- devices: written by wspd-cl bench --devices, kept by wspd-cl bench and "
                 "bench --stress -->")
DEVICES_END = "<!-- /devices -->"
NO_DEVICES = "\n## Devices\n\n(Not measured yet: run `wspd-cl bench --devices`.)\n"
NO_DISCUSSION = "\n## Discussion\n\n(Not written yet: what the figures above mean.)\n"
NO_STABILITY = "\n## Stability\n\n(Not measured yet: run `wspd-cl bench --stress`.)\n"
CSV_COLUMNS = ["sweep", "scene", "triangles", "method", "knob_name", "knob", "default", "vpls",
               "resolution", "clamp", "device", "repeats", "render_s", "render_kernel_s",
               "build_s", "render_s_no_shadow_rays", "shadow_ray_share", "shadow_rays_per_pixel",
               "clusters_mean", "clusters_p95", "clusters_max", "clusters_mean_no_shadow_rays",
               "rel_rmse", "rel_err_mean", "rel_err_p95", "rel_err_p99", "rel_err_max", "psnr_db",
               "flip", "ssim", "cut_truncated_pixels", "speedup", "speedup_with_build",
               "reference_render_s", "reference_cached"]
STABILITY_COLUMNS = CSV_COLUMNS + ["finite", "nonnegative", "reference_max", "max_abs_error"]


def front(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The Pareto front of (time, error) points: by increasing time, each strictly more accurate
    than every faster point."""
    out: list[tuple[float, float]] = []
    for t, e in sorted(points):
        if e > 0 and (not out or e < out[-1][1]):
            out.append((t, e))
    return out


def time_at_error(points: list[tuple[float, float]], error: float) -> float | None:
    """Render time a method needs for `error`, interpolated log-log on its front; None outside
    the errors its runs reached."""
    f = front(points)
    if not f or not (f[-1][1] <= error <= f[0][1]):
        return None
    for (t0, e0), (t1, e1) in zip(f, f[1:] + f[-1:]):
        if e1 <= error <= e0:
            if e0 == e1:
                return t0
            a = (math.log(e0) - math.log(error)) / (math.log(e0) - math.log(e1))
            return math.exp(math.log(t0) + a * (math.log(t1) - math.log(t0)))
    return f[0][0]


def equal_error_ratios(records: list[dict], a: str, b: str, metric: str, levels: int = 4) -> list[dict]:
    """time(a) / time(b) at equal `metric`, at `levels` errors log-spaced over the range both
    reach (one, at its middle, where that range spans less than a factor 2), per scene and VPL
    count of the knob sweep (>1: b is faster). Empty where the ranges do not overlap."""
    out = []
    for key in dict.fromkeys((r["scene"], r["vpls"]) for r in records):
        pa = _points(records, key, a, metric)
        pb = _points(records, key, b, metric)
        fa, fb = front(pa), front(pb)
        if not fa or not fb:
            continue
        lo, hi = max(fa[-1][1], fb[-1][1]), min(fa[0][1], fb[0][1])
        if lo > hi:
            continue
        for e in np.geomspace(lo, hi, levels) if hi > 2 * lo else [math.sqrt(lo * hi)]:
            ta, tb = time_at_error(pa, e), time_at_error(pb, e)
            if ta and tb:
                out.append({"scene": key[0], "vpls": key[1], "error": float(e), a: ta, b: tb,
                            "ratio": ta / tb})
    return out


def _points(records, key, method, metric):
    return [(r["render_s"], r[metric]) for r in records
            if (r["scene"], r["vpls"]) == key and r["method"] == method and r["sweep"] == "knob"]


def error_ranges(records: list[dict], method: str, metric: str) -> dict:
    """(lowest, highest) `metric` on a method's error-time front per (scene, VPLs) of the knob
    sweep (the runs no faster run beats in accuracy)."""
    keys = dict.fromkeys((r["scene"], r["vpls"]) for r in records
                         if r["sweep"] == "knob" and r["method"] == method)
    out = {}
    for key in keys:
        f = front(_points(records, key, method, metric))
        if f:
            out[key] = (f[-1][1], f[0][1])
    return out


def growth_exponents(records: list[dict]) -> list[dict]:
    """Least-squares slope of log(seconds) against log(VPLs) per scene and method, for render and
    build time of the growth sweep (1: linear in the number of VPLs)."""
    out = []
    growth = [r for r in records if r["sweep"] == "growth"]
    for scene in dict.fromkeys(r["scene"] for r in growth):
        for method in dict.fromkeys(r["method"] for r in growth if r["scene"] == scene):
            rows = sorted((r["vpls"], r["render_s"], r["build_s"]) for r in growth
                          if r["scene"] == scene and r["method"] == method)
            if len(rows) < 2:
                continue
            n = np.log([r[0] for r in rows])
            slope = lambda ys: (float(np.polyfit(n, np.log(ys), 1)[0])   # noqa: E731
                                if all(y > 0 for y in ys) else None)
            out.append({"scene": scene, "method": method, "vpls": [r[0] for r in rows],
                        "render_s": [r[1] for r in rows], "build_s": [r[2] for r in rows],
                        "render_exponent": slope([r[1] for r in rows]),
                        "build_exponent": slope([r[2] for r in rows])})
    return out


def markdown_table(header: list[str], rows: list[list]) -> list[str]:
    """Markdown table lines; the first column left-aligned, the others right-aligned."""
    return ["| " + " | ".join(header) + " |",
            "| --- | " + " | ".join("---:" for _ in header[1:]) + " |"] + \
        ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]


def _knob(r: dict) -> str:
    return "-" if r["knob"] is None else f"{r['knob_name']} {r['knob']:g}"


def _fmt(x, spec=".4f") -> str:
    return "-" if x is None else format(x, spec)


ASSET_NAMES = {"rmse": "error-time-rmse.png", "p99": "error-time-p99.png",
               "rays": "rays-error.png", "growth": "growth.png", "csv": "runs.csv",
               "json": "runs.json"}


def asset_names(result: BenchResult) -> dict[str, str]:
    """File names (in the assets folder) of every chart and data file, by role."""
    names = dict(ASSET_NAMES)
    for scene in dict.fromkeys(m.scene for m in result.maps):
        names[f"maps:{scene}"] = f"maps-{scene}.png"
    if not any(r["sweep"] == "growth" for r in result.records):
        del names["growth"]
    return names


def markdown(result: BenchResult, assets: str, names: dict[str, str], command: str,
             discussion: str, stability: str, devices: str) -> str:
    meta, recs = result.meta, result.records
    knob = [r for r in recs if r["sweep"] == "knob"]
    plan = meta["plan"]
    lines = ["# Results: speed against accuracy", "",
             f"Generated by `{command}` on {meta['date']} ({meta['bench_s'] / 60:.0f} minutes). "
             f"Device: {meta['device']} ({meta['device_version']}, driver "
             f"{meta['driver_version']}, {meta['compute_units']} compute units); machine: "
             f"{meta['cpu']}, {meta['logical_cpus']} logical CPUs, Python {meta['python']}.", "",
             "How it is measured: per scene and VPL count one VPL set, one BVH, the scene's clamp "
             "and this device serve every method; errors are against the brute-force image of the "
             "same VPLs (relative RMSE ‖t − r‖₂/‖r‖₂; p99: 99th percentile of the per-pixel "
             "relative error on luminance, floor 1e-3 of the maximum). Render time is the wall "
             f"time of the shading phase (query or cut + shadow rays), the median of {plan['repeat']} "
             "runs (brute force: one run, possibly from the reference cache); build time is the "
             "host (numpy) build of the method's structure, not counted in render time. "
             "*Shadow-ray share* = 1 − (render time with the shadow rays skipped) / (render time), "
             "the skipped runs using the same kernels built with `-DWSPD_CL_SKIP_SHADOW_RAYS` "
             "(for lightcuts, whose cut depends on its visible estimates, the skipped run's cuts "
             "differ slightly: its clusters per pixel are in the CSV).", "",
             f"Every run: [{assets}/{names['csv']}]({assets}/{names['csv']}), "
             f"[{assets}/{names['json']}]({assets}/{names['json']}).", ""]
    lines += ["## At the defaults", ""]
    for key in dict.fromkeys((r["scene"], r["vpls"], r["resolution"]) for r in knob):
        rows = [r for r in knob if (r["scene"], r["vpls"], r["resolution"]) == key
                and (r["default"] or r["method"] == "brute")]
        tris = rows[0]["triangles"]
        perceptual = [k for k in ("flip", "ssim") if any(r[k] is not None for r in rows)]
        lines += [f"**{key[0]}** ({tris} triangles), {key[1]} VPLs, {key[2]} pixels:", ""]
        lines += markdown_table(["method", "knob", "render s", "speedup over brute", "build s",
                                 "speedup incl. build", "rays/pixel", "clusters/pixel",
                                 "rel. RMSE", "p99 rel. error", *(k.upper() for k in perceptual),
                                 "shadow-ray share"],
                                [[r["method"], _knob(r), f"{r['render_s']:.3f}",
                                  f"{r['speedup']:.1f}x", f"{r['build_s']:.2f}",
                                  f"{r['speedup_with_build']:.1f}x",
                                  f"{r['shadow_rays_per_pixel']:.0f}", f"{r['clusters_mean']:.0f}",
                                  _fmt(r["rel_rmse"]), _fmt(r["rel_err_p99"]),
                                  *(_fmt(r[k]) for k in perceptual),
                                  f"{100 * r['shadow_ray_share']:.0f}%"] for r in rows])
        lines.append("")
    lines += _answers(result)
    lines += ["## Error against time", "",
              f"![relative RMSE against render time]({assets}/{names['rmse']})", "",
              f"![p99 per-pixel error against render time]({assets}/{names['p99']})", "",
              "## Shadow rays against error", "",
              f"![relative RMSE against shadow rays per pixel]({assets}/{names['rays']})", ""]
    if "growth" in names:
        lines += ["## Cost against the number of VPLs", "",
                  f"![render and build time against VPLs]({assets}/{names['growth']})", ""]
        lines += _growth_table(recs)
    lines += ["## Clusters and error per pixel at the defaults", ""]
    for name, file in names.items():
        if name.startswith("maps:"):
            lines += [f"![{name[5:]}: images, clusters and error per pixel]({assets}/{file})", ""]
    lines += _peer_lines(result.peers)
    lines += ["## All knob settings", ""]
    lines += markdown_table(["scene", "VPLs", "method", "knob", "render s", "speedup", "build s",
                     "rays/pixel", "rel. RMSE", "p99 rel. error", "shadow-ray share",
                     "pixels at max cut"],
                    [[r["scene"], r["vpls"], r["method"], _knob(r), f"{r['render_s']:.3f}",
                      f"{r['speedup']:.1f}x", f"{r['build_s']:.2f}",
                      f"{r['shadow_rays_per_pixel']:.0f}", _fmt(r["rel_rmse"]),
                      _fmt(r["rel_err_p99"]), f"{100 * r['shadow_ray_share']:.0f}%",
                      r["cut_truncated_pixels"]] for r in knob])
    lines += ["", STABILITY_START + stability + STABILITY_END, "",
              DEVICES_START + devices + DEVICES_END, "",
              DISCUSSION_START + discussion + DISCUSSION_END]
    return "\n".join(lines) + "\n"


def _ratio_lines(recs, a, b, question: str, methods_absent: str, target: float | None = None) -> list[str]:
    lines = [f"### {question}", ""]
    for metric, label in (("rel_rmse", "relative RMSE"), ("rel_err_p99", "p99 per-pixel error")):
        ratios = equal_error_ratios(recs, a, b, metric)
        lines.append(f"At equal {label} (render time of {a} / render time of {b}; > 1: {b} is "
                     f"faster; interpolated log-log on each method's error-time front, at errors "
                     "both reach):")
        lines.append("")
        if ratios:
            lines += markdown_table(["scene", "VPLs", label, f"{a} s", f"{b} s", f"{a} / {b}"],
                            [[r["scene"], r["vpls"], f"{r['error']:.4f}", f"{r[a]:.3f}",
                              f"{r[b]:.3f}", f"{r['ratio']:.2f}"] for r in ratios])
            lines.append("")
        ra, rb = error_ranges(recs, a, metric), error_ranges(recs, b, metric)
        for k in (k for k in ra if k in rb):
            mine = [r["ratio"] for r in ratios if (r["scene"], r["vpls"]) == k]
            if mine:
                lo, hi = min(mine), max(mine)
                verdict = (f"{b} is {lo:.2f}–{hi:.2f}x as fast as {a}" if lo != hi
                           else f"{b} is {lo:.2f}x as fast as {a}")
                lines.append(f"- {k[0]} ({k[1]} VPLs): {verdict} at equal {label}"
                             + (f"; {b} is never {target:g}x faster." if target and hi < target
                                else "."))
            else:
                better, other = (a, b) if ra[k][1] < rb[k][0] else (b, a)
                lines.append(f"- {k[0]} ({k[1]} VPLs): no common {label} (fronts: {a} "
                             f"{ra[k][0]:.4f}–{ra[k][1]:.4f}, {b} {rb[k][0]:.4f}–{rb[k][1]:.4f}): "
                             f"the least accurate front run of {better} is more accurate than the "
                             f"most accurate run of {other}.")
        if not ra or not rb:
            lines.append(methods_absent)
        lines.append("")
    return lines


def _answers(result: BenchResult) -> list[str]:
    recs = result.records
    lines = ["## The questions, answered from these measurements", ""]
    lines += _ratio_lines(recs, "lightcuts", "wspd", "Is WSPD ≥ 4× faster than Lightcuts at "
                          "equal error (the talk's claim)?", "(lightcuts or wspd was not run)", target=4.0)
    lines += _ratio_lines(recs, "octree-cut", "wspd", "Does WSPD beat its octree-cut ablation?",
                          "(octree-cut or wspd was not run)")
    exps = growth_exponents(recs)
    if exps:
        lines += ["### How does each method's cost grow with the number of VPLs?", "",
                  "Exponent k of time ∝ VPLs^k, least-squares over the growth sweep (each method at "
                  "its default; 1 = linear):", ""]
        lines += markdown_table(["scene", "method", "VPLs", "render exponent", "build exponent"],
                        [[e["scene"], e["method"], f"{e['vpls'][0]}–{e['vpls'][-1]}",
                          _fmt(e["render_exponent"], ".2f"), _fmt(e["build_exponent"], ".2f")]
                         for e in exps])
        lines.append("")
    return lines


def _growth_table(recs) -> list[str]:
    growth = [r for r in recs if r["sweep"] == "growth"]
    lines = markdown_table(["scene", "VPLs", "method", "render s", "build s", "rays/pixel",
                    "rel. RMSE", "p99 rel. error"],
                   [[r["scene"], r["vpls"], r["method"], f"{r['render_s']:.3f}",
                     f"{r['build_s']:.2f}", f"{r['shadow_rays_per_pixel']:.0f}",
                     _fmt(r["rel_rmse"]), _fmt(r["rel_err_p99"])] for r in growth])
    return lines + [""]


def _peer_lines(peers: list[dict]) -> list[str]:
    if not peers:
        return []
    lines = ["## The peer: shadow rays against Embree", "",
             "The same surface-to-VPL segments (camera hits to the scene's VPLs) traced by our "
             "any-hit kernel (median kernel time) and by Embree through embreex (median wall time "
             "of its occlusion query, all cores):", ""]
    rows = []
    for p in peers:
        e = p.get("embree")
        rows.append([p["scene"], p["triangles"], p["rays"], f"{p['mrays_per_s']:.2f}",
                     f"{e['mrays_per_s']:.2f}" if e else "not installed",
                     f"{e['our_speed_relative']:.2f}x" if e else "-",
                     f"{100 * e['agreement']:.3f}%" if e else "-"])
    lines += markdown_table(["scene", "triangles", "rays", "ours M rays/s", "Embree M rays/s",
                     "ours / Embree", "occlusion agrees"], rows)
    return lines + [""]


def records_csv(records: list[dict], columns: list[str] = CSV_COLUMNS) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in records:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in columns})
    return buf.getvalue()


def kept_block(path: Path, start: str, end: str, default: str) -> str:
    """The text between the markers start and end of an existing page (default when none)."""
    if path.is_file():
        text = path.read_text()
        if start in text and end in text:
            return text.split(start, 1)[1].split(end, 1)[0]
    return default


def _with_block(page: str, start: str, end: str, block: str) -> str:
    """page with the text between the markers replaced by block (appended when missing)."""
    if start in page and end in page:
        head, rest = page.split(start, 1)
        return head + start + block + end + rest.split(end, 1)[1]
    return page.rstrip("\n") + "\n\n" + start + block + end + "\n"


def write_results(path: Path, result: BenchResult, command: str) -> list[Path]:
    """docs/results.md (path) and its assets folder (path without suffix): charts, CSV, JSON.
    Every file is written to a temporary name first and renamed into place together."""
    from .charts import error_chart, growth_chart, heatmap_grid
    from .image import atomic_outputs
    folder = path.with_suffix("")
    folder.mkdir(exist_ok=True)
    names = asset_names(result)
    roles = list(names)
    paths = [path] + [folder / names[k] for k in roles]
    knob = [r for r in result.records if r["sweep"] == "knob"]
    with atomic_outputs(*paths) as tmps:
        tmp = dict(zip(roles, tmps[1:]))
        error_chart(knob, tmp["rmse"], "rel_rmse")
        error_chart(knob, tmp["p99"], "rel_err_p99")
        error_chart(knob, tmp["rays"], "rel_rmse", x="shadow_rays_per_pixel")
        if "growth" in tmp:
            growth_chart([r for r in result.records if r["sweep"] == "growth"], tmp["growth"])
        for scene in dict.fromkeys(m.scene for m in result.maps):
            maps = [m for m in result.maps if m.scene == scene]
            heatmap_grid(tmp[f"maps:{scene}"], f"{scene}, {maps[0].vpls} VPLs: each method at "
                         "its default", result.references[scene], maps)
        tmp["csv"].write_text(records_csv(result.records))
        tmp["json"].write_text(json.dumps({"meta": result.meta, "records": result.records,
                                           "peers": result.peers}, indent=1) + "\n")
        tmps[0].write_text(markdown(
            result, folder.name, names, command,
            kept_block(path, DISCUSSION_START, DISCUSSION_END, NO_DISCUSSION),
            kept_block(path, STABILITY_START, STABILITY_END, NO_STABILITY),
            kept_block(path, DEVICES_START, DEVICES_END, NO_DEVICES)))
    for stale in set(folder.glob("*.png")) - set(paths):     # charts of an earlier run's scenes
        if stale.name in ASSET_NAMES.values() or stale.name.startswith("maps-"):
            stale.unlink()
    return paths


STABILITY_CSV, STABILITY_JSON, WORST_CASES = "stability.csv", "stability.json", "worst-cases.png"


def worst_cases(result: BenchResult) -> list[tuple]:
    """Per method (not brute), the stress case of the largest relative RMSE: (maps, reference,
    label) for charts.worst_case_grid."""
    out = []
    for method in dict.fromkeys(m.method for m in result.maps):
        recs = [r for r in result.records if r["method"] == method]
        worst = max(recs, key=lambda r: r["rel_rmse"])
        maps = next(m for m in result.maps if m.method == method and m.scene == worst["scene"])
        out.append((maps, result.references[worst["scene"]],
                    f"rel. RMSE {worst['rel_rmse']:.3g}, p99 {worst['rel_err_p99']:.3g}"))
    return out


def stability_block(result: BenchResult, assets: str, command: str, worst: list[tuple]) -> str:
    """The Stability section; worst: worst_cases(result)."""
    meta, recs = result.meta, result.records
    lines = ["", "## Stability: where the methods fail", "",
             f"Generated by `{command}` on {meta['date']} ({meta['bench_s'] / 60:.1f} minutes, "
             f"{meta['device']}). Every stress case of `scenes/stress/` (described in "
             "`scenes/stress/make_stress.py`) rendered with each method at its default on the "
             "case's own VPL set, against brute force on the same VPLs. *finite*: no NaN, no "
             "infinity, no negative radiance; *max error*: the largest |test − reference| over "
             "the pixels and channels, as a fraction of the reference's maximum (in radiance where "
             "the reference is black, whose relative errors are then 0 or infinite). Every run: "
             f"[{assets}/{STABILITY_CSV}]({assets}/{STABILITY_CSV}).", ""]
    lines += markdown_table(
        ["case", "triangles", "VPLs", "pixels", "method", "render s", "clusters/pixel",
         "rel. RMSE", "p99 rel. error", "max error", "finite"],
        [[r["scene"], r["triangles"], r["vpls"], r["resolution"], r["method"],
          f"{r['render_s']:.3f}", f"{r['clusters_mean']:.0f}", _fmt(r["rel_rmse"]),
          _fmt(r["rel_err_p99"]), f"{r['max_abs_error']:.3g}",
          "yes" if r["finite"] and r["nonnegative"] else "**no**"] for r in recs])
    if worst:
        lines += ["", "Each method's worst case:", ""]
        lines += [f"- {m.method}: `{m.scene}` ({label})" for m, _, label in worst]
        lines += ["", f"![each method's worst stress case]({assets}/{WORST_CASES})"]
    return "\n".join(lines) + "\n"


def write_stability(path: Path, result: BenchResult, command: str) -> list[Path]:
    """The stability section of the results page (path; the page is created when missing, the
    rest of it is kept) and, in its assets folder, the worst-case pictures, CSV and JSON."""
    from .charts import worst_case_grid
    worst = worst_cases(result)
    files = {STABILITY_CSV: lambda f: f.write_text(records_csv(result.records, STABILITY_COLUMNS)),
             STABILITY_JSON: lambda f: f.write_text(json.dumps(
                 {"meta": result.meta, "records": result.records}, indent=1) + "\n")}
    if worst:                          # brute force alone: nothing to picture
        files[WORST_CASES] = lambda f: worst_case_grid(f, worst)
    return write_section(path, STABILITY_START, STABILITY_END,
                         stability_block(result, path.with_suffix("").name, command, worst), files)


def write_section(path: Path, start: str, end: str, block: str, files: dict) -> list[Path]:
    """The results page (path) with the section between the markers start and end replaced by
    block (the page is created when missing, the rest of it is kept), and the files of the
    assets folder, {name: writer(temporary path)}; all renamed into place together."""
    from .image import atomic_outputs
    folder = path.with_suffix("")
    folder.mkdir(exist_ok=True)
    paths = [path] + [folder / name for name in files]
    page = path.read_text() if path.is_file() else (
        "# Results: speed against accuracy\n\n(The main results are not measured yet: run "
        "`wspd-cl bench`.)\n")
    with atomic_outputs(*paths) as tmps:
        for writer, tmp in zip(files.values(), tmps[1:]):
            writer(tmp)
        tmps[0].write_text(_with_block(page, start, end, block))
    return paths


DEVICES_CSV, DEVICES_JSON = "devices.csv", "devices.json"
DEVICES_COLUMNS = ["scene", "triangles", "method", "knob", "vpls", "resolution", "label", "device",
                   "n_devices", "repeats", "render_s", "pixels_per_s", "shadow_rays_per_pixel",
                   "pixel_share", "rel_rmse_vs_first_device",
                   "pixels_differing"]


def devices_block(result, assets: str, command: str) -> str:
    """The Devices section from a bench_devices.DeviceBenchResult."""
    meta, renders = result.meta, result.renders
    singles = [d["label"] for d in meta["devices"]]
    sets = list(dict.fromkeys(r["label"] for r in renders))
    methods = list(dict.fromkeys(r["method"] for r in renders))
    plan = meta["plan"]
    lines = ["", "## Devices", "",
             f"Generated by `{command}` on {meta['date']} ({meta['bench_s'] / 60:.1f} minutes); "
             f"machine: {meta['cpu']}, {meta['logical_cpus']} logical CPUs. Per scene one BVH "
             "and one VPL set (drawn on the first device) serve every device and method; each "
             f"method at its default, {plan['resolution'][0]}x{plan['resolution'][1]} pixels, "
             f"render time = median of {plan['repeat']} runs. Several devices at once share one "
             "queue of pixel batches (dynamic load balancing). Every run: "
             f"[{assets}/{DEVICES_CSV}]({assets}/{DEVICES_CSV}), "
             f"[{assets}/{DEVICES_JSON}]({assets}/{DEVICES_JSON}).", ""]
    lines += [f"- **{d['label']}**: {d['device']}, {d['version']}, driver {d['driver']}, "
              f"{d['compute_units']} compute units" for d in meta["devices"]]
    lines += ["", "Kernel build, every `kernels/*.cl` file in a new context (cold: in a fresh "
              "process with pyopencl's and PoCL's caches off; cached: as a later run builds "
              "them):", ""]
    lines += markdown_table(["device", "files", "cold s", "cached s"],
                            [[b["label"], b["files"], f"{b['cold_build_s']:.2f}",
                              f"{b['cached_build_s']:.2f}"] for b in result.builds])
    for scene in dict.fromkeys(r["scene"] for r in renders):
        recs = [r for r in renders if r["scene"] == scene]
        rays = {r["label"]: r for r in result.rays if r["scene"] == scene}
        lines += ["", f"**{scene}** ({recs[0]['triangles']} triangles, {recs[0]['vpls']} VPLs): "
                  "render seconds" + (f"; shadow-ray throughput of the any-hit kernel on "
                  f"{next(iter(rays.values()))['rays']} surface-to-VPL rays" if rays else ""), ""]
        rows = []
        for dset in sets:
            by = {r["method"]: r for r in recs if r["label"] == dset}
            rows.append([dset, *(f"{by[m]['render_s']:.3f}" if m in by else "" for m in methods),
                         f"{rays[dset]['mrays_per_s']:.2f} M/s" if dset in rays else "—"])
        lines += markdown_table(["device", *methods, "shadow rays"], rows)
    if len(singles) > 1:
        lines += ["", "All devices together against each alone (pixels per second; *gain*: "
                  "together / the fastest alone; *shares*: the pixels each device took):", ""]
        rows = []
        for r in (r for r in renders if r["n_devices"] > 1):
            alone = {a["label"]: a["pixels_per_s"] for a in renders if a["n_devices"] == 1
                     and (a["scene"], a["method"]) == (r["scene"], r["method"])}
            rows.append([r["scene"], r["method"], *(f"{alone[d]:.0f}" for d in singles),
                         f"{r['pixels_per_s']:.0f}", f"{r['pixels_per_s'] / max(alone.values()):.2f}x",
                         " / ".join(f"{100 * r['pixel_share'].get(d, 0):.0f}%" for d in singles)])
        lines += markdown_table(["scene", "method", *(f"{d} alone" for d in singles),
                                 "together", "gain", "shares"], rows)
    others = [r for r in renders if r["label"] != singles[0]]
    if others:
        worst = max(others, key=lambda r: _nan_last(r["rel_rmse_vs_first_device"]))
        most = max(others, key=lambda r: r["pixels_differing"])
        w, h = plan["resolution"]
        lines += ["", f"Images against {singles[0]}'s (same VPLs, same BVH): the largest relative "
                  f"RMSE is {worst['rel_rmse_vs_first_device']:.2g} ({worst['scene']}, "
                  f"{worst['method']}, {worst['label']}, {worst['pixels_differing']} pixels "
                  "differing by more than 0.1 % of the image's maximum); at most "
                  f"{most['pixels_differing']} of {w * h} pixels differ that much ({most['scene']}, "
                  f"{most['method']}, {most['label']}); per run in the CSV."]
    return "\n".join(lines) + "\n"


def _nan_last(x: float) -> float:
    """x, with NaN as the largest value (for max over errors)."""
    return math.inf if math.isnan(x) else x


def write_devices(path: Path, result, command: str) -> list[Path]:
    """The Devices section of the results page (the rest is kept) and devices.csv / .json."""
    rows = [{**r, "pixel_share": "; ".join(f"{d}={v:.3f}" for d, v in r["pixel_share"].items())}
            for r in result.renders]
    files = {DEVICES_CSV: lambda f: f.write_text(records_csv(rows, DEVICES_COLUMNS)),
             DEVICES_JSON: lambda f: f.write_text(json.dumps(
                 {"meta": result.meta, "builds": result.builds, "renders": result.renders,
                  "rays": result.rays}, indent=1) + "\n")}
    return write_section(path, DEVICES_START, DEVICES_END,
                         devices_block(result, path.with_suffix("").name, command), files)
