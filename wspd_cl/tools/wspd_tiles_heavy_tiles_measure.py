"""Per scene (one VPL set) and seeds 0..S-1: wspd-tiles at its default; the heaviest 8x8 tile's
mean rays per pixel over the median of the pixels that trace rays, and the rays per pixel
(docs/wspd-tiles.md, "The estimate's floor, measured").

python docs/wspd_tiles_heavy_tiles_measure.py VPLS RES SEEDS SCENE.toml ...
(100000 128 8 over the bundled scenes: about 2 minutes on 2 cores)."""
import sys
import numpy as np
from wspd_cl.device.opencl import Device, select_device
from wspd_cl.methods import make_method
from measure_scene import measured_scene
dev = Device.open(select_device())
N, res, S = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
for path in sys.argv[4:]:
    name, go = measured_scene(dev, path, N, res)
    ratios, rays, secs = [], [], []
    for seed in range(S):
        r = go(make_method("wspd-tiles", seed=seed))
        a = r.rays.reshape(res, res).astype(float)
        ratios.append(a.reshape(res // 8, 8, res // 8, 8).mean(axis=(1, 3)).max() / max(np.median(a[a > 0]), 1))
        rays.append(a.mean()); secs.append(r.stats["render_s"])
    print(name, "worst tile / median per seed:", " ".join(f"{x:.1f}" for x in ratios), f"| rays/px mean {np.mean(rays):.0f}, render s median {np.median(secs):.2f}", flush=True)
