"""The render settings: what every render of a scene takes besides the method and the devices,
validated in one place (RenderSettings.checked), whether they come from a scene file, the
command line or Python."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .errors import UserError

MAX_SPP = 256                  # gather points per pixel, at most
MAX_PIXELS = 8192 * 8192       # pixels of an image, at most


def check_resolution(resolution, source: str) -> tuple[int, int]:
    """resolution (width, height) as ints, both positive and at most MAX_PIXELS in all; a
    UserError naming source otherwise."""
    w, h = resolution
    if w <= 0 or h <= 0:
        raise UserError(f"{source}: resolution must be positive, got {w}x{h}")
    if w * h > MAX_PIXELS:
        raise UserError(f"{source}: resolution {w}x{h} is larger than 8192x8192 pixels")
    return int(w), int(h)


def check_spp(spp, source: str) -> int:
    """spp (gather points per pixel) as an int in [1, MAX_SPP]; a UserError naming source
    (the setting itself, e.g. "--spp") otherwise."""
    if isinstance(spp, bool) or not isinstance(spp, (int, np.integer)) or not 1 <= spp <= MAX_SPP:
        raise UserError(f"{source} must be an integer from 1 to {MAX_SPP}, got {spp!r}")
    return int(spp)


@dataclass(frozen=True)
class RenderSettings:
    """vpl_count: number of virtual point lights (the scene file's and the command line's
    `vpls`); max_bounces: diffuse bounces per light path (0 = direct VPLs only); clamp: minimum
    VPL distance as a fraction of the scene's bounding-box diagonal; seed: RNG seed of the light
    paths and of the gather points' jitter; resolution: (width, height) in pixels; spp: gather
    points per pixel (tracing/gbuffer.py)."""
    vpl_count: int = 50000
    max_bounces: int = 2
    clamp: float = 0.01
    seed: int = 0
    resolution: tuple[int, int] = (256, 256)
    spp: int = 1

    def checked(self, source: str, resolution_source: str | None = None,
                spp_source: str | None = None) -> "RenderSettings":
        """These settings, each checked, as ints and floats; a UserError naming source (a
        file, "options"), resolution_source for the resolution (default source) and
        spp_source for spp (default "SOURCE: spp") otherwise."""
        if self.vpl_count <= 0:
            raise UserError(f"{source}: vpls must be positive, got {self.vpl_count}")
        if self.max_bounces < 0:
            raise UserError(f"{source}: max_bounces must be >= 0, got {self.max_bounces}")
        if not (math.isfinite(self.clamp) and self.clamp >= 0):
            raise UserError(f"{source}: clamp must be a finite number >= 0, got {self.clamp}")
        if not 0 <= self.seed < 2**32:
            raise UserError(f"{source}: seed must be in [0, 2^32), got {self.seed}")
        resolution = check_resolution(self.resolution, resolution_source or source)
        spp = check_spp(self.spp, spp_source or f"{source}: spp")
        return replace(self, vpl_count=int(self.vpl_count), max_bounces=int(self.max_bounces),
                       clamp=float(self.clamp), seed=int(self.seed), resolution=resolution,
                       spp=spp)

    @property
    def width(self) -> int:
        return self.resolution[0]

    @property
    def height(self) -> int:
        return self.resolution[1]
