"""Rendered images on disk, keyed by everything that makes them: the brute-force references of
`wspd-cl bench` and the path-traced truths of `wspd-cl truth`."""
from __future__ import annotations

import functools
import hashlib
import json
import os
from pathlib import Path

import numpy as np

from ..device.kernel_sources import sources_digest
from ..device.opencl import Device
from ..base.errors import UserError
from ..scene.loader import Scene
from ..tracing.vpls import VPLs


# what a reference image depends on: the primary rays (the G-buffer) and brute force, with every
# header they include (device.kernel_sources; the VPLs themselves are hashed as arrays)
REFERENCE_KERNELS = ("primary.cl", "brute.cl")


@functools.lru_cache(maxsize=1)
def kernel_sources_digest() -> str:
    """A hash of the kernel sources a reference is rendered with: a cached image is stale when
    they change (and only then: a new method's kernels keep the references)."""
    return sources_digest(REFERENCE_KERNELS)


def cache_folder(kind: str) -> Path:
    """The default folder of a cache: $XDG_CACHE_HOME/wspd-cl/<kind> (default
    ~/.cache/wspd-cl/<kind>); kind "references" (brute force) or "truth" (Mitsuba)."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "wspd-cl" / kind


def chosen_cache(cache: str | None, no_cache: bool, kind: str) -> Path | None:
    """The folder the options --cache DIR / --no-cache pick (None: no caching), else kind's
    default folder."""
    return None if no_cache else Path(cache) if cache else cache_folder(kind)


class ReferenceCache:
    """Brute-force references on disk: <folder>/<key>.exr (linear float32 image) beside
    <key>.json (its render statistics). The key hashes the scene's arrays and camera, the VPL
    set, the resolution, the clamp, the device (whose time the statistics hold) and the kernel
    sources. folder None: no caching."""

    def __init__(self, folder: str | Path | None):
        self.folder = None if folder is None else Path(folder)

    @staticmethod
    def default_folder() -> Path:
        return cache_folder("references")

    @staticmethod
    def key(scene: Scene, vpls: VPLs, resolution, clamp: float, device: Device,
            spp: int = 1, pixels: np.ndarray | None = None) -> str:
        """pixels: the row-major ids of a reference of those pixels only (images/sampled.py)."""
        h = hashlib.sha256()
        for a in (scene.triangles, scene.albedo, scene.emission, vpls.position, vpls.normal,
                  vpls.intensity) + (() if pixels is None else (np.asarray(pixels, np.int64),)):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr((scene.camera, tuple(resolution), float(clamp), device.name,
                       kernel_sources_digest()) + ((int(spp),) if spp != 1 else ())).encode())
        return h.hexdigest()[:32]

    def load(self, key: str) -> tuple[np.ndarray, dict] | None:
        from .files import read_image
        if self.folder is None:
            return None
        exr, meta = self.folder / f"{key}.exr", self.folder / f"{key}.json"
        if not (exr.is_file() and meta.is_file()):
            return None
        try:
            return read_image(exr), json.loads(meta.read_text())
        except (UserError, ValueError, OSError):    # a damaged entry is rendered again
            return None

    def store(self, key: str, image: np.ndarray, stats: dict) -> None:
        from .files import atomic_outputs, write_image
        if self.folder is None:
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        with atomic_outputs(self.folder / f"{key}.exr", self.folder / f"{key}.json") as (exr, meta):
            write_image(exr, image)
            meta.write_text(json.dumps(stats) + "\n")
