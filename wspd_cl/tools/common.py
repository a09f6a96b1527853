"""The common start of the docs' wspd-tiles measure scripts (docs/wspd_tiles_*_measure.py): a
scene with one VPL set and BVH that every method of a run shares, variants parsed from the
command line, and per-seed records averaged into fronts."""
from dataclasses import replace

import numpy as np

from wspd_cl.base.settings import RenderSettings
from wspd_cl.pipeline.render import render
from wspd_cl.scene.loader import load_scene
from wspd_cl.tracing.packed_scene import DeviceScene
from wspd_cl.tracing.vpls import generate_vpls
from wspd_cl.structures.bvh import build_bvh


def measured_scene(dev, path: str, n_vpls: int, res: int):
    """(name, go): the scene file's stem, and go(method, spp=1, **render_options) ->
    RenderResult, a render at res x res pixels (spp gather points each) with the scene's
    bounces and clamp over one VPL set (seed 0) and one BVH."""
    scene = load_scene(path)
    bvh = build_bvh(scene.triangles)
    vpls, _ = generate_vpls(dev, DeviceScene.upload(dev, scene, bvh), n_vpls,
                            scene.settings.max_bounces, 0)
    settings = RenderSettings(vpl_count=n_vpls, max_bounces=scene.settings.max_bounces,
                              clamp=scene.settings.clamp, seed=0, resolution=(res, res))
    name = path.split("/")[-1].removesuffix(".toml")
    return name, lambda method, spp=1, **kw: render(scene, dev, method, replace(settings, spp=spp),
                                                    vpls=vpls, bvh=bvh, **kw)


def parse_variants(text: str) -> dict[str, dict]:
    """"k=v,k=v;k=v" -> {variant: {parameter: int or float}}."""
    return {v: {k: float(x) if "." in x else int(x)
                for k, x in (kv.split("=") for kv in v.split(",") if kv)}
            for v in text.split(";")}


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
