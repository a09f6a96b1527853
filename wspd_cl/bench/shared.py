"""What every bench shares: the render inputs of a comparison (one VPL set, one BVH, one clamp
for every method), progress lines stamped with the run's time, what a run ran on, and where
the bundled scenes are."""
from __future__ import annotations

import os
import time
from dataclasses import replace
from pathlib import Path

from ..base.errors import UserError
from ..device.opencl import Device
from ..scene.loader import Scene
from ..tracing.scene_setup import set_up_scene


def shared_inputs(device: Device, scene: Scene, bvh, n: int, resolution) -> dict:
    """The render arguments every method of a comparison shares (SceneSetup.render_args): one
    VPL set of n VPLs drawn on device with the scene's bounces and seed, the BVH and the scene
    packed with it, and the settings (the scene's clamp and seed, resolution: width, height in
    pixels, one gather point each), by render's keyword names."""
    settings = replace(scene.settings, vpl_count=n, resolution=tuple(resolution), spp=1)
    return set_up_scene(scene, device, settings, bvh=bvh).render_args()


def with_spp(common: dict, spp: int) -> dict:
    """shared_inputs' render arguments at spp gather points per pixel."""
    return {**common, "settings": replace(common["settings"], spp=spp)}


class Timed:
    """Progress lines stamped with the seconds since the run started."""

    def __init__(self, progress=print):
        self.say, self.t0 = progress, time.perf_counter()

    def _log(self, message: str) -> None:
        self.say(f"[{time.perf_counter() - self.t0:6.0f} s] {message}")


def run_meta(device: Device, scenes: list[Scene], plan) -> dict:
    """What a bench run ran on: date, device, machine, scenes and the plan (a dataclass)."""
    import platform
    d = device.context.devices[0]
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), cpu)
    except OSError:
        pass
    return {"date": time.strftime("%Y-%m-%d"), "device": device.name,
            "device_version": d.version.strip(), "driver_version": d.driver_version.strip(),
            "compute_units": int(d.max_compute_units), "cpu": cpu,
            "logical_cpus": os.cpu_count(), "python": platform.python_version(),
            "scenes": [{"name": s.name, "triangles": int(len(s.triangles)),
                        "emitter_triangles": int(s.emitter_mask.sum())} for s in scenes],
            "plan": dict(vars(plan))}


def bundled_scenes(command: str) -> Path:
    """The scenes/ folder of a source checkout: beside the package (an editable install) or in
    the current folder (a clone with `pip install .`)."""
    for folder in (Path(__file__).resolve().parents[2] / "scenes", Path.cwd() / "scenes"):
        if (folder / "cornell_box.toml").is_file():
            return folder
    raise UserError(f"{command}: name the scene files (the bundled scenes are in scenes/ of a "
                    "source checkout: run it from there)")
