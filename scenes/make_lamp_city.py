"""Generate the "lamp city" test scene: hundreds of small area lights in a large space.

What it makes
-------------
A night-time city block grid on a 200 x 200 ground plane (x, z in [-100, 100],
y = 0, normal +y, +y up), built so that light clustering matters most: many
small emitters spread far apart, each lighting only its own neighbourhood.

* 13 x 13 streets, 6 units wide, on the lines x, z = -96, -80, ..., 96
  (pitch 16), leaving 12 x 12 blocks of 10 x 10 units between them;
* about 150 box buildings (no bottom face) on the blocks, 2..25 units tall,
  tallest downtown near the origin; a few blocks hold two buildings, a few
  are left empty as plazas; four grey/tan albedo materials (0.3..0.7);
* a street lamp on one corner of every street intersection (169) and more
  in the middle of about half of the street segments: each lamp is an
  emitting 0.8 x 0.8 quad (two triangles) at a height of 4..6, wound so that
  its normal (v1-v0)x(v2-v0) points down (-y), with a dark housing slab just
  above it and a thin post beside it (neither touching the emitter); six
  lamp materials (warm, cool, sodium orange, dim warm, and two brighter
  ones) with emitted radiance Ke of 20..80.

Everything stays inside the streets' 6 unit width, so no building touches or
contains a lamp (checked at generation time). About 10k triangles. Written as
one OBJ with an MTL (``Kd`` = albedo, ``Ke`` = emitted radiance), one ``o``
object and ``usemtl`` per material, into ``lamp_city/`` next to this script,
and the scene description into ``lamp_city.toml`` (also next to this script).

Regenerate
----------
    python scenes/make_lamp_city.py

from the repository root or anywhere else: output paths are relative to this
file. Uses only numpy and trimesh; the output is deterministic (fixed numpy
seed), so rerunning it reproduces the committed files.
"""

from pathlib import Path

import numpy as np
import trimesh

SEED = 20240612
HERE = Path(__file__).resolve().parent
OUT_DIR = HERE / "lamp_city"
OBJ_PATH = OUT_DIR / "lamp_city.obj"
MTL_PATH = OUT_DIR / "lamp_city.mtl"
TOML_PATH = HERE / "lamp_city.toml"

GROUND_HALF = 100.0           # ground spans [-GROUND_HALF, GROUND_HALF] in x and z
PITCH = 16.0                  # distance between street centre lines
N_LINES = 13                  # street centre lines per axis: -96, -80, ..., 96
STREET_HALF = 3.0             # half street width
SIDEWALK = 0.5                # minimum gap between a street edge and a building
H_MIN, H_MAX = 2.0, 25.0      # building heights

LAMP_SIZE = 0.8               # emitting quad edge
LAMP_OFFSET = 2.0             # lamp centre, from the street centre line (per axis)
LAMP_H_MIN, LAMP_H_MAX = 4.0, 6.0
HOUSING_GAP = 0.02            # housing slab bottom sits this far above the emitter
HOUSING_THICK = 0.08
HOUSING_MARGIN = 0.05         # housing overhangs the emitter by this much
POST_HALF = 0.06              # post cross-section half width
POST_DIST = 0.62              # post centre from lamp centre, along the street
MIDBLOCK_FRACTION = 0.5       # share of street segments with a mid-block lamp

LINES = -PITCH * (N_LINES - 1) / 2 + PITCH * np.arange(N_LINES)

ALBEDO = {
    "ground_asphalt": [0.34, 0.34, 0.35],
    "building_grey_light": [0.62, 0.62, 0.60],
    "building_grey_dark": [0.36, 0.36, 0.38],
    "building_tan": [0.66, 0.58, 0.44],
    "building_tan_dark": [0.50, 0.41, 0.32],
    "lamp_fixture": [0.30, 0.30, 0.30],
}
BUILDING_MATS = [k for k in ALBEDO if k.startswith("building_")]

# emitted radiance of each lamp material, and how often it is drawn
LAMPS = {
    "lamp_sodium": ([60.0, 32.0, 6.0], 0.34),
    "lamp_warm": ([45.0, 34.0, 20.0], 0.24),
    "lamp_cool": ([30.0, 36.0, 46.0], 0.18),
    "lamp_dim_warm": ([22.0, 18.0, 12.0], 0.12),
    "lamp_bright_white": ([78.0, 78.0, 72.0], 0.07),
    "lamp_bright_amber": ([80.0, 52.0, 18.0], 0.05),
}
LAMP_KD = [0.8, 0.8, 0.8]


def box(lo, hi, bottom=False):
    """(vertices, faces) of an axis-aligned box, outward-wound; without its bottom face unless
    bottom (buildings and posts stand on the ground)."""
    m = trimesh.creation.box(bounds=np.array([lo, hi], dtype=np.float64))
    faces = np.asarray(m.faces)
    if not bottom:
        v = np.asarray(m.vertices)
        normals = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
        faces = faces[normals[:, 1] > -0.5 * np.linalg.norm(normals, axis=1)]
    return np.asarray(m.vertices, dtype=np.float64), faces


def down_quad(cx, y, cz, size):
    """(vertices, faces) of a horizontal square whose triangles face -y."""
    h = size / 2
    v = np.array([[cx - h, y, cz - h], [cx + h, y, cz - h], [cx + h, y, cz + h], [cx - h, y, cz + h]])
    # (v1-v0) = (+x), (v2-v0) = (+x, +z): cross = (0, -dx dz, 0), i.e. down
    return v, np.array([[0, 1, 2], [0, 2, 3]])


class Groups:
    """Triangles collected per material, in insertion order."""

    def __init__(self):
        self.parts: dict[str, list] = {}

    def add(self, mat, vf):
        self.parts.setdefault(mat, []).append(vf)

    def merged(self, mat):
        verts, faces, base = [], [], 0
        for v, f in self.parts[mat]:
            verts.append(v)
            faces.append(f + base)
            base += len(v)
        return np.concatenate(verts), np.concatenate(faces)


def make_buildings(rng, groups):
    """Boxes on the 12 x 12 blocks; returns their (lo, hi) bounds for the overlap check."""
    bounds = []
    n_blocks = N_LINES - 1
    for i in range(n_blocks):
        for j in range(n_blocks):
            x0, x1 = LINES[i] + STREET_HALF + SIDEWALK, LINES[i + 1] - STREET_HALF - SIDEWALK
            z0, z1 = LINES[j] + STREET_HALF + SIDEWALK, LINES[j + 1] - STREET_HALF - SIDEWALK
            cx, cz = (x0 + x1) / 2, (z0 + z1) / 2
            kind = rng.random()
            if kind < 0.03:                          # plaza: an empty block
                continue
            r = np.hypot(cx, cz)
            mean_h = H_MIN + (H_MAX - H_MIN) * 0.85 * np.exp(-(r / 55.0) ** 2) + 2.0
            if kind < 0.10:                          # two buildings side by side
                axis = rng.integers(2)
                cut = rng.uniform(0.4, 0.6)
                if axis == 0:
                    xm = x0 + cut * (x1 - x0)
                    rects = [(x0, xm - 0.5, z0, z1), (xm + 0.5, x1, z0, z1)]
                else:
                    zm = z0 + cut * (z1 - z0)
                    rects = [(x0, x1, z0, zm - 0.5), (x0, x1, zm + 0.5, z1)]
            else:
                rects = [(x0, x1, z0, z1)]
            for (a0, a1, b0, b1) in rects:
                # random setbacks, at most 1 unit per side
                a0 += rng.uniform(0, 1.0); a1 -= rng.uniform(0, 1.0)
                b0 += rng.uniform(0, 1.0); b1 -= rng.uniform(0, 1.0)
                h = float(np.clip(mean_h * rng.uniform(0.55, 1.35), H_MIN, H_MAX))
                lo, hi = (a0, 0.0, b0), (a1, h, b1)
                groups.add(BUILDING_MATS[rng.integers(len(BUILDING_MATS))], box(lo, hi))
                bounds.append((np.array(lo), np.array(hi)))
    return bounds


def add_lamp(rng, groups, cx, cz, along, lamps):
    """One lamp centred at (cx, cz); its post stands `along` (unit x or z vector) from it."""
    names = list(LAMPS)
    probs = np.array([LAMPS[n][1] for n in names])
    mat = names[rng.choice(len(names), p=probs / probs.sum())]
    y = float(rng.uniform(LAMP_H_MIN, LAMP_H_MAX))
    groups.add(mat, down_quad(cx, y, cz, LAMP_SIZE))
    half = LAMP_SIZE / 2
    px, pz = cx + POST_DIST * along[0], cz + POST_DIST * along[1]
    # housing: a thin slab just above the emitter, reaching over to the post
    hx0 = min(cx - half - HOUSING_MARGIN, px - POST_HALF)
    hx1 = max(cx + half + HOUSING_MARGIN, px + POST_HALF)
    hz0 = min(cz - half - HOUSING_MARGIN, pz - POST_HALF)
    hz1 = max(cz + half + HOUSING_MARGIN, pz + POST_HALF)
    yb = y + HOUSING_GAP
    groups.add("lamp_fixture", box((hx0, yb, hz0), (hx1, yb + HOUSING_THICK, hz1), bottom=True))
    groups.add("lamp_fixture", box((px - POST_HALF, 0.0, pz - POST_HALF),
                                   (px + POST_HALF, yb, pz + POST_HALF)))
    lamps.append((np.array([cx - half, y, cz - half]), np.array([cx + half, y, cz + half]),
                  np.array([hx0, 0.0, hz0]), np.array([hx1, yb + HOUSING_THICK, hz1])))


def make_lamps(rng, groups):
    """Lamps at the intersections and mid-block; returns (emitter lo, hi, fixture lo, hi)."""
    lamps = []
    for xi in LINES:
        for zj in LINES:
            sx, sz = rng.choice([-1.0, 1.0], size=2)
            along = (sx, 0.0) if rng.random() < 0.5 else (0.0, sz)
            add_lamp(rng, groups, xi + sx * LAMP_OFFSET, zj + sz * LAMP_OFFSET, along, lamps)
    mids = np.arange(N_LINES - 1)
    for axis in range(2):                     # streets along z (x = const), then along x
        for line in LINES:
            for k in mids:
                if rng.random() >= MIDBLOCK_FRACTION:
                    continue
                side = rng.choice([-1.0, 1.0])
                m = (LINES[k] + LINES[k + 1]) / 2 + rng.uniform(-2.0, 2.0)
                if axis == 0:
                    add_lamp(rng, groups, line + side * LAMP_OFFSET, m, (0.0, 1.0), lamps)
                else:
                    add_lamp(rng, groups, m, line + side * LAMP_OFFSET, (1.0, 0.0), lamps)
    return lamps


def check(buildings, lamps):
    """No building box may touch a lamp's emitter or fixture (with a small margin)."""
    eps = 0.05
    for elo, ehi, flo, fhi in lamps:
        for lo, hi in ((elo, ehi), (flo, fhi)):
            for blo, bhi in buildings:
                if np.all(lo - eps < bhi) and np.all(hi + eps > blo):
                    raise AssertionError(f"lamp at {elo} intersects building {blo}..{bhi}")


def write(groups):
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    with open(MTL_PATH, "w") as f:
        f.write("# Materials of lamp_city.obj; generated by ../make_lamp_city.py.\n"
                "# Kd = Lambertian albedo, Ke = emitted radiance (one-sided, along the winding normal).\n")
        for name, kd in ALBEDO.items():
            f.write(f"\nnewmtl {name}\nKd {kd[0]:.3f} {kd[1]:.3f} {kd[2]:.3f}\nKe 0 0 0\n")
        for name, (ke, _) in LAMPS.items():
            f.write(f"\nnewmtl {name}\nKd {LAMP_KD[0]:.3f} {LAMP_KD[1]:.3f} {LAMP_KD[2]:.3f}\n"
                    f"Ke {ke[0]:g} {ke[1]:g} {ke[2]:g}\n")
    lines = ["# Lamp city: generated by ../make_lamp_city.py (do not edit by hand;",
             "# rerun `python scenes/make_lamp_city.py` instead). +y up, ground at y = 0.",
             "# Lamp quads are wound so that (v1-v0)x(v2-v0) points down (-y).",
             "mtllib lamp_city.mtl"]
    base = 1
    n_tri = 0
    for mat in list(ALBEDO) + list(LAMPS):
        if mat not in groups.parts:
            continue
        v, fc = groups.merged(mat)
        lines += ["", f"o {mat}", f"usemtl {mat}"]
        lines += [f"v {p[0]:.4f} {p[1]:.4f} {p[2]:.4f}" for p in v]
        lines += [f"f {a} {b} {c}" for a, b, c in fc + base]
        base += len(v)
        n_tri += len(fc)
    OBJ_PATH.write_text("\n".join(lines) + "\n")
    return n_tri


TOML = """\
# Lamp city: generated by make_lamp_city.py (do not edit by hand;
# rerun `python scenes/make_lamp_city.py` instead).
# 200 x 200 night city: ~150 box buildings, {n_lamps} small down-facing street lamps
# ({n_emit} emitter triangles) in six colours; a many-light scene for light clustering.

[camera]
position = [-85.0, 55.0, -85.0]
look_at = [-25.0, 0.0, -25.0]
up = [0.0, 1.0, 0.0]
fov = 50.0

[image]
resolution = [256, 256]

[render]
vpls = 50000
max_bounces = 2
clamp = 0.01
seed = 0

[[mesh]]
file = "lamp_city/lamp_city.obj"
"""


def main():
    rng = np.random.default_rng(SEED)
    groups = Groups()
    g = GROUND_HALF
    groups.add("ground_asphalt", (np.array([[-g, 0, -g], [-g, 0, g], [g, 0, g], [g, 0, -g]], float),
                                  np.array([[0, 1, 2], [0, 2, 3]])))   # normal +y
    buildings = make_buildings(rng, groups)
    lamps = make_lamps(rng, groups)
    check(buildings, lamps)
    n_tri = write(groups)
    n_emit = 2 * len(lamps)
    TOML_PATH.write_text(TOML.format(n_lamps=len(lamps), n_emit=n_emit))
    print(f"{len(buildings)} buildings, {len(lamps)} lamps ({n_emit} emitter triangles), "
          f"{n_tri} triangles -> {OBJ_PATH.relative_to(HERE.parent)}, "
          f"{TOML_PATH.relative_to(HERE.parent)}")


if __name__ == "__main__":
    main()
