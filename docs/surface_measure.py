"""What surfaces beyond Lambertian (textures, shading normals, mirrors, glass, cut-outs) cost the
scenes that have none: the bundled scenes rendered by this checkout and by a base commit from
before them, interleaved, on the same device, in one run.

    python docs/surface_measure.py [--base REV] [--repeat K] [--vpls N] [--resolution WxH]

For each scene and both checkouts: `wspd-cl render` (the default method at its defaults, the
scene's seed) K times in alternation, each a process of its own, its --stats read back. Prints
the medians of the time to image (scene load to image, without the kernel build: the programs
are cached by the OpenCL runtime after the first run) and of the shading (render_s), their
ratio (this checkout over the base), and whether the two images are the same bit for bit.
The base checkout is a `git worktree` in a temporary folder, removed at the end. About 10
minutes with the defaults on 2 cores.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SCENES = ("cornell_box", "sphere_hall", "lamp_city")
TIMES = ("scene_load_s", "bvh_build_s", "vpl_generation_s", "gbuffer_s", "method_build_s",
         "render_s")


def render(checkout: Path, scene: str, out: Path, vpls: int, resolution: str) -> dict:
    """One render by the checkout's own code (python -m wspd_cl run from it): its stats."""
    stats = out.with_suffix(".json")
    subprocess.run([sys.executable, "-m", "wspd_cl", "render", str(ROOT / "scenes" / f"{scene}.toml"),
                    "-o", str(out), "--vpls", str(vpls), "--resolution", resolution, "-q",
                    "--stats", str(stats)], cwd=checkout, check=True)
    return json.loads(stats.read_text())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--base", default="8435b31", help="the commit before surfaces (default 8435b31)")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--vpls", type=int, default=100000)
    p.add_argument("--resolution", default="128x128")
    args = p.parse_args()
    sys.path.insert(0, str(ROOT))
    from wspd_cl.image import read_image

    with tempfile.TemporaryDirectory(prefix="wspd-cl-surface-") as tmp:
        tmp = Path(tmp)
        base = tmp / "base"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(base),
                        args.base], check=True)
        try:
            print(f"base {args.base} against this checkout; {args.vpls} VPLs, {args.resolution}, "
                  f"{args.repeat} renders each, interleaved")
            print("| scene | time to image, base (s) | this (s) | ratio | shading, base (s) | "
                  "this (s) | ratio | same image |")
            print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
            for scene in SCENES:
                runs = {"base": [], "this": []}
                for k in range(args.repeat + 1):           # the first of each: a warm-up
                    for name, checkout in (("base", base), ("this", ROOT)):
                        s = render(checkout, scene, tmp / f"{name}.exr", args.vpls,
                                   args.resolution)
                        if k:
                            runs[name].append(s)
                same = np.array_equal(read_image(tmp / "base.exr"), read_image(tmp / "this.exr"))
                total = {n: statistics.median(sum(s[t] for t in TIMES) for s in r)
                         for n, r in runs.items()}
                shade = {n: statistics.median(s["render_s"] for s in r) for n, r in runs.items()}
                print(f"| {scene} | {total['base']:.3f} | {total['this']:.3f} | "
                      f"{total['this'] / total['base']:.3f} | {shade['base']:.3f} | "
                      f"{shade['this']:.3f} | {shade['this'] / shade['base']:.3f} | "
                      f"{'yes' if same else 'no'} |", flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)],
                           check=False)


if __name__ == "__main__":
    main()
