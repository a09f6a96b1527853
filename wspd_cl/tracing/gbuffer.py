"""The shading points of an image, its gather points: spp camera rays per pixel, traced on a
device (kernels/primary.cl), and the same rays in numpy.

A pixel's spp gather points are the strata of a cols x rows grid over its footprint
(`base.settings.sample_grid`), each jittered within its stratum (kernels/include/rng.h, keyed by the render's seed
and the gather point's id: the same points on every device); with spp = 1 the one gather point
is the pixel centre. The gather points of a width x height image form the (width x cols) x
(height x rows) grid of strata, row-major from the top: gather point (X, Y) belongs to pixel
(X // cols, Y // rows). Every method shades that grid as an image of its own; the image is the
mean of each pixel's gather points (a box filter over the pixel)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..base.rng import uniform4
from ..base.settings import RenderSettings, sample_grid
from ..device.kernel_constants import RNG_STREAM_CAMERA
from ..device.opencl import Device, DeviceArray, event_seconds
from ..scene.loader import Camera
from .packed_scene import DeviceScene

def jitter(n_points: int, spp: int, seed: int) -> np.ndarray:
    """(n_points, 2) float32: each gather point's position within its stratum, in [0, 1)^2
    (0.5, 0.5 at spp 1), as kernels/primary.cl draws it."""
    if spp == 1:
        return np.full((n_points, 2), 0.5, np.float32)
    return uniform4(seed, RNG_STREAM_CAMERA, np.arange(n_points, dtype=np.uint32))[:, :2]


@dataclass(frozen=True)
class GBuffer:
    """The gather points, traced once: (n, 4) float32 arrays per gather point, in gather-grid
    order (width x height, row-major, y = 0 at the top): position (w = 1 on a hit), normal facing
    the camera, albedo, emitted radiance towards the camera; spp: gather points per pixel (the
    image is width / cols x height / rows pixels, see sample_grid); seconds: kernel time of the
    camera rays. Host arrays only (picklable)."""
    pos: np.ndarray
    normal: np.ndarray
    albedo: np.ndarray
    emission: np.ndarray
    width: int
    height: int
    seconds: float
    spp: int = 1

    NAMES = ("g_pos", "g_normal", "g_albedo", "g_emission")   # their kernel argument names

    @property
    def n_pixels(self) -> int:
        """The gather points (the pixels of the grid every method shades)."""
        return self.width * self.height

    @property
    def sample_grid(self) -> tuple[int, int]:
        """(cols, rows) of each pixel's strata (base.settings.sample_grid of spp)."""
        return sample_grid(self.spp)

    @property
    def hit(self) -> np.ndarray:
        """(n,) bool: the gather points whose camera ray hits a surface."""
        return self.pos[:, 3] > 0.5

    def of_pixels(self, pixels: np.ndarray) -> "GBuffer":
        """The gather points of the image's pixels (row-major ids, (k,) int) as the G-buffer
        of a k x 1 image at the same spp: pixel s of it holds pixel pixels[s]'s gather points,
        in the same places of its stratum grid."""
        cols, rows = self.sample_grid
        width = self.width // cols
        x, y = np.asarray(pixels) % width, np.asarray(pixels) // width
        j, i = np.mgrid[0:rows, 0:cols]                          # (rows, cols) within a pixel
        gx = x[None, :, None] * cols + i[:, None, :]             # (rows, k, cols)
        gy = y[None, :, None] * rows + j[:, None, :]
        ids = (gy * self.width + gx).ravel()                     # the k x 1 image's grid order
        return GBuffer(self.pos[ids], self.normal[ids], self.albedo[ids], self.emission[ids],
                       len(x) * cols, rows, self.seconds, self.spp)

    def upload(self, device: Device) -> dict[str, DeviceArray]:
        """The G-buffer on device, by kernel argument name."""
        return {k: device.upload(a) for k, a in
                zip(self.NAMES, (self.pos, self.normal, self.albedo, self.emission))}


def camera_vectors(camera: Camera, width: int, height: int) -> tuple[np.ndarray, ...]:
    """origin, forward (unit), right and up scaled to the image plane at distance 1 (float4),
    for an image of width x height pixels."""
    pos, at, up = (np.asarray(v, dtype=np.float64)
                   for v in (camera.position, camera.look_at, camera.up))
    forward = (at - pos) / np.linalg.norm(at - pos)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    tan_half = math.tan(math.radians(camera.fov) / 2)
    vecs = (pos, forward, right * tan_half * width / height, true_up * tan_half)
    return tuple(np.append(v, 0.0).astype(np.float32) for v in vecs)


def camera_rays(camera: Camera, settings: RenderSettings) -> tuple[np.ndarray, np.ndarray]:
    """The gather points' camera rays of settings' image (its resolution, spp and seed), in
    gather-grid order, as kernels/primary.cl forms them: (n, 3) float64 origins and unit
    directions."""
    gw, gh = settings.gather_grid
    origin, forward, right, up = (v[:3].astype(np.float64)
                                  for v in camera_vectors(camera, settings.width, settings.height))
    y, x = np.mgrid[0:gh, 0:gw]
    j = jitter(gw * gh, settings.spp, settings.seed).astype(np.float64)
    sx = 2 * (x.ravel() + j[:, 0]) / gw - 1
    sy = 1 - 2 * (y.ravel() + j[:, 1]) / gh
    d = forward + sx[:, None] * right + sy[:, None] * up
    return np.broadcast_to(origin, d.shape), d / np.linalg.norm(d, axis=1, keepdims=True)


def primary_gbuffer(dscene: DeviceScene, settings: RenderSettings) -> GBuffer:
    """The G-buffer of settings' gather points (its resolution and spp, jitter seeded by its
    seed) seen by the scene's camera, traced on dscene's device (kernels/primary.cl) and read
    back."""
    device = dscene.device
    gw, gh = settings.gather_grid
    n = gw * gh
    bufs = {k: device.array(np.float32, n, (4,)) for k in GBuffer.NAMES}
    kernel = device.programs.kernel("primary.cl", "primary_rays")
    origin, forward, right, up = camera_vectors(dscene.packed.camera, settings.width,
                                                settings.height)
    ev = kernel(device.queue, (n,), width=gw, height=gh, seed=np.uint32(settings.seed),
                jittered=int(settings.spp > 1), eps=dscene.eps, origin=origin, forward=forward,
                right=right, up=up, **dscene.traced_args(), **bufs)
    ev.wait()
    arrays = [device.read(bufs[k]) for k in GBuffer.NAMES]
    return GBuffer(*arrays, gw, gh, event_seconds([ev]), settings.spp)
