"""Generate the scene family: 20 seeded scenes that vary what light clustering is sensitive to,
for `wspd-cl bench --family` (a verdict holds when it holds over the family, not on one scene).

What it makes
-------------
Scene k (family_00 .. family_19) draws from numpy's default_rng((SEED, k)). Its main feature
cycles with k % 5, so that every feature appears four times, each time with other draws:

0 grating      a grating of 8-40 thin slats (or, every other time, a row of thin poles) between
               the lights and the floor: visibility changes inside clusters
1 many lights  16-96 small ceiling lights of 1-10 % of the ceiling's width
2 indirect     a partition wall with a door: the camera's half of the room is lit only by light
               that bounces through the door
3 fine mesh    a displaced icosphere of 1,280-5,120 triangles (a small, finely meshed object)
               beside the room's large walls
4 open         no walls: a large floor with boxes on it under the lights, the light escaping

and, in every scene: a room of width, depth 2-8 and height 2-4 (walls of one random grey-tinted
albedo, a floor of another), 1-4 lights (1-96 for feature 1) whose half-widths are log-uniform
between 1 % and 30 % of the room's width, radiance set so that their total power is the same
in every scene; a few boxes; the whole scene scaled by a log-uniform factor in [0.01, 100]
(the clamp and ray offsets are relative: the scale tests that nothing else is absolute). The
camera stands in the room at mid height near one wall, looking across it.

Each scene is one TOML (128 x 128 pixels, 100,000 VPLs, 2 bounces; the bench sets its own) and
one OBJ + MTL in meshes/, written with the stress scenes' writers (Kd = albedo, Ke = radiance).

Regenerate
----------
    python scenes/family/make_family.py

Deterministic: rerunning it reproduces the committed files (a test checks).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "stress"))
from make_stress import box, quad, toml, write_obj  # noqa: E402

SEED = 20261222
COUNT = 20
FEATURES = ("grating", "many lights", "indirect", "fine mesh", "open")
TOTAL_POWER = 40.0          # of every scene's lights together, at scale 1


def tinted(rng, lo, hi):
    """A grey of lightness in [lo, hi] with a slight random tint."""
    return tuple(float(x) for x in np.clip(rng.uniform(lo, hi) * rng.uniform(0.85, 1.15, 3), 0, 0.95))


def lights(rng, count, width, depth, height, x_range=None):
    """count ceiling lights facing down, half-widths log-uniform in [1 %, 30 %] of the width,
    radiance for TOTAL_POWER in all: [(triangles, albedo, emission)]."""
    lo, hi = x_range or (-width / 2, width / 2)
    halves = np.exp(rng.uniform(np.log(0.01 * width), np.log(0.3 * width), count))
    halves = np.minimum(halves, 0.45 * min(hi - lo, depth))
    area = (4 * halves * halves).sum()
    radiance = TOTAL_POWER / (np.pi * area)
    colour = rng.uniform(0.8, 1.0, 3)
    parts = []
    for h in halves:
        x = rng.uniform(lo + h, hi - h)
        z = rng.uniform(-depth / 2 + h, depth / 2 - h)
        parts.append((quad([x, height - 1e-3 * height, z], [h, 0, 0], [0, 0, h]),
                      (0.5, 0.5, 0.5), tuple(float(c) for c in radiance * colour)))
    return parts


def icosphere_blob(rng, centre, radius, subdivisions):
    """A displaced icosphere (normals outward): 20 * 4^subdivisions triangles."""
    import trimesh
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = sphere.vertices * (1 + 0.15 * np.sin(rng.uniform(2, 6) * sphere.vertices @ rng.normal(size=3)))[:, None]
    return v[sphere.faces] * radius + np.asarray(centre)


def family_scene(k: int):
    """(name, description, parts, camera, scale) of scene k."""
    rng = np.random.default_rng((SEED, k))
    feature = FEATURES[k % len(FEATURES)]
    w, d, h = rng.uniform(2, 8), rng.uniform(2, 8), rng.uniform(2, 4)
    walls, floor, things = tinted(rng, 0.4, 0.8), tinted(rng, 0.2, 0.6), tinted(rng, 0.3, 0.8)
    parts, what = [], feature
    if feature == "open":
        big = 10 * max(w, d)
        parts.append((quad([0, 0, 0], [0, 0, big], [big, 0, 0]), floor, (0, 0, 0)))   # faces +y
    else:
        parts.append((box([-w / 2, 0, -d / 2], [w / 2, h, d / 2], inward=True), walls, (0, 0, 0)))
    n_lights = int(rng.integers(16, 97)) if feature == "many lights" else int(rng.integers(1, 5))
    x_range = (0.1 * w, w / 2) if feature == "indirect" else None
    parts += lights(rng, n_lights, w, d, h, x_range)
    for _ in range(int(rng.integers(1, 4))):            # a few boxes on the floor
        size = rng.uniform(0.1, 0.3, 3) * [w, h, d]
        c = [rng.uniform(-w / 2 + size[0], w / 2 - size[0]), 0,
             rng.uniform(-d / 2 + size[2], d / 2 - size[2])]
        parts.append((box([c[0] - size[0] / 2, 0, c[2] - size[2] / 2],
                          [c[0] + size[0] / 2, size[1], c[2] + size[2] / 2]), things, (0, 0, 0)))
    if feature == "grating":
        count = int(rng.integers(8, 41))
        thick = rng.uniform(0.003, 0.01) * w
        y0, y1 = sorted(rng.uniform(0.3, 0.9, 2) * h)
        y1 = max(y1, y0 + 0.05 * h)
        xs = np.linspace(-0.4 * w, 0.4 * w, count)
        if k % 2:                                          # poles, floor to ceiling
            parts += [(box([x, 0, -thick], [x + thick, h, thick]), things, (0, 0, 0)) for x in xs]
            what = f"a row of {count} thin poles"
        else:
            parts += [(box([x, y0, -0.4 * d], [x + thick, y1, 0.4 * d]), things, (0, 0, 0))
                      for x in xs]
            what = f"a grating of {count} thin slats"
    elif feature == "many lights":
        what = f"{n_lights} small ceiling lights"
    elif feature == "indirect":
        door = rng.uniform(0.15, 0.4) * d
        t = 0.02 * w
        parts += [(box([0, 0, -d / 2], [t, h, d / 2 - door]), walls, (0, 0, 0)),     # a door
                  (box([0, 0.8 * h, d / 2 - door], [t, h, d / 2]), walls, (0, 0, 0))]   # lintel
        what = "the camera's half lit only through a door"
    elif feature == "fine mesh":
        subdivisions = int(rng.integers(3, 5))
        radius = rng.uniform(0.05, 0.15) * min(w, d)
        centre = [rng.uniform(-0.3, 0.3) * w, radius * 1.2, d / 2 - 1.5 * radius]
        parts.append((icosphere_blob(rng, centre, radius, subdivisions), things, (0, 0, 0)))
        what = f"a mesh of {20 * 4 ** subdivisions} triangles beside large walls"
    scale = float(np.exp(rng.uniform(np.log(0.01), np.log(100.0))))
    eye = [-0.4 * w if feature == "indirect" else rng.uniform(-0.3, 0.3) * w, 0.5 * h, -0.45 * d]
    target = [-0.2 * w if feature == "indirect" else rng.uniform(-0.2, 0.2) * w,
              rng.uniform(0.1, 0.4) * h, 0.3 * d]
    camera = (tuple(scale * np.asarray(eye)), tuple(scale * np.asarray(target)))
    parts = [(tris * scale, *rest) for tris, *rest in parts]
    return f"family_{k:02d}", f"{what} (scale {scale:.3g})", parts, camera, scale


def main(folder: Path = HERE) -> None:
    """Writes the family's TOML files into folder and their meshes into folder/meshes."""
    for k in range(COUNT):
        name, what, parts, camera, _ = family_scene(k)
        toml(name, what, [{"file": write_obj(name, parts, folder / "meshes")}], camera,
             vpls=100000, resolution=(128, 128), folder=folder, kind="Family scene",
             generator="scenes/family/make_family.py")


if __name__ == "__main__":
    main()
