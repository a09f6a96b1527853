"""Per scene (one VPL set) and seeds 0..S-1: wspd-tiles at its default; the heaviest 8x8 tile's
mean rays per pixel over the median of the pixels that trace rays, and the rays per pixel
(docs/wspd-tiles.md, "What holds now").

python -m wspd_cl.tools.wspd_tiles_heavy_tiles_measure VPLS RES SEEDS SCENE.toml ...
(100000 128 8 over the bundled scenes: about 2 minutes on 2 cores)."""
from __future__ import annotations

import argparse

import numpy as np

from ..methods import make_method
from .common import each_scene, open_device, tile_ratio, tool_parser


def parser() -> argparse.ArgumentParser:
    return tool_parser("wspd_cl.tools.wspd_tiles_heavy_tiles_measure", __doc__,
                       "vpls resolution seeds scenes")


def main(argv=None, device=None) -> dict[str, dict]:
    """Per scene: the seeds' tile ratios, the mean rays per pixel and the median seconds."""
    a = parser().parse_args(argv)
    out = {}
    for ms in each_scene(a, open_device(device)):
        ratios, rays, secs = [], [], []
        for seed in range(a.seeds):
            r = ms.render(make_method("wspd-tiles", seed=seed))
            per_pixel = r.rays.reshape(a.resolution, a.resolution)
            ratios.append(tile_ratio(per_pixel))
            rays.append(float(per_pixel.mean()))
            secs.append(r.stats["render_s"])
        out[ms.name] = {"tile_ratios": ratios, "rays": float(np.mean(rays)),
                        "render_s": float(np.median(secs))}
        print(ms.name, "worst tile / median per seed:", " ".join(f"{x:.1f}" for x in ratios),
              f"| rays/px mean {np.mean(rays):.0f}, render s median {np.median(secs):.2f}",
              flush=True)
    return out


if __name__ == "__main__":
    main()
