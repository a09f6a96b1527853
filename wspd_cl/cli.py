"""The `wspd-cl` command line: parsing and dispatch. Each command has a function that adds its
parser and one that runs it, both named in COMMANDS (the bench commands' are in bench/options.py
and bench/commands.py); `render`, `compare` and `devices` run here."""
from __future__ import annotations

import argparse
import functools
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from .base import option_types as cli_types
from .bench import commands as bench_commands
from .bench import options as bench_options
from .base.errors import UserError
from .base.settings import add_setting_options

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2, no usage dump)."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def add_render_parser(sub) -> None:
    """`wspd-cl render SCENE`: one image of a scene, with any method."""
    from .methods import DEFAULT_METHOD, METHODS, add_method_options

    r = sub.add_parser("render", help="render a scene to an image",
                       description="Render a scene (.toml, or a bare mesh file: OBJ+MTL, PLY, "
                       "glTF/GLB) to an EXR (linear float32) or PNG (tonemapped 8-bit sRGB). "
                       "Options override the scene file's settings.")
    r.add_argument("scene", help="scene file (.toml) or mesh file (.obj, .ply, .gltf, .glb, ...)")
    r.add_argument("-o", "--output", help="output image, .exr or .png (default: SCENE_NAME.png "
                   "in the current folder)")
    r.add_argument("--method", choices=tuple(METHODS), default=DEFAULT_METHOD,
                   help="how each pixel gathers the VPLs: " + "; ".join(
                       f"{s.name}: {s.summary}" for s in METHODS.values())
                   + f"; default: {DEFAULT_METHOD} "
                   "(the fastest at equal error in docs/results.md)")
    add_method_options(r)
    r.add_argument("--cluster-map", metavar="F.png",
                   help="write a heat map of the lights or clusters evaluated per pixel")
    add_setting_options(r, "vpl_count", "max_bounces", "resolution", "spp", "seed", "clamp",
                        "device", device={"help": "OpenCL device: P:D index or a name substring "
                                          "such as 'pocl' or 'intel'; 'all' or a comma list "
                                          "renders on several devices at once, sharing the pixel "
                                          "batches (default: $WSPD_CL_DEVICE, else the first "
                                          "PoCL CPU device); see `wspd-cl devices`"})
    r.add_argument("--scheduler", metavar="ADDR", help="shade pixel batches on a Dask cluster "
                   "(pip install 'wspd-cl[dask]'): tcp://HOST:PORT of a running `dask scheduler` "
                   "with `dask worker` processes, each on its own OpenCL device ($WSPD_CL_DEVICE "
                   "on that worker), or local:N for N worker processes on this machine; the "
                   "VPLs, the G-buffer and the method's structure are made here (on --device) "
                   "and sent to each worker once; each worker traces its own G-buffer and "
                   "builds what is local to its tasks (wspd-tiles: the pixel trees of its tiles)")
    r.add_argument("--scheduler-timeout", type=cli_types.positive_float, metavar="S",
                   help="seconds to reach the scheduler and for a first worker to join "
                   "(default: 30)")
    r.add_argument("--save-vpls", metavar="F.npz", help="write the VPL set used to F.npz")
    r.add_argument("--load-vpls", metavar="F.npz", help="use the VPL set in F.npz instead of "
                   "generating one (--vpls, --seed and --max-bounces are then ignored)")
    r.add_argument("--stats", metavar="F.json", help="write timings and counts as JSON")
    r.add_argument("--exposure", type=cli_types.exposure, default=0.0, metavar="EV",
                   help="PNG only: scale radiance by 2^EV before tonemapping, EV in [-100, 100] "
                   "(default: 0)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")
    r.add_argument("-v", "--verbose", action="store_true",
                   help="also name the devices the default passed over, and why")


def add_compare_parser(sub) -> None:
    """`wspd-cl compare REFERENCE TEST`: error metrics of one image against another."""
    c = sub.add_parser("compare", help="error metrics of an image against a reference",
                       description="Relative RMSE, per-pixel relative error on luminance (mean, "
                       "p95, p99, max; |t - r| / (r + floor * max r)), PSNR, and FLIP and SSIM when "
                       "their packages are installed (pip install 'wspd-cl[metrics]').")
    c.add_argument("reference", help="reference image (e.g. brute force), .exr")
    c.add_argument("test", help="image to compare, same size")
    c.add_argument("--floor", type=cli_types.positive_float, default=1e-3, metavar="F",
                   help="relative-error floor as a fraction of the reference's maximum "
                   "luminance (default: 0.001)")
    c.add_argument("--json", action="store_true", help="print the metrics as JSON")
    c.add_argument("--heatmap", metavar="F.png",
                   help="write a false-colour map of the per-pixel relative error with a colour bar")


DEFAULT_TRUTH_SPP = 1024


def add_truth_parser(sub) -> None:
    """`wspd-cl truth SCENE`: the path-traced truth, by Mitsuba 3."""
    from .truth.mitsuba import PIXEL_FILTERS

    t = sub.add_parser("truth", help="the path-traced truth of a scene, by Mitsuba 3",
                       description="Render the scene with Mitsuba 3's path tracer (pip install "
                       "'wspd-cl[truth]'), converted to the same triangles, Lambertian albedos, "
                       "one-sided emitters and camera, every sample through the pixel centre like "
                       "`wspd-cl render` (or, --pixel-filter box, through a random point of the "
                       "pixel), and max_depth = bounces + 2 without Russian roulette: "
                       "the solution the VPL image approximates. Uses Mitsuba's llvm_ad_rgb "
                       "variant when the system's LLVM allows (Debian: libllvm19), else "
                       "scalar_rgb (one core; said so). Cached on disk like the bench's references.")
    t.add_argument("scene", help="scene file (.toml) or mesh file")
    t.add_argument("-o", "--output", help="output image, .exr or .png (default: "
                   "SCENE_NAME-truth.exr in the current folder)")
    t.add_argument("--spp", type=cli_types.positive_int, default=DEFAULT_TRUTH_SPP, metavar="N",
                   help=f"samples per pixel, even, at least 2 (default: {DEFAULT_TRUTH_SPP})")
    add_setting_options(t, "resolution", "max_bounces", "seed",
                        max_bounces={"help": "diffuse bounces, as in `render` (0 = direct light "
                                     "only; scene default: 2)"},
                        seed={"default": 0, "help": "seed of the samples (default: 0)"})
    t.add_argument("--pixel-filter", choices=PIXEL_FILTERS, default="centre",
                   help="box: every sample through a random point of the pixel's footprint, the "
                   "truth of images rendered with --spp > 1; centre: through the pixel centre, "
                   "the truth of --spp 1 (default: centre)")
    t.add_argument("--stats", metavar="F.json", help="write the noise estimate and timings as JSON")
    t.add_argument("--cache", metavar="DIR", help="folder of cached truths (default: "
                   "$XDG_CACHE_HOME/wspd-cl/truth or ~/.cache/wspd-cl/truth)")
    t.add_argument("--no-cache", action="store_true", help="render afresh and keep nothing")
    t.add_argument("--exposure", type=cli_types.exposure, default=0.0, metavar="EV",
                   help="PNG only: scale radiance by 2^EV before tonemapping (default: 0)")
    t.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")


def add_devices_parser(sub) -> None:
    """`wspd-cl devices`: the OpenCL devices and their specs."""
    sub.add_parser("devices", help="list OpenCL devices, whether each can run the kernels, and "
                   "the --device spec of each",
                   description="List every OpenCL platform and device with the spec that selects "
                   "it, whether a small kernel builds and runs on it (and the build log's first "
                   "line when not), and the default: the first usable PoCL CPU device, else the "
                   "first usable device.")


def cmd_render(args) -> int:
    """`wspd-cl render`: the outputs checked, then the method's options, the devices, the scene
    and the settings; the render; the image and what else was asked for, written together."""
    from .device.opencl import open_devices, opencl_error, select_devices
    from .images.files import atomic_outputs, check_output_path, write_heatmap, write_image
    from .methods import METHODS, cli_params, make_method
    from .pipeline.render import render
    from .scene.loader import load_scene
    from .tracing.packed_scene import scene_variant_flags
    from .tracing.vpls import VPLs

    out = check_output_path(args.output or f"{Path(args.scene).stem}.png")
    stats_path = check_output_path(args.stats, (".json",), "--stats")
    vpl_path = check_output_path(args.save_vpls, (".npz",), "--save-vpls")
    map_path = check_output_path(args.cluster_map, (".png",), "--cluster-map")
    outputs = [p for p in (out, stats_path, vpl_path, map_path) if p is not None]
    if len({p.resolve() for p in outputs}) < len(outputs):
        raise UserError("two outputs name the same file")
    method_with = functools.partial(make_method, args.method,
                                    **{p.name: getattr(args, p.name) for p in cli_params()})
    method_with(seed=0)     # an option the method does not take fails before the devices
    infos = select_devices(args.device, verbose=args.verbose)   # a bad --device: before the scene
    if args.scheduler is None and args.scheduler_timeout is not None:
        raise UserError("--scheduler-timeout applies to --scheduler only")
    if args.scheduler is not None:
        from .pipeline.distributed import require_distributed
        require_distributed()
        if len(infos) > 1:
            raise UserError("--scheduler: --device names one device, the client's (VPLs, "
                            "G-buffer); the workers pick theirs with WSPD_CL_DEVICE")

    t0 = time.perf_counter()
    scene = load_scene(args.scene)
    load_s = time.perf_counter() - t0
    settings = scene.settings.with_options(args)
    vpls = None
    if args.load_vpls:
        vpls = VPLs.load(args.load_vpls)
        ignored = [f"--{k.replace('_', '-')}" for k in ("vpls", "max_bounces")
                   if getattr(args, k) is not None]
        if ignored:
            warnings.warn(f"--load-vpls {args.load_vpls}: {', '.join(ignored)} ignored "
                          f"(the file holds {len(vpls)} VPLs; --seed still seeds the clusters' "
                          "representatives and slc's draws)", stacklevel=1)
        if vpls.scene and vpls.scene != scene.fingerprint():
            warnings.warn(f"--load-vpls {args.load_vpls}: the VPLs were drawn in another scene "
                          f"({vpls.scene})", stacklevel=1)

    import pyopencl as cl
    method = method_with(seed=settings.seed)
    try:
        devices = open_devices(args.device, ("vpl.cl", "primary.cl") + method.kernel_files,
                               scene_variant_flags(scene), verbose=args.verbose)
        names = [d.context.devices[0].name.strip() for d in devices]   # as `devices` lists them
        if args.scheduler is None:
            result = render(scene, devices, method, settings, vpls=vpls,
                            progress=not args.quiet)
        else:
            from .pipeline.distributed import DEFAULT_TIMEOUT, connect, render_distributed
            with connect(args.scheduler, args.scheduler_timeout or DEFAULT_TIMEOUT) as client:
                result = render_distributed(scene, client, devices[0], method, settings,
                                            vpls=vpls, progress=not args.quiet)
    except cl.Error as exc:
        raise opencl_error(", ".join(i.name for i in infos), exc) from None
    if result.stats.get("cut_truncated_pixels"):
        warnings.warn(f"{result.stats['cut_truncated_pixels']} pixels stopped at --max-cut "
                      f"{result.stats['max_cut']} before their error bound was met", stacklevel=1)
    dark = _black_image_warning(args.scene, scene, result.image)
    if dark:
        warnings.warn(dark, stacklevel=1)

    stats = {"scene_load_s": load_s, **result.stats, "output": str(out)}
    try:
        with atomic_outputs(out, stats_path, vpl_path, map_path) as (t_out, t_stats, t_vpl, t_map):
            write_image(t_out, result.image, exposure=args.exposure)
            if t_stats:
                t_stats.write_text(json.dumps(stats, indent=2) + "\n")
            if t_vpl:
                result.vpls.save(t_vpl)
            if t_map:
                write_heatmap(t_map, result.clusters, METHODS[args.method].map_label,
                              f"{scene.name}: {args.method}")
    except OSError as exc:
        raise UserError(f"cannot write the outputs: {exc}") from None
    if not args.quiet:
        where = " + ".join(names)
        if "distributed" in stats:
            d = stats["distributed"]
            where = (f"{d['workers']} Dask worker{'s' * (d['workers'] != 1)} ({d['tasks']} tiles, "
                     f"{d['bytes_to_each_worker'] / 2**20:.1f} MiB sent to each)")
        samples = f" x {settings.spp} spp" if settings.spp > 1 else ""
        print(f"{out}: {settings.width}x{settings.height}{samples}, {stats['vpls']} VPLs, "
              f"{stats['shadow_rays_per_pixel']:.0f} shadow rays/pixel, render "
              f"{stats['render_s']:.2f} s on {where}", file=sys.stderr)
    return 0


NEARLY_BLACK = 0.005     # a render is nearly black below this fraction of lit pixels


def _black_image_warning(name: str, scene, image: np.ndarray) -> str | None:
    """The warning for a black or nearly black image ((h, w, 3) radiance), naming the causes
    the scene's geometry shows (wspd_cl.scene.diagnose); None for an image with light in it."""
    from .scene.diagnose import black_image_causes
    lit = int((image.max(axis=2) > 0).sum())
    if lit >= NEARLY_BLACK * image.shape[0] * image.shape[1]:
        return None
    state = "black" if lit == 0 else f"nearly black ({lit} of {image.shape[0] * image.shape[1]} pixels lit)"
    causes = black_image_causes(scene)
    return f"{name}: the image is {state}: " + ("; ".join(causes) or
                                                  "the camera sees no lit surface (the scene's "
                                                  "geometry shows no cause: look at the emitters' "
                                                  "power, the camera and what occludes the lights)")


def cmd_compare(args) -> int:
    """`wspd-cl compare`: the metrics on stdout (a line, or JSON), the heat map if asked for."""
    from .images.files import atomic_outputs, check_output_path, read_image, write_heatmap
    from .images.metrics import compare_images, relative_error_map

    heatmap = check_output_path(args.heatmap, (".png",), "--heatmap")
    for path in (args.reference, args.test):
        if not Path(path).is_file():
            raise UserError(f"{path}: image file not found")
    ref, test = read_image(args.reference), read_image(args.test)
    if ref.shape != test.shape:
        raise UserError(f"{args.test}: size {test.shape[1]}x{test.shape[0]} differs from the "
                        f"reference's {ref.shape[1]}x{ref.shape[0]}")
    if not (np.isfinite(ref).all() and np.isfinite(test).all()):
        raise UserError("the images hold NaN or infinite pixels")
    if not ref.any():
        raise UserError(f"{args.reference}: the reference is black")
    m = compare_images(ref, test, args.floor)
    if heatmap:
        with atomic_outputs(heatmap) as (tmp,):
            write_heatmap(tmp, relative_error_map(test, ref, args.floor), "relative error",
                          f"{Path(args.test).name} against {Path(args.reference).name}")
    if args.json:
        print(json.dumps(m, indent=2))
    else:
        e = m["relative_error"]
        optional = "".join(f", {k.upper()} {m[k]:.4f}" if m[k] is not None else f", {k.upper()} n/a"
                           for k in ("flip", "ssim"))
        print(f"relative RMSE {m['relative_rmse']:.5f}, relative error mean {e['mean']:.5f} "
              f"p95 {e['p95']:.5f} p99 {e['p99']:.5f} max {e['max']:.5f}, "
              f"PSNR {'inf' if m['psnr_db'] is None else format(m['psnr_db'], '.2f')} dB{optional}")
    return 0


def cmd_truth(args) -> int:
    """`wspd-cl truth`: the outputs and options checked, the extra found, the truth rendered
    (or read from the cache) and written with its statistics."""
    from .images.files import atomic_outputs, check_output_path, write_image
    from .scene.loader import load_scene
    from .images.cache import chosen_cache
    from .truth.mitsuba import FAST_VARIANT, choose_variant, render_truth

    out = check_output_path(args.output or f"{Path(args.scene).stem}-truth.exr")
    stats_path = check_output_path(args.stats, (".json",), "--stats")
    if stats_path is not None and stats_path.resolve() == out.resolve():
        raise UserError("two outputs name the same file")
    if args.cache and args.no_cache:
        raise UserError("--cache and --no-cache exclude each other")
    if args.spp < 2 or args.spp % 2:
        raise UserError(f"--spp {args.spp}: use an even count of at least 2 (the noise estimate "
                        "compares two halves)")
    variant, why = choose_variant()          # the missing extra is an error before the scene
    scene = load_scene(args.scene)
    settings = scene.settings.with_options(args)
    resolution, bounces = settings.resolution, settings.max_bounces
    if variant != FAST_VARIANT and not args.quiet:
        warnings.warn(f"Mitsuba's {variant} variant on one core ({why})", stacklevel=1)
    truth, cached = render_truth(scene, resolution, args.spp, bounces, args.seed,
                                 chosen_cache(args.cache, args.no_cache, "truth"),
                                 progress=not args.quiet, pixel_filter=args.pixel_filter)
    stats = {"scene": scene.name, "resolution": list(resolution), **truth.stats(),
             "cached": cached, "output": str(out)}
    try:
        with atomic_outputs(out, stats_path) as (t_out, t_stats):
            write_image(t_out, truth.image, exposure=args.exposure)
            if t_stats:
                t_stats.write_text(json.dumps(stats, indent=2) + "\n")
    except OSError as exc:
        raise UserError(f"cannot write the outputs: {exc}") from None
    if not args.quiet:
        origin = "from the cache" if cached else f"{truth.seconds:.1f} s"
        print(f"{out}: {resolution[0]}x{resolution[1]}, {truth.spp} spp, {truth.pixel_filter} "
              f"pixel filter, {bounces} bounces, noise {truth.noise:.2%} rel. RMSE (two halves), "
              f"{origin}, Mitsuba {variant}",
              file=sys.stderr)
    return 0


def cmd_devices(args) -> int:
    """`wspd-cl devices`: one line per device, whether it can build and run kernels (and why
    not), the default marked."""
    import os

    from .device.opencl import default_device, found_devices, none_usable, select_device

    devices = found_devices()
    chosen, origin, problem = default_device(devices), "", None
    if os.environ.get("WSPD_CL_DEVICE"):
        try:
            chosen, origin = select_device(None), ", from WSPD_CL_DEVICE"
        except UserError as exc:
            problem = str(exc)
    print(f"{'SPEC':6} {'TYPE':5} {'STATE':10} DEVICE (PLATFORM)")
    for d in devices:
        mark = f"  [default{origin}]" if chosen is not None and d.spec == chosen.spec else ""
        state = "usable" if d.usability.usable else "not usable"
        why = "" if d.usability.usable else f": {d.usability.reason}"
        print(f"{d.spec:6} {d.kind:5} {state:10} {d.name} ({d.platform}){mark}{why}")
    if chosen is None and problem is None:
        problem = str(none_usable(devices))
    if problem:
        print(f"wspd-cl: warning: {problem}", file=sys.stderr)
    return 0


COMMANDS = {  # name: (adds its parser to the subparsers, runs it on the parsed arguments)
    "render": (add_render_parser, cmd_render),
    "bench-rays": (bench_options.add_bench_rays_parser, bench_commands.run_bench_rays),
    "bench": (bench_options.add_bench_parser, bench_commands.run_bench),
    "bench-build": (bench_options.add_bench_build_parser, bench_commands.run_bench_build),
    "truth": (add_truth_parser, cmd_truth),
    "compare": (add_compare_parser, cmd_compare),
    "devices": (add_devices_parser, cmd_devices),
}


def build_parser() -> argparse.ArgumentParser:
    """The `wspd-cl` parser: one subparser per command of COMMANDS, in its order."""
    parser = _Parser(prog="wspd-cl", description="Many-light rendering with virtual point lights "
                     "on OpenCL: brute force over all VPLs (and clustering methods).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for add_parser, _ in COMMANDS.values():
        add_parser(sub)
    return parser


def _warning_line(message, category, filename, lineno, file=None, line=None):
    """warnings.showwarning for the command line: one line, no source location."""
    print(f"wspd-cl: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Parse argv (default: sys.argv[1:]) and run its command; the exit status (2: bad input,
    reported as one line on stderr)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    previous, warnings.showwarning = warnings.showwarning, _warning_line
    try:
        return COMMANDS[args.command][1](args)
    except UserError as exc:
        print(f"wspd-cl: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("wspd-cl: interrupted", file=sys.stderr)
        return 130
    finally:
        warnings.showwarning = previous
