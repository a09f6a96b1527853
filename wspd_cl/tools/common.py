"""What the measurement tools share: the one place where a tool sets up what it renders, the
device it runs on, the scene files it names, variants parsed from the command line, and
per-seed records averaged into fronts.

Every tool sets a scene up through measured_scene: the scene set up once
(tracing.scene_setup.set_up_scene: its BVH, the packed scene on the device, one VPL set) at the
render settings that every method of a run shares (the same VPLs, BVH, clamp and seed, so
methods are compared on the same inputs), as a MeasuredScene whose methods render it
(render, prepare, render_distributed), trace its G-buffer (gbuffer) and give its brute-force
reference (reference). No tool uploads a scene, draws VPLs, makes RenderSettings or traces a
G-buffer itself, so a change of how those are set up is made here alone."""
from __future__ import annotations

import argparse
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..base.settings import RenderSettings
from ..bench.shared import bundled_scenes
from ..device.opencl import Device, select_device
from ..pipeline.render import RenderResult, prepare_render, render
from ..scene.loader import Scene, load_scene
from ..tracing.gbuffer import GBuffer, primary_gbuffer
from ..tracing.scene_setup import SceneSetup, set_up_scene


def open_device(device: Device | None = None) -> Device:
    """device, or the default one opened ($WSPD_CL_DEVICE, else as `wspd-cl render` picks)."""
    return device if device is not None else Device.open(select_device(None))


def scene_file(name: str) -> Path:
    """A scene file: a path as given (e.g. scenes/family/family_05.toml), or a bundled scene's
    name (cornell_box: scenes/cornell_box.toml of the source checkout)."""
    if name.endswith(".toml") or "/" in name:
        return Path(name)
    return bundled_scenes("this tool") / f"{name}.toml"


def names(text: str) -> list[str]:
    """"a,b,c" -> ["a", "b", "c"] (the tools' comma lists)."""
    return [t.strip() for t in text.split(",") if t.strip()]


def numbers(text: str, kind=float) -> list:
    """"0.01,0.02" -> [0.01, 0.02] (kind: int or float)."""
    return [kind(t) for t in names(text)]


@dataclass
class MeasuredScene:
    """A scene as a tool measures it: name (its file's stem) and setup (tracing.scene_setup's
    SceneSetup: the scene, its BVH, the packed scene on the device, one VPL set and the settings
    of every render of the run, at one gather point per pixel), on device. Each render goes
    through render (or prepare, render_distributed), at any spp, on that device or another (a
    build variant's twin, a device of its own), over the same VPL set, BVH and packed scene."""
    name: str
    setup: SceneSetup
    device: Device

    @property
    def scene(self) -> Scene:
        return self.setup.scene

    @property
    def settings(self) -> RenderSettings:
        return self.setup.settings

    def inputs(self, spp: int = 1) -> dict:
        """The render arguments every render of the scene shares, by render's keyword names
        (settings at spp gather points per pixel, vpls, bvh, packed)."""
        return self.setup.render_args(spp=spp)

    def render(self, method, spp: int = 1, device: Device | None = None,
               **options) -> RenderResult:
        """method's render of the scene at spp on device (default the scene's); options:
        render's others (structure, pixels, ray_budget)."""
        return render(self.scene, device or self.device, method, **self.inputs(spp), **options)

    def prepare(self, method, spp: int = 1, **options):
        """The first half of method's render on the scene's device (pipeline/render.py's
        prepare_render: the G-buffer and method's structure): (PreparedRender, DeviceScenes)."""
        return prepare_render(self.scene, [self.device], method, **self.inputs(spp), **options)

    def render_distributed(self, client, method, spp: int = 1, **options) -> RenderResult:
        """method's render on the Dask cluster of client, prepared on the scene's device."""
        from ..pipeline.distributed import render_distributed
        return render_distributed(self.scene, client, self.device, method, **self.inputs(spp),
                                  **options)

    def gbuffer(self, spp: int = 1, device: Device | None = None) -> GBuffer:
        """The gather points of a render at spp (the same G-buffer a render traces), traced on
        device (default the scene's) and read back."""
        dscene = (self.setup.dscene if device is None or device is self.device
                  else self.setup.packed.to_device(device))
        return primary_gbuffer(dscene, replace(self.settings, spp=spp))

    def reference(self, spp: int = 1) -> np.ndarray:
        """Brute force's image at spp from the bench's reference cache (the same key as the
        bench's, so a bench run's references serve the tools), rendered and stored if
        missing."""
        from ..images.cache import ReferenceCache
        from ..methods import make_method
        cache = ReferenceCache(ReferenceCache.default_folder())
        key = cache.key(self.scene, self.setup.vpls, self.settings.resolution,
                        self.settings.clamp, self.device, spp)
        hit = cache.load(key)
        if hit is not None:
            return hit[0]
        r = self.render(make_method("brute"), spp=spp)
        cache.store(key, r.image, r.stats)
        return r.image


def measured_scene(device: Device, scene: str | Path | Scene, n_vpls: int,
                   resolution: int | tuple[int, int], *, seed: int | None = 0,
                   max_bounces: int | None = None, clamp: float | None = None) -> MeasuredScene:
    """The scene (a file, or a loaded Scene) set up for a run on device (set_up_scene): its BVH,
    the packed scene on device, one VPL set of n_vpls VPLs and the settings of every render, at
    resolution (pixels on a side, or (width, height)). seed: of the VPLs' light paths and of the
    settings (the gather points' jitter); None: the scene's own, as the bench's shared inputs.
    max_bounces, clamp: the scene's unless given."""
    if isinstance(scene, Scene):
        name = scene.name
    else:
        name = Path(scene).name.removesuffix(".toml")
        scene = load_scene(scene)
    s = scene.settings
    resolution = (resolution, resolution) if isinstance(resolution, int) else tuple(resolution)
    settings = RenderSettings(vpl_count=n_vpls,
                              max_bounces=s.max_bounces if max_bounces is None else max_bounces,
                              clamp=s.clamp if clamp is None else clamp,
                              seed=s.seed if seed is None else seed, resolution=resolution)
    return MeasuredScene(name, set_up_scene(scene, device, settings), device)


def each_scene(args, device: Device) -> Iterator[MeasuredScene]:
    """The scene files of a tool's arguments (scenes, vpls, resolution) set up in turn on
    device: measured_scene of each, with the VPL seed 0."""
    for path in args.scenes:
        yield measured_scene(device, path, args.vpls, args.resolution)


def parse_variants(text: str) -> dict[str, dict]:
    """"k=v,k=v;k=v" -> {variant: {parameter: int or float}} (an empty text: no variant)."""
    return {v: {k: float(x) if "." in x else int(x)
                for k, x in (kv.split("=") for kv in v.split(",") if kv)}
            for v in text.split(";") if v}


# The positional arguments the tools share, by name (tool_parser)
ARGUMENTS = {
    "resolution": dict(type=int, help="pixels on a side"),
    "vpls": dict(type=int, help="the VPLs of each scene's one VPL set"),
    "seeds": dict(type=int, help="representatives' seeds 0..SEEDS-1"),
    "variants": dict(type=parse_variants, help='wspd-tiles parameters, ";" between variants '
                     '(e.g. "corrections=0;corrections=1")'),
    "out": dict(help="the records' JSON file"),
    "scenes": dict(nargs="+", help="scene files"),
}


def tool_parser(module: str, doc: str, positionals: str = "") -> argparse.ArgumentParser:
    """The argument parser of the tool `python -m module`, described by doc's first line, with
    the shared positional arguments positionals names (ARGUMENTS), in that order."""
    p = argparse.ArgumentParser(prog=f"python -m {module}", description=doc.splitlines()[0])
    for name in positionals.split():
        p.add_argument(name, **ARGUMENTS[name])
    return p


def seed_averaged_fronts(raw: list[dict], vpls: int) -> list[dict]:
    """Per (scene, method, knob) of raw records (keys scene, method, knob, rmse, p99, s; one per
    seed), the knob-sweep record that bench/analysis.equal_error_ratios reads: rel_rmse and p99
    the means over the seeds, render_s the median."""
    out = []
    for key in dict.fromkeys((r["scene"], r["method"], r["knob"]) for r in raw):
        sub = [r for r in raw if (r["scene"], r["method"], r["knob"]) == key]
        out.append({"scene": key[0], "vpls": vpls, "method": key[1], "knob": key[2],
                    "sweep": "knob", "rel_rmse": float(np.mean([r["rmse"] for r in sub])),
                    "p99": float(np.mean([r["p99"] for r in sub])),
                    "render_s": float(np.median([r["s"] for r in sub]))})
    return out


def image_errors(ref: np.ndarray, image: np.ndarray) -> tuple[float, float]:
    """(relative RMSE, p99 of the per-pixel relative error) of image against ref: the two of
    images/metrics.compare_images' figures the tools read, without its FLIP and SSIM (FLIP of
    an HDR image takes about a second even at 16x16 pixels)."""
    from ..images.metrics import relative_error_map, relative_rmse
    return (relative_rmse(image, ref),
            float(np.percentile(relative_error_map(image, ref), 99)))


def tile_ratio(rays: np.ndarray, tile: int = 8) -> float:
    """The heaviest tile x tile block's mean rays per pixel over the median of the pixels that
    trace rays (at least 1), of an image's (h, w) rays (blocks of whole tiles only)."""
    h, w = (s // tile * tile for s in rays.shape)
    a = rays.astype(float)
    blocks = a[:h, :w].reshape(h // tile, tile, w // tile, tile).mean(axis=(1, 3))
    traced = a[a > 0]
    return float(blocks.max() / max(np.median(traced) if traced.size else 0.0, 1.0))
