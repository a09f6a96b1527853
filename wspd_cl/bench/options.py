"""The bench commands' options: the argparse parsers of `bench`, `bench-build` and `bench-rays`
(added to the `wspd-cl` subparsers by cli.py) and the rules between `bench`'s options, which
turn them into a BenchPlan or a DevicePlan. What each command then runs is in commands.py."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..base.option_types import nonneg_int, positive_float, positive_int, resolution
from ..base.errors import UserError
from ..base.settings import add_setting_options


def choice_list(text: str, choices, what: str) -> tuple[str, ...]:
    """A comma list of names from choices, each once, in the order given (argparse error else)."""
    names = tuple(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    unknown = [n for n in names if n not in choices]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"unknown {what} '{','.join(unknown) or text}' "
                                         f"(choose from {','.join(choices)})")
    return names


def method_list(text: str) -> tuple[str, ...]:
    """An argparse type: a comma list of method names, each once, in the order given."""
    from ..methods import METHOD_NAMES
    return choice_list(text, METHOD_NAMES, "method")


def add_bench_rays_parser(sub) -> None:
    """`wspd-cl bench-rays SCENE`: ray throughput of one scene, ours against Embree."""
    from .rays import RAY_SETS
    p = sub.add_parser("bench-rays", help="measure ray throughput (M rays/s), against Embree",
                       description="Ray throughput of the any-hit kernel on the scene's shadow "
                       "rays (in the renderer's order and in a random order) and of the closest-hit "
                       "kernel on camera rays: wall time of the query for rays already on the "
                       "device, median of several runs, on every device; with --embree Embree's on "
                       "the same rays, timed the same way on as many threads as cores.")
    p.add_argument("scene", help="scene file (.toml) or mesh file")
    p.add_argument("--rays", type=positive_int, default=1 << 21, metavar="R",
                   help="rays per ray set (default: 2097152)")
    add_setting_options(p, "vpl_count", vpl_count={"default": 4096, "help": "VPLs the shadow "
                                                   "rays go to (default: 4096)"})
    p.add_argument("--repeat", type=positive_int, default=5, metavar="K",
                   help="runs; the median is reported (default: 5)")
    p.add_argument("--sets", type=lambda v: choice_list(v, RAY_SETS, "ray set"), metavar="LIST",
                   help=f"ray sets, comma-separated (default: {','.join(RAY_SETS)})")
    add_setting_options(p, "device", device={"help": "OpenCL device(s): a spec, a comma list "
                                             "or 'all' (default: all)"})
    p.add_argument("--embree", action="store_true",
                   help="also trace the same rays with Embree (pip install 'wspd-cl[peer]')")
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def add_bench_method_options(parser) -> None:
    """`bench`'s options of the method parameters it sets, from their declarations: --NAME V
    [V ...] per knob (its sweep's values), --NAME V per fixed parameter."""
    from ..methods import bench_params, takers
    from ..methods.params import english_list
    for p in bench_params("knob"):
        parser.add_argument(p.option, type=p.type, nargs="+", metavar=p.metavar,
                            help=f"{p.bench_label} of {english_list(takers(p.name))} (default: "
                            f"{' '.join(f'{v:g}' for v in p.sweep)})")
    for p in bench_params("fixed"):
        parser.add_argument(p.option, type=p.type, metavar=p.metavar,
                            help=f"{' / '.join(takers(p.name))} {p.bench_label} (default: "
                            f"{p.default})")


def bench_method_options() -> list[str]:
    """The `bench` options of method parameters, as argparse names (dest)."""
    from ..methods import bench_params
    return [p.name for kind in ("knob", "fixed") for p in bench_params(kind)]


def add_bench_parser(sub) -> None:
    """`wspd-cl bench [SCENE ...]`: speed against accuracy, --stress or --devices."""
    from ..methods import METHOD_NAMES

    p = sub.add_parser("bench", help="speed against accuracy of every method on the same inputs "
                       "-> docs/results.md", description="Per scene: one VPL set for every method, "
                       "a brute-force reference (cached on disk), each method's knob swept from "
                       "almost brute force to very coarse (eps of wspd / octree-cut, error of "
                       "lightcuts / wspd-lit / wspd-tiles), then the cost against the number of VPLs at the "
                       "defaults and the shadow-ray peer (Embree, when installed). Writes the "
                       "results page with charts, and every run as CSV and JSON in the folder "
                       "beside it. Full run: about 26 minutes on 2 cores with the references "
                       "cached, about 40 without; --quick: about 20 seconds; --stress: about 22 "
                       "minutes without cached references (the table over the seeds: 120 "
                       "renders at 100k VPLs); --devices: about 5 minutes.")
    p.add_argument("scenes", nargs="*", metavar="SCENE", help="scenes (default: the bundled "
                   "cornell_box, sphere_hall, lamp_city and gallery)")
    p.add_argument("--stress", action="store_true", help="the stability table instead: every "
                   "method at its default on each stress case (default: scenes/stress/*.toml, "
                   "each with its own VPLs and resolution) against brute force; writes the "
                   "'Stability' section of the results page (the rest of the page is kept), "
                   "worst-case pictures and stability.csv / .json; one run per setting unless "
                   "--repeat")
    p.add_argument("--devices", action="store_true", help="the device comparison instead: "
                   "kernel build times, each method at its default on each device alone and on "
                   "all of them together (default: every device, or --device LIST), shadow-ray "
                   "throughput per device; writes the 'Devices' section of the results page (the "
                   "rest is kept) and devices.csv / .json; 128x128 pixels and 4096 VPLs "
                   "unless --resolution / --vpls")
    p.add_argument("--truth", action="store_true", help="against the path-traced truth "
                   "instead (needs the truth and metrics extras): per scene a Mitsuba truth "
                   "(cached), brute force against it as the VPL count (1k-1M, or --vpls) and the "
                   "clamp vary, every method at its defaults over those VPL counts and Mitsuba's "
                   "path tracer at 4-4096 spp, FLIP against time; writes the 'Against the "
                   "path-traced truth' section of the results page (the rest is kept) and "
                   "truth.csv / .json; 64x64 pixels unless --resolution; about 37 minutes on 2 "
                   "cores, 28 with the truths cached")
    p.add_argument("--samples", action="store_true", help="gather points per pixel instead: "
                   "every method at its default at 1, 4, 16 and 64 spp (errors against brute force "
                   "at the same spp up to 16), every knob swept at 16 spp, an edge picture at 1 and "
                   "16 spp and, with the truth extra, brute force against Mitsuba's centre and box "
                   "truths; writes the 'Samples per pixel' section of the results page (the rest "
                   "is kept) and samples.csv / .json; 32x32 pixels and 50,000 VPLs unless "
                   "--resolution / --vpls; about 25 minutes on 2 cores")
    p.add_argument("--resolutions", type=resolution, nargs="*", metavar="WxH",
                   help="error-time fronts where users render instead: the bundled scenes at "
                   "128x128, 512x512 and 1920x1080 (or the sizes given), 100,000 VPLs, "
                   "lightcuts, slc and wspd-tiles swept, against brute force over every pixel "
                   "up to 16,384 pixels and over 16,384 stratified pixels above (errors "
                   "estimated there, with 99.9 %% intervals); the speed-ups at equal error per "
                   "resolution; writes the 'Resolutions' section of the results page (the rest "
                   "is kept), fronts-resolutions.csv / .json and the README's figures (from the "
                   "largest images); about 100 minutes on 2 cores (estimated from single "
                   "renders)")
    p.add_argument("--family", action="store_true", help="the same fronts over the generated "
                   "scene family instead (default: scenes/family/*.toml) at 96x96 and 1 and 16 "
                   "gather points per pixel, 20,000 VPLs, the reference over at most 9,216 "
                   "gather points; per scene the speed-ups, their median and worst over the "
                   "family, one run per setting unless --repeat; writes the "
                   "'Scene family' section; about 55 minutes on 2 cores (estimated)")
    p.add_argument("--sampled-points", type=positive_int, metavar="N",
                   help="--resolutions, --family: the most gather points (pixels x spp) the "
                   "brute-force reference renders; above, N / spp stratified pixels (default: "
                   "16384; --family 9216)")
    p.add_argument("--truth-spp", type=positive_int, metavar="N",
                   help="--truth, --samples: samples per pixel of the truth (default: 32768)")
    p.add_argument("--quick", action="store_true", help="the whole pipeline at small sizes "
                   "(2000 VPLs, 24x24 pixels, 3 knob values, growth 500-8000 VPLs, one repeat); "
                   "the other options override it")
    p.add_argument("--methods", type=method_list, metavar="LIST", help="comma list of "
                   f"{','.join(METHOD_NAMES)} (default: all; brute force is always rendered, "
                   "as the reference)")
    add_setting_options(p, "vpl_count", "resolution",
                        vpl_count={"nargs": "+", "help": "VPL counts of the knob sweeps "
                                   "(default: 100000)"},
                        resolution={"help": "resolution of the knob sweeps (default: 128x128, so "
                                    "that the methods' ratios stand above the timing noise; "
                                    "brute force is slow)"})
    add_bench_method_options(p)
    p.add_argument("--repeat", type=positive_int, metavar="K",
                   help="runs per setting, medians reported (default: 3)")
    p.add_argument("--growth-vpls", type=nonneg_int, nargs="+", metavar="N",
                   help="VPL counts of the cost-growth sweep at the defaults (default: 1000 10000 "
                   "100000 1000000; 0: no growth sweep)")
    p.add_argument("--growth-resolution", type=resolution, metavar="WxH",
                   help="resolution of the growth sweep (default: 32x32)")
    p.add_argument("--peer-rays", type=nonneg_int, metavar="R",
                   help="rays of the Embree comparison per scene, with --devices of the "
                   "throughput runs per device (default: 2097152; 0: none)")
    p.add_argument("-o", "--output", metavar="F.md", help="results page; charts, CSV and JSON go "
                   "in the folder of the same name beside it (default: docs/results.md, with "
                   "--quick bench-quick.md)")
    p.add_argument("--cache", metavar="DIR", help="folder of the cached brute-force references "
                   "(default: $XDG_CACHE_HOME/wspd-cl/references or ~/.cache/wspd-cl/references)")
    p.add_argument("--no-cache", action="store_true", help="render every reference afresh and "
                   "keep none")
    add_setting_options(p, "device", device={"help": "OpenCL device (see `wspd-cl devices`); "
                                             "with --devices a comma list or 'all'"})


def add_bench_build_parser(sub) -> None:
    """`wspd-cl bench-build [SCENE]`: build cost of the clustering structures."""
    p = sub.add_parser("bench-build", help="measure the build cost of the clustering structures",
                       description="Light-tree and lit-tree build time on the device against "
                       "numpy, and the methods' rays and error with either tree; octree + WSPD "
                       "build time, peak memory and pairs per VPL against the number of VPLs and "
                       "eps; the light-tree heuristic against the exact greedy build (cut sizes, "
                       "error).")
    p.add_argument("scene", nargs="?", metavar="SCENE",
                   help="scene whose VPL sets are used (default: the bundled cornell_box)")
    p.add_argument("--sizes", type=positive_int, nargs="+", default=[10_000, 100_000, 1_000_000],
                   metavar="N", help="VPL counts (default: 10000 100000 1000000)")
    p.add_argument("--eps", type=positive_float, nargs="+", default=[0.25, 0.5, 1.0, 2.0],
                   metavar="E", help="eps values of the WSPD (default: 0.25 0.5 1 2)")
    p.add_argument("--quality-vpls", type=positive_int, default=2000, metavar="N",
                   help="VPLs of the light-tree quality comparison (the exact build is O(n^2); "
                   "default: 2000)")
    p.add_argument("--quality-scenes", nargs="+", metavar="F.toml",
                   help="scenes of the device-against-numpy tree quality table (default: the "
                   "bundled scenes and the stress cases of degenerate VPL sets)")
    p.add_argument("--device-quality-vpls", type=positive_int, default=20_000, metavar="N",
                   help="VPLs of that table, at most a scene's own count (default: 20000)")
    p.add_argument("--device-quality-resolution", type=resolution, default=(64, 64),
                   metavar="WxH", help="its image size (default: 64x64)")
    p.add_argument("--pixel-resolutions", type=resolution, nargs="+",
                   default=[(64, 64), (256, 256), (1024, 1024), (1920, 1080)], metavar="WxH",
                   help="image sizes of the pixel-tree table (default: 64x64 256x256 1024x1024 "
                   "1920x1080)")
    p.add_argument("-o", "--output", default="docs/build-results.md", metavar="F.md",
                   help="markdown report; the measurements go beside it as .json "
                   "(default: docs/build-results.md)")
    add_setting_options(p, "device")


def results_page_path(args) -> Path:
    """The results page `bench` writes (-o, default docs/results.md, with --quick
    bench-quick.md), checked as an output whose assets folder (the path without .md) can be
    made."""
    from ..images.files import check_output_path
    out = check_output_path(args.output or ("bench-quick.md" if args.quick else "docs/results.md"),
                            (".md",), "-o")
    if out.with_suffix("").is_file():
        raise UserError(f"-o {out}: {out.with_suffix('')} (the folder of its charts) is a file")
    return out


def check_bench_options(args) -> None:
    """The rules between `bench`'s options: the modes and the cache options exclude each other,
    --devices takes one VPL count and none of the options it does not use, and the resolutions
    are within the renderer's limits. UserError naming the options otherwise."""
    from ..base.settings import check_resolution
    if args.cache and args.no_cache:
        raise UserError("--cache and --no-cache exclude each other")
    modes = [f"--{m}" for m in ("stress", "devices", "truth", "samples", "family")
             if getattr(args, m)] + (["--resolutions"] if args.resolutions is not None else [])
    if len(modes) > 1:
        raise UserError(f"{' and '.join(modes)} exclude each other")
    if args.truth_spp is not None and not (args.truth or args.samples):
        raise UserError("--truth-spp applies to --truth and --samples only")
    fronts = args.family or args.resolutions is not None
    if args.sampled_points is not None and not fronts:
        raise UserError("--sampled-points applies to --resolutions and --family only")
    if fronts:
        mode = "--family" if args.family else "--resolutions"
        if args.vpls and len(args.vpls) > 1:
            raise UserError(f"{mode} takes one --vpls count")
        unused = [f"--{k.replace('_', '-')}" for k in ("methods", "resolution", "growth_vpls",
                                                         "growth_resolution", "peer_rays")
                  if getattr(args, k) is not None]
        if unused:
            raise UserError(f"{mode} compares wspd-tiles with lightcuts and slc at its own "
                            f"resolutions: {', '.join(unused)} do not apply")
        fronts_plan(args)                   # its own rules (the sampled points)
    if args.samples:
        if args.vpls and len(args.vpls) > 1:
            raise UserError("--samples takes one --vpls count")
        unused = [f"--{k.replace('_', '-')}" for k in ("growth_vpls", "growth_resolution",
                                                         "peer_rays")
                  if getattr(args, k) is not None]
        if unused:
            raise UserError(f"--samples sweeps the gather points: {', '.join(unused)} do not "
                            "apply")
    if args.truth:
        if args.truth_spp is not None and (args.truth_spp < 2 or args.truth_spp % 2):
            raise UserError(f"--truth-spp {args.truth_spp}: use an even count of at least 2")
        unused = [f"--{k.replace('_', '-')}" for k in (*bench_method_options(), "repeat",
                                                         "growth_vpls", "growth_resolution",
                                                         "peer_rays")
                  if getattr(args, k) is not None]
        if unused:
            raise UserError(f"--truth renders each method at its defaults once: "
                            f"{', '.join(unused)} do not apply")
    if args.devices:
        if args.vpls and len(args.vpls) > 1:
            raise UserError("--devices takes one --vpls count")
        unused = [f"--{k.replace('_', '-')}" for k in (*bench_method_options(), "growth_vpls",
                                                         "growth_resolution", "cache")
                  if getattr(args, k) is not None] + (["--no-cache"] if args.no_cache else [])
        if unused:
            raise UserError(f"--devices renders each method at its default and caches nothing: "
                            f"{', '.join(unused)} do not apply")
    for option, res in (("--resolution", args.resolution), ("--growth-resolution",
                                                             args.growth_resolution),
                        *(("--resolutions", r) for r in args.resolutions or ())):
        if res:
            check_resolution(res, option)


def bench_plan(args):
    """The BenchPlan of `bench`'s options: QUICK_PLAN with --quick, one repeat with --stress,
    else the full plan, with each option that was given replacing its value (--growth-vpls 0:
    no growth sweep)."""
    from .plan import QUICK_PLAN, BenchPlan, plan_with
    base = QUICK_PLAN if args.quick else BenchPlan(repeat=1) if args.stress else BenchPlan()
    from ..methods import bench_params
    return plan_with(base, methods=args.methods,
                     vpls=_tuple(args.vpls), resolution=args.resolution,
                     sweeps={p.name: _tuple(getattr(args, p.name)) for p in bench_params("knob")},
                     fixed={p.name: getattr(args, p.name) for p in bench_params("fixed")},
                     repeat=args.repeat,
                     growth_vpls=_tuple(args.growth_vpls and [v for v in args.growth_vpls if v]),
                     growth_resolution=args.growth_resolution, peer_rays=args.peer_rays)


# bench --devices' VPLs per scene (brute force runs on every device set, three times each: the
# scenes' own 50,000 would take it from 5 minutes to about an hour on 2 cores)
DEVICE_VPLS = 4096


def device_plan(args, plan):
    """The DevicePlan of `bench --devices` from plan (bench_plan(args)): the VPL count and the
    resolution only where --vpls / --resolution (or --quick) set them, else DEVICE_VPLS VPLs at
    128x128 pixels; --peer-rays rays per throughput run."""
    from .cross_device import DevicePlan
    vpls = plan.vpls[0] if args.vpls or args.quick else DEVICE_VPLS
    return DevicePlan(methods=plan.methods, vpls=vpls,
                      resolution=plan.resolution if args.resolution or args.quick else (128, 128),
                      repeat=plan.repeat, rays=plan.peer_rays)


def fronts_plan(args):
    """The FrontsPlan of `bench --resolutions` / `--family`: the quick or the full one; --vpls
    (one count), --sampled-points and the sizes given to --resolutions replace its values."""
    from dataclasses import replace

    from . import fronts
    if args.family:
        base = fronts.QUICK_FAMILY_PLAN if args.quick else fronts.FAMILY_PLAN
    else:
        base = fronts.QUICK_RESOLUTIONS_PLAN if args.quick else fronts.RESOLUTIONS_PLAN
    given = {"vpls": args.vpls and args.vpls[0], "sampled_points": args.sampled_points,
             "settings": args.resolutions and tuple((w, h, 1) for w, h in args.resolutions)}
    plan = replace(base, **{k: v for k, v in given.items() if v})
    largest = max(w * h * spp for w, h, spp in plan.settings)
    if args.sampled_points and args.sampled_points > largest:
        raise UserError(f"--sampled-points {args.sampled_points}: more than the largest image's "
                        f"{largest} gather points (nothing would be sampled)")
    return plan


def truth_plan(args):
    """The TruthPlan of `bench --truth`: QUICK_TRUTH_PLAN with --quick, else the full plan;
    --methods, --vpls (the VPL-count sweep), --resolution and --truth-spp replace its values."""
    from dataclasses import replace

    from .against_truth import QUICK_TRUTH_PLAN, TruthPlan
    base = QUICK_TRUTH_PLAN if args.quick else TruthPlan()
    given = {k: v for k, v in (("methods", args.methods), ("vpls", _tuple(args.vpls)),
                               ("resolution", args.resolution), ("truth_spp", args.truth_spp))
             if v is not None}
    plan = replace(base, **given)
    if plan.clamp_vpls not in plan.vpls:       # the clamp sweep at the largest count up to it
        below = [n for n in plan.vpls if n <= base.clamp_vpls]
        plan = replace(plan, clamp_vpls=max(below) if below else min(plan.vpls))
    return plan


def samples_plan(args):
    """The SamplesPlan of `bench --samples`: QUICK_SAMPLES_PLAN with --quick, else the full
    plan; --vpls (one count), --resolution and --truth-spp replace its values."""
    from dataclasses import replace

    from .samples import QUICK_SAMPLES_PLAN, SamplesPlan
    base = QUICK_SAMPLES_PLAN if args.quick else SamplesPlan()
    given = {k: v for k, v in (("vpls", args.vpls and args.vpls[0]),
                               ("resolution", args.resolution), ("truth_spp", args.truth_spp))
             if v is not None}
    return replace(base, **given)


def _tuple(values):
    """A list option's values as a tuple (None: not given)."""
    return None if values is None else tuple(values)
