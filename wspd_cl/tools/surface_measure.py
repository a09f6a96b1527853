"""What surfaces beyond Lambertian (textures, shading normals, mirrors, glass, cut-outs) cost the
scenes that have none: the bundled scenes rendered by this checkout and by a base commit from
before them, interleaved, on the same device, in one run.

    python -m wspd_cl.tools.surface_measure [--base REV | --base-dir DIR] [--repeat K]
        [--warm-ups K] [--scenes A,B] [--method M] [--vpls N] [--resolution WxH]
    python -m wspd_cl.tools.surface_measure --truth [--spp N] [--vpls N] [--resolution WxH]

For each scene and both checkouts: `wspd-cl render` (the default method at its defaults, the
scene's seed) K times in alternation, each a process of its own, its --stats read back. Prints
the medians of the time to image (scene load to image, without the kernel build: the programs
are cached by the OpenCL runtime after the first run) and of the shading (render_s), their
ratio (this checkout over the base), and whether the two images are the same bit for bit.
The base checkout is the base commit's files (`git archive`) in a temporary folder, removed at
the end; this checkout is the source checkout of the scenes (scenes/ beside the package, or in
the current folder). About 10 minutes with the defaults on 2 cores.

--truth: the gallery (mirror, glass) against two Mitsuba truths of the same bounces, the full
one (wspd_cl/truth/integrator.py, as `wspd-cl truth` renders it) and the one of the paths a VPL
renderer can represent (vpl_paths: none whose gather point gets its light through a delta
bounce), at 32x32 and --spp samples per pixel: brute force and the default method over --vpls
VPLs at --gather gather points per pixel (against the box-filtered truths), FLIP and relative
RMSE against each, and the share of the truth's energy that a VPL
renderer misses by construction. About 10 minutes.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from .common import measured_scene, names, open_device, scene_file, tool_parser

SCENES = ("cornell_box", "sphere_hall", "lamp_city")
TIMES = ("scene_load_s", "bvh_build_s", "vpl_generation_s", "gbuffer_s", "method_build_s",
         "render_s")


def this_checkout() -> Path:
    """The source checkout measured as "this": the folder of the bundled scenes."""
    return scene_file("cornell_box").resolve().parent.parent


def render(checkout: Path, scene: Path, out: Path, vpls: int, resolution: str,
           extra: list[str] = ()) -> dict:
    """One render by the checkout's own code (python -m wspd_cl run from it): its stats."""
    stats = out.with_suffix(".json")
    subprocess.run([sys.executable, "-m", "wspd_cl", "render", str(scene),
                    "-o", str(out), "--vpls", str(vpls), "--resolution", resolution, "-q",
                    "--stats", str(stats), *extra], cwd=checkout, check=True)
    return json.loads(stats.read_text())


def truth_comparison(spp: int, vpls: int, resolution: tuple[int, int], gather: int,
                     device=None) -> list[dict]:
    """The --truth part (see the module's docstring): its rows, printed."""
    import mitsuba as mi

    from ..images.metrics import compare_images
    from ..methods import DEFAULT_METHOD, make_method
    from ..scene.loader import load_scene
    from ..truth.mitsuba import MitsubaTruth

    scene = load_scene(scene_file("gallery"))
    s = scene.settings
    device = open_device(device)
    pixel_filter = "box" if gather > 1 else "centre"
    print(f"gallery, {resolution[0]}x{resolution[1]}, {s.max_bounces} bounces, truths of {spp} spp "
          f"({pixel_filter} filter), {vpls} VPLs, {gather} gather points per pixel")
    rows = []
    for bounces in (0, s.max_bounces):
        truth = MitsubaTruth(scene, resolution, bounces, pixel_filter)
        full = truth(spp, seed=1)
        truth.integrator = _vpl_paths_integrator(mi, bounces)
        vpl_truth = truth(spp, seed=2)
        missing = 1 - float(vpl_truth.image.sum() / full.image.sum())
        print(f"bounces {bounces}: truth noise {full.noise:.4f} / {vpl_truth.noise:.4f} (full / "
              f"VPL paths); energy a VPL renderer cannot represent: {100 * missing:.1f} %")
        ms = measured_scene(device, scene, vpls, resolution, seed=s.seed, max_bounces=bounces,
                            clamp=s.clamp if bounces else 1e-4)
        for method in ("brute", DEFAULT_METHOD):
            r = ms.render(make_method(method, seed=s.seed), spp=gather)
            a, b = compare_images(full.image, r.image), compare_images(vpl_truth.image, r.image)
            rows.append({"bounces": bounces, "method": method, "missing": missing,
                         "full": a, "vpl_paths": b})
            print(f"  {method}: FLIP {a['flip']:.4f} / {b['flip']:.4f}, rel. RMSE "
                  f"{a['relative_rmse']:.4f} / {b['relative_rmse']:.4f} (full / VPL paths)")
    return rows


def _vpl_paths_integrator(mi, bounces: int):
    from ..device.kernel_constants import MAX_SPECULAR_DEPTH
    from ..truth.integrator import register
    return mi.load_dict({"type": register(), "max_diffuse": bounces + 1,
                         "max_specular": MAX_SPECULAR_DEPTH, "vpl_paths": True})


def parser() -> argparse.ArgumentParser:
    p = tool_parser("wspd_cl.tools.surface_measure", __doc__)
    p.add_argument("--base", default="8435b31", help="the commit before surfaces (default 8435b31)")
    p.add_argument("--base-dir", default=None,
                   help="a checkout on disk to measure as the base instead of --base's commit")
    p.add_argument("--method", default=None,
                   help="the method both checkouts render (default: each one's default)")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--warm-ups", type=int, default=1,
                   help="renders of each checkout before the measured ones (default 1)")
    p.add_argument("--scenes", type=names, default=list(SCENES))
    p.add_argument("--vpls", type=int, default=100000)
    p.add_argument("--resolution", default=None, help="default 128x128, with --truth 32x32")
    p.add_argument("--truth", action="store_true", help="the gallery against the two truths")
    p.add_argument("--spp", type=int, default=8192, help="--truth: the truths' samples per pixel")
    p.add_argument("--gather", type=int, default=16, help="--truth: our gather points per pixel "
                   "(glass's Fresnel choice is one per gather point: at 1 the glass is noise)")
    return p


def base_checkout(root: Path, rev: str, folder: Path) -> Path:
    """The files of commit rev of the repository at root, extracted into folder (git archive):
    a checkout of its own, whose `python -m wspd_cl` runs that commit's code."""
    folder.mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(["git", "-C", str(root), "archive", "--format=tar", rev],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def main(argv=None, device=None) -> list[dict]:
    """The rows printed: per scene the medians of both checkouts and whether the images are the
    same (with --truth: per bounce count and method the errors against both truths)."""
    args = parser().parse_args(argv)
    resolution = args.resolution or ("32x32" if args.truth else "128x128")
    if args.truth:
        w, h = (int(x) for x in resolution.lower().split("x"))
        return truth_comparison(args.spp, args.vpls, (w, h), args.gather, device)
    from ..images.files import read_image

    root = this_checkout()
    extra = ["--method", args.method] if args.method else []
    rows = []
    with tempfile.TemporaryDirectory(prefix="wspd-cl-surface-") as tmp:
        tmp = Path(tmp)
        if args.base_dir:
            base, what = Path(args.base_dir).resolve(), str(args.base_dir)
        else:
            base, what = base_checkout(root, args.base, tmp / "base"), args.base
        print(f"base {what} against this checkout; {args.vpls} VPLs, {resolution}, "
              f"{args.repeat} renders each, interleaved")
        print("| scene | time to image, base (s) | this (s) | ratio | shading, base (s) | "
              "this (s) | ratio | same image |")
        print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
        parts = []
        for scene in args.scenes:
            runs = {"base": [], "this": []}
            for k in range(args.warm_ups + args.repeat):        # the first: warm-ups
                for name, checkout in (("base", base), ("this", root)):
                    s = render(checkout, scene_file(scene).resolve(), tmp / f"{name}.exr",
                               args.vpls, resolution, extra)
                    if k >= args.warm_ups:
                        runs[name].append(s)
            same = np.array_equal(read_image(tmp / "base.exr"), read_image(tmp / "this.exr"))
            total = {n: statistics.median(sum(s[t] for t in TIMES) for s in r)
                     for n, r in runs.items()}
            shade = {n: statistics.median(s["render_s"] for s in r) for n, r in runs.items()}
            med = {n: {t: statistics.median(s[t] for s in r) for t in TIMES}
                   for n, r in runs.items()}
            rows.append({"scene": scene, "total": total, "shading": shade, "same": same,
                         "parts": med})
            print(f"| {scene} | {total['base']:.3f} | {total['this']:.3f} | "
                  f"{total['this'] / total['base']:.3f} | {shade['base']:.3f} | "
                  f"{shade['this']:.3f} | {shade['this'] / shade['base']:.3f} | "
                  f"{'yes' if same else 'no'} |", flush=True)
            parts.append((scene, med))
        print("\nthe parts of the time to image, medians (base / this, s):")
        print("| scene | " + " | ".join(TIMES) + " |")
        print("| --- |" + " ---: |" * len(TIMES))
        for scene, med in parts:
            print(f"| {scene} | " + " | ".join(f"{med['base'][t]:.3f} / {med['this'][t]:.3f}"
                                               for t in TIMES) + " |")
    return rows


if __name__ == "__main__":
    main()
