"""What the bench commands run, from their parsed options (options.py): `bench` (and its
--stress and --devices modes), `bench-build` and `bench-rays`. Each returns the exit status;
bad input is a UserError. Progress goes to stderr, one line each."""
from __future__ import annotations

import dataclasses

import json
import sys
from pathlib import Path

from ..base.errors import UserError
from .options import (bench_plan, check_bench_options, device_plan, fronts_plan, results_page_path,
                      samples_plan, truth_plan)
from .shared import bundled_scenes

BUNDLED_SCENES = ("cornell_box.toml", "sphere_hall.toml", "lamp_city.toml",
                  "gallery.toml")


def say(msg: str) -> None:
    """A progress line on stderr."""
    print(msg, file=sys.stderr, flush=True)


def command_line(default: str) -> str:
    """The command line as typed, for the pages (default: when run neither as `wspd-cl` nor
    as `python -m wspd_cl`)."""
    ours = sys.argv[0].endswith("wspd-cl") or Path(sys.argv[0]).parent.name == "wspd_cl"
    return "wspd-cl " + " ".join(sys.argv[1:]) if ours else default


def run_bench(args) -> int:
    """`wspd-cl bench`: the options checked, then the devices, then the scenes; then the
    knob sweeps (or --stress / --devices) and the results page."""
    from ..device.opencl import Device, opencl_error, select_device
    from ..scene.loader import load_scene
    from ..images.cache import ReferenceCache, chosen_cache
    from .results_page import write_results
    from .runner import Bench
    from .stability_section import write_stability

    out = results_page_path(args)
    check_bench_options(args)
    plan = bench_plan(args)
    infos = bench_device_list(args.device) if args.devices else [select_device(args.device)]
    seed_scenes = []                   # --stress on its default cases: also the over-seeds table
    if not args.scenes:
        folder = bundled_scenes("bench")
        if args.stress:
            seed_scenes = [load_scene(folder / f) for f in BUNDLED_SCENES]
        args.scenes = (sorted((folder / "stress").glob("*.toml")) if args.stress else
                       sorted((folder / "family").glob("*.toml")) if args.family else
                       [folder / f for f in BUNDLED_SCENES])
    scenes = [load_scene(s) for s in args.scenes]
    if len({s.name for s in scenes}) < len(scenes):
        raise UserError("bench: two scenes have the same name")

    if args.devices:
        return _run_device_bench(out, device_plan(args, plan), scenes, infos)
    if args.truth:
        return _run_truth_bench(out, args, scenes, infos[0])
    info = infos[0]
    cache = ReferenceCache(chosen_cache(args.cache, args.no_cache, "references"))
    import pyopencl as cl
    try:
        bench = Bench(Device.open(info), plan, cache, say)
        if args.samples:
            import importlib.util

            from .samples import samples_bench, write_samples
            splan = samples_plan(args)
            truths = chosen_cache(args.cache, args.no_cache, "truth")
            if splan.truth_spp and importlib.util.find_spec("mitsuba") is None:
                splan = dataclasses.replace(splan, truth_spp=0)
                say("Mitsuba 3 is not installed: no truth comparison (pip install "
                    "'wspd-cl[truth]')")
            result = samples_bench(bench, scenes, splan, truths)
            return _write_bench_page(write_samples, out, result)
        if args.family or args.resolutions is not None:
            from .fronts import fronts_bench, write_fronts
            if args.family and args.repeat is None:     # 20 scenes: one run per setting
                bench = bench.with_plan(dataclasses.replace(plan, repeat=1))
            result = fronts_bench(bench, scenes, fronts_plan(args),
                                  "family" if args.family else "resolutions")
            status = _write_bench_page(write_fronts, out, result)
            if not args.family:             # the README's figures: where users render
                _update_readme(out)
            return status
        result = bench.stress(scenes, seed_scenes) if args.stress else bench(scenes)
    except cl.Error as exc:
        raise opencl_error(info.name, exc) from None
    status = _write_bench_page(write_stability if args.stress else write_results, out, result)
    if not args.stress:
        _update_readme(out)
    return status


def _update_readme(page: Path, truth: bool = False) -> None:
    """After a results page at <checkout>/docs/results.md: the figures block of the checkout's
    README.md from the page's records (readme_figures.write_readme_figures: those of bench
    --resolutions where it has run, else runs.json), or with truth its truth block from
    truth.json (a page anywhere else leaves the README alone)."""
    from .readme_figures import write_readme_figures
    from .truth_section import TRUTH_JSON, write_readme_truth
    page = page.resolve()
    readme = page.parent.parent / "README.md"
    if page.name == "results.md" and page.parent.name == "docs" and readme.is_file():
        write, name, what = ((write_readme_truth, TRUTH_JSON, "truth") if truth else
                             (write_readme_figures, "runs.json", "figures"))
        if write(readme, page.with_suffix("") / name):
            say(f"wrote the {what} block of {readme}")


def bench_device_list(spec: str | None) -> list:
    """The devices of `bench --devices`: those of the comma list spec in its order, else every
    device with the default one first (the others' images are compared with its)."""
    from ..device.opencl import default_device, select_devices
    infos = select_devices(spec or "all")
    if spec and spec.strip().lower() != "all":
        return infos
    first = default_device(infos)
    return [first] + [i for i in infos if i is not first]


def _run_device_bench(out: Path, plan, scenes, infos) -> int:
    """`bench --devices`: plan (a DevicePlan) on infos, then the Devices section of out."""
    import pyopencl as cl

    from ..device.opencl import opencl_error
    from .cross_device import DeviceBench
    from .devices_section import write_devices
    try:
        result = DeviceBench(infos, plan, say)(scenes)
    except cl.Error as exc:
        raise opencl_error(", ".join(i.name for i in infos), exc) from None
    return _write_bench_page(write_devices, out, result)


def _run_truth_bench(out: Path, args, scenes, info) -> int:
    """`bench --truth`: the extras checked, the TruthPlan on info, the truth section of out.
    --cache / --no-cache name the truths' cache here."""
    import pyopencl as cl

    from ..device.opencl import Device, opencl_error
    from ..images.cache import chosen_cache
    from .against_truth import TruthBench, check_truth_extras
    from .truth_section import write_truth
    check_truth_extras()
    folder = chosen_cache(args.cache, args.no_cache, "truth")
    try:
        result = TruthBench(Device.open(info), truth_plan(args), folder, say)(scenes)
    except cl.Error as exc:
        raise opencl_error(info.name, exc) from None
    status = _write_bench_page(write_truth, out, result)
    _update_readme(out, truth=True)
    return status


def _write_bench_page(writer, out: Path, result) -> int:
    """writer(out, result, command) -> paths: the results page and its files; exit status 0."""
    try:
        paths = writer(out, result, command_line("wspd-cl bench"))
    except OSError as exc:
        raise UserError(f"cannot write the results: {exc}") from None
    say(f"wrote {out} and {len(paths) - 1} files in {out.with_suffix('')}/ "
        f"({result.meta['bench_s'] / 60:.1f} minutes)")
    return 0


def run_bench_build(args) -> int:
    """`wspd-cl bench-build`: build figures and light-tree quality, then the report."""
    from ..device.opencl import Device, select_device
    from ..images.files import check_output_path
    from ..scene.loader import load_scene
    from .build import (DEVICE_QUALITY_SCENES, build_figures, device_tree_quality,
                        pixel_tree_figures, tree_quality, write_report)

    out = check_output_path(args.output, (".md",), "-o")
    info = select_device(args.device)
    folder = bundled_scenes("bench-build") if args.scene is None or args.quality_scenes is None \
        else None
    scene = load_scene(args.scene or folder / "cornell_box.toml")
    quality_scenes = [load_scene(p) for p in (args.quality_scenes or
                                              [folder / f"{s}.toml" for s in DEVICE_QUALITY_SCENES])]
    device = Device.open(info)
    build_rows, tree_rows = build_figures(scene, device, sorted(args.sizes), args.eps, say)
    device_rows = device_tree_quality(quality_scenes, device, args.device_quality_vpls,
                                      args.device_quality_resolution, progress=say)
    pixel_rows = pixel_tree_figures(scene, device, args.pixel_resolutions, progress=say)
    quality_rows = tree_quality(scene, device, args.quality_vpls, progress=say)
    write_report(out, out.with_suffix(".json"), build_rows, tree_rows, quality_rows, device_rows,
                 pixel_rows, device, command_line("wspd-cl bench-build"))
    say(f"wrote {out} and {out.with_suffix('.json')}")
    return 0


def run_bench_rays(args) -> int:
    """`wspd-cl bench-rays`: one line per ray set and device on stderr as it goes, then a table
    (or JSON) on stdout."""
    from ..device.opencl import Device, select_devices
    from ..scene.loader import load_scene
    from .rays import RAY_SETS, ray_throughput
    from .results_page import ray_table

    infos = select_devices(args.device or "all")
    scene = load_scene(args.scene)
    devices = [Device.open(i) for i in infos]
    sets = tuple(RAY_SETS) if args.sets is None else args.sets
    r = ray_throughput(scene, devices, args.rays, args.vpls, args.repeat, embree=args.embree,
                       sets=sets, progress=lambda m: print(m, file=sys.stderr))
    if args.json:
        print(json.dumps(r, indent=2))
    else:
        print("\n".join(ray_table([r])))
        built = f"built in {r['bvh_build_s']:.2f} s, " if r["bvh_build_s"] else ""
        print(f"\nBVH of {r['triangles']} triangles: {built}depth {r['bvh_depth']}, "
              f"SAH cost {r['bvh_sah_cost']:.2f}")
    return 0
