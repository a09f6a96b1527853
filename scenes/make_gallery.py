"""Generate the "gallery" test scene: a small room of surfaces beyond Lambertian.

What it makes
-------------
A closed room 6 x 3.5 x 6 units (x, z in [-3, 3], y in [0, 3.5] with +y up)
under one small area light, built to exercise what the loader reads from
OBJ + MTL besides ``Kd`` / ``Ke``:

* diffuse textures (``map_Kd``, 256 x 256 PNGs written here, ``vt``
  coordinates with v = 0 at the image's bottom row): a tiled floor (the
  texture repeats 3 x 3 times, 12 x 12 tiles of 0.5 units), a back wall
  (z = -3) painted in vertical stripes above a dark dado, and a wooden crate;
* smooth shading (``vn``, the exact surface normals): a blue and a yellow
  diffuse icosphere (5120 triangles each; the yellow one on the crate) and a
  pink torus lying on the floor (64 x 32 sections, 4096 triangles);
* a mirror (``illum 5``, ``Ks 0.9``, ``Kd 0``): a 1.8 x 2 panel on a dark
  wooden backing on the back wall, reflecting the front half of the room;
* glass (``illum 7``, ``Ni 1.5``, ``Kd 0``, with ``vn``): a smooth sphere of
  radius 0.5 standing on the floor in front of the mirror;
* Cornell-box colours for colour bleeding: a red left wall (x = -3), a green
  right wall (x = +3), white ceiling and front wall;
* one 0.8 x 0.8 emitting quad 0.02 below the ceiling at the room's centre,
  wound so that its normal (v1-v0)x(v2-v0) points down (-y).

About 20k triangles. Written as one OBJ with its MTL (one ``o`` object and
``usemtl`` per part) and the PNG textures into ``gallery/`` next to this
script, and the scene description into ``gallery.toml`` (also next to this
script). Flat parts carry no ``vn`` (flat shading); only the textured ones
carry ``vt``.

Regenerate
----------
    python scenes/make_gallery.py

from the repository root or anywhere else: output paths are relative to this
file. Uses only numpy, trimesh and OpenImageIO; the output is deterministic
(fixed numpy seed for the textures' noise), so rerunning it reproduces the
committed files.
"""

from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import trimesh

SEED = 20240614
HERE = Path(__file__).resolve().parent
OUT_DIR = HERE / "gallery"
OBJ_PATH = OUT_DIR / "gallery.obj"
MTL_PATH = OUT_DIR / "gallery.mtl"
TOML_PATH = HERE / "gallery.toml"

HALF = 3.0                    # room spans [-HALF, HALF] in x and z
HEIGHT = 3.5                  # floor at y = 0, ceiling at y = HEIGHT
LIGHT_SIZE = 0.8              # emitting square's edge
LIGHT_GAP = 0.02              # the light hangs this far below the ceiling
LIGHT_CENTRE = (0.0, 0.0)     # (x, z)
FLOOR_REPEAT = 3.0            # floor texture repeats this often along x and z
WALL_REPEAT = 2.0             # back wall texture repeats this often along x
TEX = 256                     # texture side in texels
FLOOR_GAP = 1e-3              # objects rest this far above their support

# mirror on the back wall: panel [x0, x1] x [y0, y1] on a backing BACKING_MARGIN larger
MIRROR = (-1.6, 0.2, 0.55, 2.55)
BACKING_MARGIN = 0.08
BACKING_DEPTH = 0.05
MIRROR_GAP = 0.002            # the panel sits this far in front of its backing

GLASS_CENTRE, GLASS_R = (-0.35, -0.9), 0.5           # (x, z) on the floor
BLUE_CENTRE, BLUE_R = (-1.9, -0.3), 0.45
CRATE_CENTRE, CRATE_SIZE = (1.3, -1.75), 0.8
YELLOW_R = 0.35                                      # on the crate
TORUS_CENTRE, TORUS_R, TORUS_r = (0.9, 0.2), 0.42, 0.14

MATERIALS = {   # name: MTL lines
    "floor_tiles": ["Kd 1 1 1", "map_Kd floor_tiles.png"],
    "wall_painted": ["Kd 1 1 1", "map_Kd wall_stripes.png"],
    "crate_wood": ["Kd 1 1 1", "map_Kd crate_wood.png"],
    "white": ["Kd 0.725 0.71 0.68"],
    "red": ["Kd 0.63 0.065 0.05"],
    "green": ["Kd 0.14 0.45 0.091"],
    "backing": ["Kd 0.22 0.15 0.09"],
    "sphere_blue": ["Kd 0.12 0.25 0.70"],
    "sphere_yellow": ["Kd 0.75 0.62 0.15"],
    "torus_pink": ["Kd 0.72 0.30 0.45"],
    "mirror": ["illum 5", "Kd 0 0 0", "Ks 0.9 0.9 0.9"],
    "glass": ["illum 7", "Kd 0 0 0", "Ks 1 1 1", "Ni 1.5", "Tf 1 1 1"],
    "light": ["Kd 0.78 0.78 0.78", "Ke 34 31 27"],
}

CAMERA = {
    "position": [1.2, 1.7, 2.75],
    "look_at": [-0.6, 0.95, -1.6],
    "up": [0.0, 1.0, 0.0],
    "fov": 60.0,
}


# --------------------------------------------------------------------------- textures

def floor_texture(rng):
    """4 x 4 checker of cream and terracotta tiles with grout lines, a brightness jitter per
    tile and fine noise (tileable: the tile grid meets the texture's edges)."""
    n, tile, grout = 4, TEX // 4, 2
    iy, ix = np.mgrid[0:TEX, 0:TEX]
    ty, tx = iy // tile, ix // tile
    cream, terracotta = np.array([0.86, 0.80, 0.68]), np.array([0.62, 0.30, 0.18])
    img = np.where(((tx + ty) % 2 == 0)[..., None], cream, terracotta)
    img = img * rng.uniform(0.9, 1.08, (n, n))[ty, tx][..., None]
    img = img * rng.uniform(0.94, 1.06, (TEX, TEX))[..., None]
    py, px = iy % tile, ix % tile
    edge = (py < grout) | (py >= tile - grout) | (px < grout) | (px >= tile - grout)
    img[edge] = [0.30, 0.29, 0.27]
    return img


def wall_texture(rng):
    """Vertical painted stripes (widths summing to the texture side, so it tiles along u)
    over a dark dado below v = 0.22 with a light rail at v 0.22..0.25; brush streaks."""
    palette = np.array([[0.80, 0.74, 0.58], [0.30, 0.45, 0.62], [0.85, 0.82, 0.76],
                        [0.66, 0.38, 0.30], [0.85, 0.82, 0.76], [0.42, 0.55, 0.40]])
    widths = [56, 24, 40, 32, 72, 32]
    cols = np.repeat(np.arange(len(widths)), widths)
    img = np.repeat(palette[cols][None], TEX, axis=0)
    img = img * rng.uniform(0.95, 1.04, TEX)[None, :, None]          # streaks along v
    img = img * rng.uniform(0.97, 1.03, (TEX, TEX))[..., None]
    v = 1.0 - (np.arange(TEX) + 0.5) / TEX                           # row 0 is the top (v = 1)
    dado = v < 0.22
    img[dado] = np.array([0.28, 0.22, 0.20]) * rng.uniform(0.95, 1.05, (dado.sum(), TEX, 1))
    img[(v >= 0.22) & (v < 0.25)] = [0.90, 0.88, 0.82]
    return img


def wood_texture(rng):
    """Four vertical planks of wavy grain with dark seams between them."""
    iy, ix = np.mgrid[0:TEX, 0:TEX] / TEX
    plank = (ix * 4).astype(int)
    phase = rng.uniform(0, 2 * np.pi, 4)[plank]
    freq = rng.uniform(14, 22, 4)[plank]
    grain = 0.5 + 0.5 * np.sin(2 * np.pi * freq * ix + 1.5 * np.sin(2 * np.pi * 2 * iy + phase)
                               + phase)
    grain = grain ** 3 + 0.08 * rng.standard_normal((TEX, TEX))
    light, dark = np.array([0.74, 0.54, 0.32]), np.array([0.46, 0.29, 0.15])
    img = light + np.clip(grain, 0, 1)[..., None] * (dark - light)
    img = img * rng.uniform(0.88, 1.08, 4)[plank][..., None]
    seam = (ix * TEX) % (TEX // 4)
    img[(seam < 2) | (seam >= TEX // 4 - 1)] = [0.20, 0.13, 0.07]
    return img


def write_png(path, img):
    arr = np.ascontiguousarray(np.clip(np.round(img * 255), 0, 255).astype(np.uint8))
    out = oiio.ImageOutput.create(str(path))
    if out is None or not out.open(str(path), oiio.ImageSpec(arr.shape[1], arr.shape[0], 3,
                                                             oiio.UINT8)):
        raise RuntimeError(f"cannot write {path}: {oiio.geterror()}")
    out.write_image(arr)
    out.close()


# --------------------------------------------------------------------------- geometry

class Part:
    """One OBJ object: vertices (n, 3), faces (m, 3), optional uv (n, 2) and normals (n, 3)."""

    def __init__(self, name, mat, v, f, uv=None, vn=None):
        self.name, self.mat = name, mat
        self.v, self.f = np.asarray(v, float), np.asarray(f, int)
        self.uv = None if uv is None else np.asarray(uv, float)
        self.vn = None if vn is None else np.asarray(vn, float)


def quad(p0, p1, p2, p3, uv=None):
    """Vertices and faces (p0 p1 p2), (p0 p2 p3) of a quad; its normal follows the winding.
    uv: the texture coordinates of the four corners."""
    return np.array([p0, p1, p2, p3], float), np.array([[0, 1, 2], [0, 2, 3]]), \
        None if uv is None else np.array(uv, float)


def merge(quads):
    vs, fs, uvs, base = [], [], [], 0
    for v, f, uv in quads:
        vs.append(v), fs.append(f + base), uvs.append(uv)
        base += len(v)
    uv = None if any(u is None for u in uvs) else np.concatenate(uvs)
    return np.concatenate(vs), np.concatenate(fs), uv


def box_quads(lo, hi, uv=False):
    """The six outward-wound faces of an axis-aligned box, each with uv (0,0)..(1,1)."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    c = [(0, 0), (1, 0), (1, 1), (0, 1)] if uv else None
    return [
        quad((x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1), c),   # +z
        quad((x1, y0, z0), (x0, y0, z0), (x0, y1, z0), (x1, y1, z0), c),   # -z
        quad((x1, y0, z1), (x1, y0, z0), (x1, y1, z0), (x1, y1, z1), c),   # +x
        quad((x0, y0, z0), (x0, y0, z1), (x0, y1, z1), (x0, y1, z0), c),   # -x
        quad((x0, y1, z1), (x1, y1, z1), (x1, y1, z0), (x0, y1, z0), c),   # +y
        quad((x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1), c),   # -y
    ]


def sphere(name, mat, centre, r):
    """An icosphere (5120 triangles, outward-wound) with its exact normals."""
    m = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    unit = np.asarray(m.vertices)
    unit = unit / np.linalg.norm(unit, axis=1, keepdims=True)
    return Part(name, mat, unit * r + centre, m.faces, vn=unit)


def torus(name, mat, centre, major, minor):
    """A torus lying flat (its axis +y), outward-wound, with its exact normals."""
    m = trimesh.creation.torus(major, minor, major_sections=64, minor_sections=32)
    v = np.asarray(m.vertices)                     # trimesh's torus: axis z
    ring = np.column_stack([v[:, :2], np.zeros(len(v))])
    ring = ring / np.linalg.norm(ring, axis=1, keepdims=True) * major
    n = (v - ring) / np.linalg.norm(v - ring, axis=1, keepdims=True)
    rot = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float)   # z -> y (det +1)
    f = np.asarray(m.faces)
    part = Part(name, mat, v @ rot.T + centre, f, vn=n @ rot.T)
    tri = part.v[f]
    wind = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    if (np.einsum("ij,ij->i", wind, part.vn[f].mean(1)) < 0).mean() > 0.5:   # keep outward
        part.f = f[:, ::-1]
    return part


def build():
    h, y = HALF, HEIGHT
    parts = []
    fr, wr = FLOOR_REPEAT, WALL_REPEAT
    # room, wound inward (surfaces are two-sided anyway)
    parts.append(Part("floor", "floor_tiles", *merge([quad(
        (-h, 0, -h), (-h, 0, h), (h, 0, h), (h, 0, -h), [(0, fr), (0, 0), (fr, 0), (fr, fr)])])))
    parts.append(Part("back_wall", "wall_painted", *merge([quad(
        (-h, 0, -h), (h, 0, -h), (h, y, -h), (-h, y, -h), [(0, 0), (wr, 0), (wr, 1), (0, 1)])])))
    parts.append(Part("ceiling", "white", *merge([
        quad((-h, y, -h), (h, y, -h), (h, y, h), (-h, y, h))])[:2]))
    parts.append(Part("front_wall", "white", *merge([
        quad((-h, 0, h), (-h, y, h), (h, y, h), (h, 0, h))])[:2]))
    parts.append(Part("left_wall", "red", *merge([
        quad((-h, 0, -h), (-h, y, -h), (-h, y, h), (-h, 0, h))])[:2]))
    parts.append(Part("right_wall", "green", *merge([
        quad((h, 0, -h), (h, 0, h), (h, y, h), (h, y, -h))])[:2]))

    # mirror on its backing on the back wall, facing +z
    x0, x1, y0, y1 = MIRROR
    m = BACKING_MARGIN
    zb = -h + BACKING_DEPTH
    parts.append(Part("mirror_backing", "backing",
                      *merge(box_quads((x0 - m, y0 - m, -h), (x1 + m, y1 + m, zb)))[:2]))
    zm = zb + MIRROR_GAP
    parts.append(Part("mirror", "mirror",
                      *merge([quad((x0, y0, zm), (x1, y0, zm), (x1, y1, zm), (x0, y1, zm))])[:2]))

    # crate, with the yellow sphere on top
    cx, cz = CRATE_CENTRE
    s = CRATE_SIZE / 2
    parts.append(Part("crate", "crate_wood",
                      *merge(box_quads((cx - s, 0, cz - s), (cx + s, CRATE_SIZE, cz + s), uv=True))))
    parts.append(sphere("sphere_yellow", "sphere_yellow",
                        (cx, CRATE_SIZE + YELLOW_R + FLOOR_GAP, cz), YELLOW_R))
    parts.append(sphere("sphere_blue", "sphere_blue",
                        (BLUE_CENTRE[0], BLUE_R + FLOOR_GAP, BLUE_CENTRE[1]), BLUE_R))
    parts.append(sphere("sphere_glass", "glass",
                        (GLASS_CENTRE[0], GLASS_R + FLOOR_GAP, GLASS_CENTRE[1]), GLASS_R))
    parts.append(torus("torus", "torus_pink",
                       (TORUS_CENTRE[0], TORUS_r + FLOOR_GAP, TORUS_CENTRE[1]), TORUS_R, TORUS_r))

    # the light, wound to face down
    lx, lz = LIGHT_CENTRE
    l, ly = LIGHT_SIZE / 2, HEIGHT - LIGHT_GAP
    parts.append(Part("light", "light", *merge([quad(
        (lx - l, ly, lz - l), (lx + l, ly, lz - l), (lx + l, ly, lz + l), (lx - l, ly, lz + l))])[:2]))
    return parts


def check(parts):
    light = next(p for p in parts if p.name == "light")
    tri = light.v[light.f]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert (normal[:, 1] < 0).all() and np.allclose(normal[:, [0, 2]], 0), "light must face down"
    for p in parts:
        if p.vn is not None:   # smooth parts: winding agrees with the normals
            tri = p.v[p.f]
            wind = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            assert (np.einsum("ij,ij->i", wind, p.vn[p.f].mean(1)) > 0).all(), p.name
        assert np.abs(p.v[:, [0, 2]]).max() <= HALF + 1e-9 and p.v[:, 1].min() >= 0, p.name


# --------------------------------------------------------------------------- output

def write(parts):
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    with open(MTL_PATH, "w") as f:
        f.write("# Materials of gallery.obj; generated by ../make_gallery.py.\n"
                "# Kd = Lambertian albedo (times map_Kd's rgb), Ke = emitted radiance (one-sided),\n"
                "# illum 5 + Ks = mirror, illum 7 + Ni = smooth glass.\n")
        for name, lines in MATERIALS.items():
            f.write(f"\nnewmtl {name}\n" + "\n".join(lines) + "\n")
    lines = ["# Gallery: generated by ../make_gallery.py (do not edit by hand;",
             "# rerun `python scenes/make_gallery.py` instead). +y up, floor at y = 0.",
             "# The light quad is wound so that (v1-v0)x(v2-v0) points down (-y).",
             "mtllib gallery.mtl"]
    nv = nt = nn = 1
    n_tri = 0
    for p in parts:
        lines += ["", f"o {p.name}", f"usemtl {p.mat}"]
        lines += [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in p.v]
        if p.uv is not None:
            lines += [f"vt {a:.6f} {b:.6f}" for a, b in p.uv]
        if p.vn is not None:
            lines += [f"vn {a:.6f} {b:.6f} {c:.6f}" for a, b, c in p.vn]
        for face in p.f:
            corners = []
            for i in face:
                if p.uv is not None and p.vn is not None:
                    corners.append(f"{nv + i}/{nt + i}/{nn + i}")
                elif p.uv is not None:
                    corners.append(f"{nv + i}/{nt + i}")
                elif p.vn is not None:
                    corners.append(f"{nv + i}//{nn + i}")
                else:
                    corners.append(f"{nv + i}")
            lines.append("f " + " ".join(corners))
        nv += len(p.v)
        nt += 0 if p.uv is None else len(p.uv)
        nn += 0 if p.vn is None else len(p.vn)
        n_tri += len(p.f)
    OBJ_PATH.write_text("\n".join(lines) + "\n")
    return n_tri


def fmt(v):
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def write_toml(n_tri):
    c = CAMERA
    lines = [
        "# Gallery: generated by make_gallery.py (do not edit by hand;",
        "# rerun `python scenes/make_gallery.py` instead).",
        f"# Closed 6 x 3.5 x 6 room, one small ceiling light, {n_tri} triangles: textured floor,",
        "# wall and crate (map_Kd), smooth diffuse spheres and torus (vn), a wall mirror and a",
        "# glass sphere; red and green side walls.",
        "",
        "[camera]",
        f"position = {fmt(c['position'])}",
        f"look_at = {fmt(c['look_at'])}",
        f"up = {fmt(c['up'])}",
        f"fov = {float(c['fov'])!r}",
        "",
        "[image]",
        "resolution = [256, 256]",
        "",
        "[render]",
        "vpls = 50000",
        "max_bounces = 2",
        "clamp = 0.01",
        "seed = 0",
        "",
        "[[mesh]]",
        'file = "gallery/gallery.obj"',
    ]
    TOML_PATH.write_text("\n".join(lines) + "\n")


def main():
    rng = np.random.default_rng(SEED)
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    write_png(OUT_DIR / "floor_tiles.png", floor_texture(rng))
    write_png(OUT_DIR / "wall_stripes.png", wall_texture(rng))
    write_png(OUT_DIR / "crate_wood.png", wood_texture(rng))
    parts = build()
    check(parts)
    n_tri = write(parts)
    write_toml(n_tri)
    for p in parts:
        print(f"{p.name:16s} {p.mat:14s} {len(p.f):6d} triangles")
    print(f"{'total':31s} {n_tri:6d} triangles -> {OUT_DIR.relative_to(HERE.parent)}, "
          f"{TOML_PATH.relative_to(HERE.parent)}")


if __name__ == "__main__":
    main()
