"""Virtual point lights: generation on the device from light paths, and save/load (.npz)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyopencl.array as cla

from ..base.arrays import padded4
from ..device.opencl import event_seconds
from ..device.scans import device_scans
from .packed_scene import DeviceScene
from ..base.errors import UserError
from ..base.settings import RenderSettings


@dataclass
class VPLs:
    """position: (n, 4) float32, xyz + bounce in w (0 = on an emitter); normal: (n, 4) float32,
    unit, on the emitting side; intensity: (n, 4) float32, rgb radiant intensity along the normal
    (W/sr per unit of the scene's radiance x area): a VPL emits I cos(theta), power pi * I.
    n_paths: light paths the set was drawn from; seed, max_bounces: how it was drawn."""
    position: np.ndarray
    normal: np.ndarray
    intensity: np.ndarray
    n_paths: int
    seed: int
    max_bounces: int
    scene: str = ""

    def __len__(self) -> int:
        return len(self.position)

    @classmethod
    def from_arrays(cls, position, intensity, normal=None) -> "VPLs":
        """VPLs from (n, 3) positions and RGB intensities (and unit normals, default +z)."""
        n = len(position)
        normal = np.tile([0.0, 0.0, 1.0], (n, 1)) if normal is None else normal
        return cls(padded4(position), padded4(normal), padded4(intensity), n, 0, 0)

    def save(self, path: str | Path) -> None:
        with open(path, "wb") as f:
            np.savez(f, position=self.position, normal=self.normal, intensity=self.intensity,
                     n_paths=self.n_paths, seed=self.seed, max_bounces=self.max_bounces,
                     scene=self.scene)

    @classmethod
    def load(cls, path: str | Path) -> "VPLs":
        path = Path(path)
        if not path.is_file():
            raise UserError(f"{path}: VPL file not found")
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in ("position", "normal", "intensity")}
                meta = {k: int(z[k]) for k in ("n_paths", "seed", "max_bounces")}
                meta["scene"] = str(z["scene"]) if "scene" in z.files else ""
        except Exception:
            raise UserError(f"{path}: not a wspd-cl VPL file (an .npz written by --save-vpls)") from None
        n = len(arrays["position"])
        for key, a in arrays.items():
            if a.shape != (n, 4) or a.dtype != np.float32:
                raise UserError(f"{path}: '{key}' must be ({n}, 4) float32, got {a.shape} {a.dtype}")
            if not np.isfinite(a).all():
                raise UserError(f"{path}: '{key}' holds NaN or infinite values")
        if n == 0:
            raise UserError(f"{path}: holds no VPL")
        if (arrays["intensity"][:, :3] < 0).any():
            raise UserError(f"{path}: 'intensity' has negative values")
        lengths = np.linalg.norm(arrays["normal"][:, :3], axis=1)
        if (np.abs(lengths - 1) > 1e-3).any():
            raise UserError(f"{path}: 'normal' holds vectors that are not of unit length")
        return cls(**arrays, **meta)


def generate_vpls(dscene: DeviceScene, settings: RenderSettings) -> tuple[VPLs, float]:
    """Exactly settings.vpl_count VPLs from light paths 0, 1, 2, ... of settings.max_bounces
    bounces, seeded by settings.seed, traced on dscene's device: the first count VPLs in path
    order (the last path may lose its deepest bounces), intensities divided by the number of
    paths they come from. Launches of light paths until they hold count VPLs (each launch reads
    back one number, its VPL count), then the VPLs compacted on the device into (count, 4)
    arrays, read back once. Returns (VPLs, kernel seconds)."""
    device = dscene.device
    count, max_bounces, seed = settings.vpl_count, settings.max_bounces, settings.seed
    paths_kernel = device.programs.kernel("vpl.cl", "light_paths")
    per_path = max_bounces + 1
    slots = (count + 64) * per_path * 16
    device.check_fits(3 * slots + 2 * 48 * count, slots, f"--vpls {count}")
    q, scans = device.queue, device_scans(device)
    total_count = cla.empty(q, 1, np.int32)
    launches = []                 # (first path, paths, slot arrays, counts, offsets, VPLs before)
    first, total, events = 0, 0, []
    while total < count:
        per_path_seen = total / first if first else per_path   # >= 1: every path has a direct VPL
        batch = math.ceil(1.05 * (count - total) / per_path_seen) + 64
        bufs = [device.array(np.float32, batch * per_path, (4,)) for _ in range(3)]
        counts, offsets = cla.empty(q, batch, np.int32), cla.empty(q, batch, np.int32)
        events.append(paths_kernel(q, (batch,), first_path=first, n_paths=batch, seed=seed,
                                   max_bounces=max_bounces, eps=dscene.eps,
                                   emitter_cdf=dscene.emitter_cdf, emitter_tri=dscene.emitter_tri,
                                   n_emitters=dscene.n_emitters, total_power=dscene.total_power,
                                   **dscene.traced_args(), vpl_pos=bufs[0],
                                   vpl_normal=bufs[1], vpl_intensity=bufs[2], count=counts.data))
        events.append(scans["slots"](counts, offsets, total_count, queue=q))
        launches.append((first, batch, bufs, counts, offsets, total))
        total += int(total_count.get(queue=q)[0])
        first += batch
    # the paths kept: up to the one holding the count-th VPL
    last_first, last_batch, _, last_counts, last_offsets, before = launches[-1]
    at = cla.empty(q, 1, np.int32)
    events.append(device.programs.kernel("vpl.cl", "path_of_vpl")(
        q, (last_batch,), n_paths=last_batch, wanted=count - 1 - before, offset=last_offsets.data,
        count=last_counts.data, at=at.data))
    n_paths = last_first + int(at.get(queue=q)[0]) + 1
    out = [device.array(np.float32, count, (4,)) for _ in range(3)]
    compact = device.programs.kernel("vpl.cl", "compact_vpls")
    for _, batch, bufs, counts, offsets, before in launches:
        events.append(compact(q, (batch,), n_paths=batch, per_path=per_path, first=before,
                              limit=count, n_kept=n_paths, offset=offsets.data,
                              count=counts.data, path_pos=bufs[0], path_normal=bufs[1],
                              path_intensity=bufs[2], vpl_pos=out[0], vpl_normal=out[1],
                              vpl_intensity=out[2]))
    pos, nrm, intensity = (device.read(a) for a in out)
    vpls = VPLs(pos, nrm, intensity, n_paths, seed, max_bounces)
    return vpls, event_seconds(events)
