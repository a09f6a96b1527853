"""The README's figures block: the headline table at the defaults and the equal-error verdicts,
generated from the bench's records (docs/results/runs.json) and written between the markers
FIGURES_START and FIGURES_END of README.md, so that the README never quotes a figure by hand.

`wspd-cl bench` rewrites the block whenever it writes the checkout's docs/results.md;
`python -m wspd_cl.bench.readme_figures` rewrites it from the runs.json already there."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from ..errors import UserError
from .report import with_block, markdown_table, number
from .results_page import verdict_lines

FIGURES_START = ("<!-- figures: written by wspd-cl bench from docs/results/runs.json "
                 "(python -m wspd_cl.bench.readme_figures); do not edit by hand -->")
FIGURES_END = "<!-- /figures -->"
SCENE_LABELS = {"cornell_box": "Cornell box", "sphere_hall": "sphere hall", "lamp_city": "lamp city"}


def figures_block(runs: dict, page: str = "docs/results.md") -> str:
    """The block's markdown from runs.json's content ({"meta", "records", ...}): per scene, at
    the largest VPL count of the knob sweep, every method at its default (render seconds of the
    shading phase, speed-up over brute force, rays per pixel, relative RMSE, p99 per-pixel
    error, shadow-ray share), then the verdicts of WSPD against Lightcuts and its ablation, and of
    wspd-lit and wspd-tiles against Lightcuts, at equal error; page: the results page the block links to."""
    meta, recs = runs["meta"], [r for r in runs["records"] if r["sweep"] == "knob"]
    if not recs:
        return "\n(Not measured yet: run `wspd-cl bench`.)\n"
    rows, sizes = [], set()
    for scene in dict.fromkeys(r["scene"] for r in recs):
        n = max(r["vpls"] for r in recs if r["scene"] == scene)
        mine = [r for r in recs if r["scene"] == scene and r["vpls"] == n
                and (r["default"] or r["method"] == "brute")]
        sizes.add((n, mine[0]["resolution"]))
        rows += [[SCENE_LABELS.get(scene, scene), r["method"] + (
                  f" ({r['knob_name']} {r['knob']:g})" if r["knob"] is not None else ""),
                  f"{r['render_s']:.2f}", f"{r['speedup']:.0f}x", f"{r['shadow_rays_per_pixel']:.0f}",
                  number(r["rel_rmse"]), number(r["rel_err_p99"], ".3f"),
                  f"{100 * r['shadow_ray_share']:.0f} %"] for r in mine]
    size = "; ".join(f"{n} VPLs, {res} pixels" for n, res in sorted(sizes))
    lines = ["", f"Measured by `wspd-cl bench` on {meta['date']}: {meta['device']}, "
             f"{meta['logical_cpus']} logical CPUs ({meta['cpu']}); each method at its default, "
             f"{size}, errors against brute force over the same VPLs; render seconds of the "
             f"shading phase, structure builds extra ([{page}]({page}) has them, and every "
             "setting):", ""]
    lines += markdown_table(["scene", "method", "render s", "speedup", "rays/pixel", "rel. RMSE",
                             "p99 error", "shadow-ray share"], rows)
    for a, b, question, target in (("lightcuts", "wspd", "WSPD against Lightcuts (the talk "
                                    "claims ≥ 4x at comparable quality)", 4.0),
                                   ("octree-cut", "wspd", "WSPD against its octree-cut ablation",
                                    None),
                                   ("lightcuts", "wspd-lit", "The lighting-aware wspd-lit against "
                                    "Lightcuts (its aim: ≥ 1.5x)", 1.5),
                                   ("lightcuts", "wspd-tiles", "wspd-tiles (pixel × light pairs, "
                                    "shared visibility) against Lightcuts (its aim: ≥ 4x)", 4.0)):
        verdicts = [line for metric, label in (("rel_rmse", "relative RMSE"),
                                               ("rel_err_p99", "p99 per-pixel error"))
                    for line in verdict_lines(recs, a, b, metric, label, target)]
        if verdicts:
            lines += ["", f"{question}, at equal error on each method's error-time front:", ""]
            lines += verdicts
    return "\n".join(lines) + "\n\n"


def write_readme_block(readme: Path, start: str, end: str, source_json: Path, block) -> bool:
    """Rewrite readme's block between the markers start and end, atomically, as
    block(source_json's content, the results page's path relative to readme); False (nothing
    written) when the README has no such block."""
    from ..image import atomic_outputs
    text = readme.read_text()
    if start not in text or end not in text:
        return False
    try:
        data = json.loads(source_json.read_text())
    except (OSError, ValueError) as exc:
        raise UserError(f"{source_json}: cannot read the bench's records ({exc})") from None
    page = source_json.parent.with_suffix(".md").relative_to(readme.parent).as_posix()
    with atomic_outputs(readme) as (tmp,):
        tmp.write_text(with_block(text, start, end, block(data, page)))
    return True


def write_readme_figures(readme: Path, runs_json: Path) -> bool:
    """Rewrite readme's figures block from runs_json; False when the README has none."""
    return write_readme_block(readme, FIGURES_START, FIGURES_END, runs_json, figures_block)


def main(argv: list[str]) -> int:
    root = Path.cwd()
    readme = Path(argv[0]) if argv else root / "README.md"
    runs = Path(argv[1]) if len(argv) > 1 else readme.parent / "docs" / "results" / "runs.json"
    try:
        if not write_readme_figures(readme, runs):
            raise UserError(f"{readme}: no figures block (the markers {FIGURES_START!r} and "
                            f"{FIGURES_END!r})")
    except (UserError, OSError) as exc:
        print(f"wspd-cl: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote the figures block of {readme} from {runs}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
