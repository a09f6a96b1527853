"""The truth section of the results page, written by `wspd-cl bench --truth`: the VPL method's
bias against Mitsuba's path-traced truth (VPL count, clamp), every method and Mitsuba's path
tracer on one chart of FLIP against time per scene, who is faster at equal FLIP, and every run
as truth.csv / .json in the assets folder."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .analysis import front, time_at_error
from .report import (TRUTH_END, TRUTH_START, json_text, markdown_table, number, records_csv,
                     write_section)
from .against_truth import FLIP_AIM, TruthBenchResult

TRUTH_CSV, TRUTH_JSON, TRUTH_CHART, TRUTH_IMAGES = ("truth.csv", "truth.json",
                                                    "truth-flip-time.png", "truth-images.png")
COLUMNS = ["sweep", "scene", "method", "knob", "vpls", "clamp", "spp", "resolution", "seconds",
           "render_s", "rel_rmse", "rel_rmse_less_noise", "rel_err_p99", "flip", "energy_ratio",
           "truth_noise"]
VPL_SWEEPS = ("vpls", "method")


def _vpl_points(recs: list[dict], scene: str) -> list[dict]:
    return [r for r in recs if r["scene"] == scene and r["sweep"] in VPL_SWEEPS]


def _mitsuba_points(recs: list[dict], scene: str) -> list[dict]:
    return [r for r in recs if r["scene"] == scene and r["sweep"] == "mitsuba"]


def vpl_needs(recs: list[dict], scene: str) -> str:
    """The one-line answer: the fewest VPLs whose brute force reaches FLIP_AIM at the scene's
    clamp, and the clamp of least FLIP in the clamp sweep."""
    counts = sorted((r["vpls"], r["flip"], r["clamp"]) for r in recs
                    if r["scene"] == scene and r["sweep"] == "vpls")
    clamps = sorted((r["flip"], r["clamp"], r["vpls"]) for r in recs
                    if r["scene"] == scene and r["sweep"] == "clamp")
    reach = [c for c in counts if c[1] <= FLIP_AIM]
    if reach:
        head = (f"FLIP ≤ {FLIP_AIM} from {reach[0][0]:,} VPLs at clamp {reach[0][2]:g} "
                f"(FLIP {reach[0][1]:.3f})")
    else:
        best = min(counts, key=lambda c: c[1])
        head = (f"FLIP {FLIP_AIM} not reached up to {counts[-1][0]:,} VPLs at clamp "
                f"{counts[-1][2]:g} (best {best[1]:.3f} at {best[0]:,})")
    if clamps:
        f, c, n = clamps[0]
        head += f"; of the clamps at {n:,} VPLs, {c:g} gives the least FLIP ({f:.3f})"
    return head


def equal_flip(recs: list[dict], scene: str, levels: int = 3) -> list[dict]:
    """Time of the fastest VPL method (any method, any VPL count) and of Mitsuba's path tracer
    at equal FLIP against the truth, at FLIP_AIM and at `levels` FLIPs log-spaced over the range
    both reach. ratio = Mitsuba's time / the VPL time (> 1: the VPL method is faster)."""
    vpl = [(r["seconds"], r["flip"]) for r in _vpl_points(recs, scene)]
    mit = [(r["seconds"], r["flip"]) for r in _mitsuba_points(recs, scene)]
    fv, fm = front(vpl), front(mit)
    if not fv or not fm:
        return []
    lo, hi = max(fv[-1][1], fm[-1][1]), min(fv[0][1], fm[0][1])
    wanted = list(np.geomspace(lo, hi, levels)) if lo < hi else []
    if lo <= FLIP_AIM <= hi:
        wanted.append(FLIP_AIM)
    out = []
    for e in sorted(set(wanted), reverse=True):
        tv, tm = time_at_error(vpl, e), time_at_error(mit, e)
        if tv and tm:
            by = min((r for r in _vpl_points(recs, scene) if r["flip"] <= e * (1 + 1e-9)),
                     key=lambda r: r["seconds"])
            out.append({"scene": scene, "flip": float(e), "vpl_s": tv, "mitsuba_s": tm,
                        "ratio": tm / tv, "vpl_method": f"{by['method']} {by['vpls']:,} VPLs"})
    return out


def _verdict(recs: list[dict], scene: str, rows: list[dict]) -> str:
    """Who is faster at equal FLIP on scene, as one sentence (rows: equal_flip's)."""
    vpl = front([(r["seconds"], r["flip"]) for r in _vpl_points(recs, scene)])
    mit = front([(r["seconds"], r["flip"]) for r in _mitsuba_points(recs, scene)])
    if not rows:
        if vpl and mit and vpl[-1][1] > mit[0][1]:
            return (f"Mitsuba's path tracer at its fewest spp ({mit[0][0]:.2f} s, FLIP "
                    f"{mit[0][1]:.3f}) is already more accurate than any VPL image (best FLIP "
                    f"{vpl[-1][1]:.3f}): the VPL bias is above the path tracer's noise")
        return "the FLIP ranges do not overlap"
    wins = [r for r in rows if r["ratio"] > 1]
    span = f"{min(r['ratio'] for r in rows):.2g}–{max(r['ratio'] for r in rows):.2g}x"
    if len(wins) == len(rows):
        return ("the VPL methods are faster at every shared FLIP level "
                f"(Mitsuba's time / theirs {span}); their best FLIP is {vpl[-1][1]:.3f}")
    if not wins:
        return ("Mitsuba's path tracer is faster at every shared FLIP level (Mitsuba's "
                f"time / the VPL methods' {span})")
    return (f"the VPL methods are faster down to FLIP {min(r['flip'] for r in wins):.3f},"
            f" Mitsuba below (Mitsuba's time / theirs {span})")


def truth_block(result: TruthBenchResult, assets: str, command: str) -> str:
    meta, recs = result.meta, result.records
    plan = meta["plan"]
    scenes = list(result.truths)
    w, h = plan["resolution"]
    lines = ["", "## Against the path-traced truth (Mitsuba 3)", "",
             f"Generated by `{command}` on {meta['date']} ({meta['bench_s'] / 60:.1f} minutes, "
             f"{meta['device']}; Mitsuba {meta['mitsuba_version']} `{meta['mitsuba_variant']}`, "
             f"{meta['mitsuba_variant_why']}). The truth is Mitsuba's `path` integrator on the "
             "converted scene (`wspd-cl truth`: same triangles, two-sided diffuse surfaces, "
             "one-sided area emitters, the same pixel-centre camera rays, max_depth = bounces + 2, "
             f"no Russian roulette) at {plan['truth_spp']:,} spp, {w}x{h} pixels, the scenes' own "
             "bounces; for a scene with mirrors, glass or cut-outs (the gallery) our diffuse-depth "
             "path tracer in its place (wspd_cl/truth/integrator.py: bounces + 1 diffuse "
             "vertices, delta bounces not counted, the same estimate as `path` without them; "
             "its rows say `Mitsuba path` too). Our renders are at one gather point per pixel, "
             "so glass, whose Fresnel choice is one per gather point, is noise in them "
             "(`python -m wspd_cl.tools.surface_measure --truth` compares at 16). Its noise "
             "(relative RMSE against the exact image, estimated from two independent halves "
             "of its samples) is the floor below which no error can be measured; *rel. RMSE "
             "less noise* takes it out in quadrature. Times: ours = VPL generation + G-buffer "
             "+ the method's build + shading on the device above (BVH and "
             "kernel builds excluded); Mitsuba's = its render on the same 2 cores (scene load "
             "and kernel compilation excluded: the second of two runs at each spp); ours run "
             "once each. FLIP: HDR-FLIP against the truth. "
             f"Every run: [{assets}/{TRUTH_CSV}]({assets}/{TRUTH_CSV}).", ""]
    lines += markdown_table(["scene", "truth spp", "truth noise", "truth render s"],
                            [[s, f"{t['spp']:,}", f"{t['noise']:.2%}",
                              f"{t['render_s']:.0f}" + (" (cached)" if t["cached"] else "")]
                             for s, t in result.truths.items()])
    direct = [r for r in recs if r["sweep"] == "direct"]
    if direct:
        lines += ["", f"Direct light only (bounces 0): brute force over {direct[0]['vpls']:,} VPLs "
                  f"at clamp {direct[0]['clamp']:g} against a direct-light truth of "
                  f"{plan['direct_spp']:,} spp (aim: rel. RMSE ≤ 2 × the truth's noise):", ""]
        lines += markdown_table(["scene", "rel. RMSE", "truth noise", "ratio", "FLIP",
                                 "energy / truth"],
                                [[r["scene"], f"{r['rel_rmse']:.2e}", f"{r['truth_noise']:.2e}",
                                  f"{r['rel_rmse'] / r['truth_noise']:.2f}"
                                  if r["truth_noise"] else "-", number(r["flip"]),
                                  f"{r['energy_ratio']:.4f}"] for r in direct])
    lines += ["", "### The VPL method's own bias: brute force against the truth", "",
              "How many VPLs and which clamp a scene needs (brute force, no clustering error; "
              f"aim FLIP ≤ {FLIP_AIM}):", ""]
    lines += [f"- **{s}**: {vpl_needs(recs, s)}." for s in scenes]
    lines += [""]
    bias = [r for r in recs if r["sweep"] in ("vpls", "clamp")]
    lines += markdown_table(
        ["scene", "sweep", "VPLs", "clamp", "rel. RMSE", "less noise", "p99 rel. error", "FLIP",
         "energy / truth", "seconds"],
        [[r["scene"], "VPL count" if r["sweep"] == "vpls" else "clamp", f"{r['vpls']:,}",
          f"{r['clamp']:g}", number(r["rel_rmse"]), number(r["rel_rmse_less_noise"]),
          number(r["rel_err_p99"]), number(r["flip"]), f"{r['energy_ratio']:.4f}",
          f"{r['seconds']:.2f}"] for r in bias])
    lines += ["", "### Every method and the path tracer: FLIP against time", "",
              f"![FLIP against the truth against time, per scene]({assets}/{TRUTH_CHART})", "",
              "Each method at its defaults over the VPL counts (the same VPL sets for every "
              "method), Mitsuba's path tracer over spp. At equal FLIP, the times of both sides "
              "interpolated log-log on their fronts (the VPL front: every method at every VPL "
              "count), the levels spread over the FLIP range both reach:", ""]
    rows = [row for s in scenes for row in equal_flip(recs, s)]
    lines += markdown_table(["scene", "FLIP", "fastest VPL run at or below it", "VPL s",
                             "Mitsuba s", "Mitsuba s / VPL s"],
                            [[r["scene"], f"{r['flip']:.3f}", r["vpl_method"], f"{r['vpl_s']:.2f}",
                              f"{r['mitsuba_s']:.2f}", f"{r['ratio']:.2f}x"] for r in rows])
    lines += [""] + [f"- {s}: {_verdict(recs, s, [r for r in rows if r['scene'] == s])}."
                     for s in scenes]
    default_n = plan["clamp_vpls"]
    lines += ["", f"Every method at its defaults with {default_n:,} VPLs (total error = clustering "
              "+ VPL bias) and Mitsuba at each spp:", ""]
    table = [r for r in recs if (r["sweep"] in VPL_SWEEPS and r["vpls"] == default_n)
             or r["sweep"] == "mitsuba"]
    lines += markdown_table(["scene", "renderer", "VPLs / spp", "seconds", "rel. RMSE",
                             "less noise", "p99 rel. error", "FLIP"],
                            [[r["scene"], r["method"] if r["method"] != "mitsuba" else
                              "Mitsuba path", f"{r['vpls']:,}" if r["vpls"] else f"{r['spp']} spp",
                              f"{r['seconds']:.2f}", number(r["rel_rmse"]),
                              number(r["rel_rmse_less_noise"]), number(r["rel_err_p99"]),
                              number(r["flip"])] for r in table])
    lines += ["", f"![the truth, brute force and Mitsuba at equal time]({assets}/{TRUTH_IMAGES})"]
    return "\n".join(lines) + "\n"


def flip_time_chart(recs: list[dict], path) -> None:
    """FLIP against seconds, log-log, one panel per scene: a line per VPL method over the VPL
    counts (points labelled with the count), Mitsuba's over spp."""
    from .charts import COLOURS, MARKERS, _figure
    scenes = list(dict.fromkeys(r["scene"] for r in recs))
    fig, axes = _figure(len(scenes))
    for ax, scene in zip(axes, scenes):
        pts = _vpl_points(recs, scene)
        for method in dict.fromkeys(r["method"] for r in pts):
            rows = sorted((r["seconds"], r["flip"], r["vpls"]) for r in pts if r["method"] == method)
            ax.plot([p[0] for p in rows], [p[1] for p in rows], marker=MARKERS.get(method, "o"),
                    color=COLOURS.get(method), label=method)
            if method == "brute":
                for t, f, n in rows:
                    ax.annotate(f"{n // 1000}k" if n >= 1000 else str(n), (t, f),
                                textcoords="offset points", xytext=(4, 4), fontsize=7)
        mit = sorted((r["seconds"], r["flip"], r["spp"]) for r in _mitsuba_points(recs, scene))
        ax.plot([p[0] for p in mit], [p[1] for p in mit], marker="*", color="black",
                label="Mitsuba path tracer")
        for t, f, spp in mit:
            ax.annotate(f"{spp} spp", (t, f), textcoords="offset points", xytext=(4, -10),
                        fontsize=7)
        ax.axhline(FLIP_AIM, color="grey", ls=":", lw=1)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("seconds to the image (ours: VPLs + G-buffer + build + shading)")
        ax.set_ylabel("FLIP (HDR) against the truth")
        ax.set_title(scene, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, format="png")


def truth_images(result: TruthBenchResult, path) -> None:
    """Per scene (a row): the truth, brute force at clamp_vpls VPLs, and the Mitsuba run
    closest in time to that brute force."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from .charts import _exposure, _image_cell
    scenes = list(result.truths)
    n = result.meta["plan"]["clamp_vpls"]
    fig = Figure(figsize=(3.2 * 3, 3.4 * len(scenes)), dpi=100)
    grid = fig.add_gridspec(len(scenes), 3)
    for row, scene in enumerate(scenes):
        images = result.images[scene]
        exposure = _exposure(images["truth"])
        brute = next(r for r in result.records if r["scene"] == scene and r["sweep"] == "vpls"
                     and r["vpls"] == n)
        _image_cell(fig, grid[row, 0], images["truth"], exposure,
                    f"{scene}: truth, {result.truths[scene]['spp']:,} spp")
        _image_cell(fig, grid[row, 1], images["brute"], exposure,
                    f"brute {n // 1000}k VPLs: {brute['seconds']:.1f} s, FLIP {brute['flip']:.3f}")
        if "mitsuba" in images:
            m = images["mitsuba_record"]
            _image_cell(fig, grid[row, 2], images["mitsuba"], exposure,
                        f"Mitsuba {m['spp']} spp: {m['seconds']:.1f} s, FLIP {m['flip']:.3f}")
    fig.tight_layout()
    fig.savefig(path, format="png", bbox_inches="tight")


README_START = ("<!-- truth figures: written by wspd-cl bench --truth from "
                "docs/results/truth.json; do not edit by hand -->")
README_END = "<!-- /truth figures -->"


def readme_block(data: dict, page: str = "docs/results.md") -> str:
    """The README's truth lines from truth.json's content: per scene, the VPLs and clamp the
    scene needs and who is faster at equal FLIP against the truth."""
    meta, recs = data["meta"], data["records"]
    w, h = meta["plan"]["resolution"]
    lines = ["", f"Against Mitsuba 3's path-traced truth (`wspd-cl bench --truth`, {meta['date']}, "
             f"{w}x{h} pixels, FLIP against the truth; [{page}]({page}#against-the-path-traced-"
             "truth-mitsuba-3) has the chart and every run):", ""]
    for scene, t in data["truths"].items():
        rows = equal_flip(recs, scene)
        lines += [f"- **{scene}** (truth noise {t['noise']:.2%} at {t['spp']:,} spp): "
                  f"{vpl_needs(recs, scene)}. {_capital(_verdict(recs, scene, rows))}."]
    return "\n".join(lines) + "\n\n"


def _capital(text: str) -> str:
    return text[:1].upper() + text[1:]


def write_readme_truth(readme: Path, truth_json: Path) -> bool:
    """Rewrite the README's truth block from truth_json; False when it has none."""
    from .readme_figures import write_readme_block
    return write_readme_block(readme, README_START, README_END, truth_json, readme_block)


def write_truth(path: Path, result: TruthBenchResult, command: str) -> list[Path]:
    """The truth section of the results page (the rest of the page is kept) and its files."""
    files = {TRUTH_CSV: lambda f: f.write_text(records_csv(result.records, COLUMNS)),
             TRUTH_JSON: lambda f: f.write_text(json_text({"meta": result.meta,
                                                           "truths": result.truths,
                                                           "records": result.records})),
             TRUTH_CHART: lambda f: flip_time_chart(result.records, f),
             TRUTH_IMAGES: lambda f: truth_images(result, f)}
    return write_section(path, TRUTH_START, TRUTH_END,
                         truth_block(result, path.with_suffix("").name, command), files)
