"""Generate the "sphere hall" test scene: a larger procedural many-light scene.

What it makes
-------------
A closed hall 20 x 6 x 20 units (x in [-10, 10], y in [0, 6] with +y up,
z in [-10, 10]) containing

* a 10 x 10 grid of icospheres (trimesh.creation.icosphere(subdivisions=3),
  1280 triangles each) with random radii 0.35..0.6 and a small random jitter,
  in four colour groups; most rest on the floor, some sit on box pedestals.
  The spheres are smooth shaded: their PLY files carry per-vertex normals
  (``nx ny nz``, float), the exact unit sphere normal
  (vertex - centre) / |vertex - centre| at each icosphere vertex,
* box pedestals under some of the spheres,
* eight square columns (floor to ceiling) along the two side walls,
* six rectangular area lights, 2 x 1 units, 0.02 below the ceiling, wound so
  that their normals point down (-y); two neutral, two warm, two cool.

Everything but the spheres (floor, walls, columns, pedestals, lights) is flat:
its PLY files carry no normals. About 130k triangles in total. The geometry is
written as binary PLY files, one per material group, into ``sphere_hall/``
next to this script, and the scene description into ``sphere_hall.toml``
(also next to this script), which gives each group its albedo (and the lights
their emission).

Regenerate
----------
    python scenes/make_sphere_hall.py

from the repository root or anywhere else: output paths are relative to this
file. Uses only numpy and trimesh; the output is deterministic (fixed numpy
seed), so rerunning it reproduces the committed files.
"""

from pathlib import Path

import numpy as np
import trimesh

SEED = 20240611
HERE = Path(__file__).resolve().parent
OUT_DIR = HERE / "sphere_hall"
TOML_PATH = HERE / "sphere_hall.toml"

HALF = 10.0  # hall spans [-HALF, HALF] in x and z
HEIGHT = 6.0  # floor at y = 0, ceiling at y = HEIGHT
LIGHT_GAP = 0.02  # lights hang this far below the ceiling

GRID_N = 10
GRID_SPACING = 1.6
R_MIN, R_MAX = 0.35, 0.6
JITTER = 0.15  # max |offset| of a sphere centre from its grid point (x and z)
FLOOR_GAP = 1e-3  # lowest sphere vertex sits this far above its support

SPHERE_GROUPS = {
    "spheres_red": [0.70, 0.12, 0.10],
    "spheres_blue": [0.12, 0.25, 0.70],
    "spheres_yellow": [0.75, 0.62, 0.15],
    "spheres_white": [0.80, 0.80, 0.80],
}

# (centre x, centre z, emission); every light is 2 (x) by 1 (z) units
LIGHTS = {
    "lights_neutral": ([(-5.0, 0.0), (5.0, 0.0)], [8.0, 8.0, 8.0]),
    "lights_warm": ([(-5.0, -6.0), (5.0, 6.0)], [9.0, 7.5, 5.5]),
    "lights_cool": ([(5.0, -6.0), (-5.0, 6.0)], [6.0, 7.5, 9.5]),
}
LIGHT_SIZE = (2.0, 1.0)

CAMERA = {
    "position": [-8.5, 3.2, -9.0],
    "look_at": [1.0, 0.6, 1.5],
    "up": [0.0, 1.0, 0.0],
    "fov": 55.0,
}


def quad(p0, p1, p2, p3):
    """Two triangles (p0 p1 p2), (p0 p2 p3); normal follows the winding."""
    v = np.array([p0, p1, p2, p3], dtype=np.float64)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    return trimesh.Trimesh(v, f, process=False)


def box(extents, center):
    m = trimesh.creation.box(extents=extents)
    m.apply_translation(center)
    return m


def plain(meshes, normals=None):
    """Concatenate into one bare mesh (no visuals). Without ``normals`` it is flat
    (normals from winding, none written); with ``normals`` (one (n, 3) array per
    mesh, in vertex order) the mesh carries them as vertex normals."""
    m = trimesh.util.concatenate(meshes)
    vertices, faces = np.asarray(m.vertices), np.asarray(m.faces)
    if normals is None:
        return trimesh.Trimesh(vertices, faces, process=False)
    normals = np.concatenate(normals)
    assert normals.shape == vertices.shape
    return trimesh.Trimesh(vertices, faces, vertex_normals=normals, process=False)


def build():
    rng = np.random.default_rng(SEED)
    groups = {}

    h, y = HALF, HEIGHT
    # room, normals facing inward (surfaces are two-sided anyway)
    groups["floor"] = plain([quad((-h, 0, -h), (-h, 0, h), (h, 0, h), (h, 0, -h))])
    groups["walls"] = plain(
        [
            quad((-h, y, -h), (h, y, -h), (h, y, h), (-h, y, h)),  # ceiling
            quad((-h, 0, h), (-h, y, h), (h, y, h), (h, 0, h)),  # z = +h
            quad((-h, 0, -h), (h, 0, -h), (h, y, -h), (-h, y, -h)),  # z = -h
            quad((h, 0, -h), (h, 0, h), (h, y, h), (h, y, -h)),  # x = +h
            quad((-h, 0, -h), (-h, y, -h), (-h, y, h), (-h, 0, h)),  # x = -h
        ]
    )

    # columns along the side walls, clear of the sphere grid
    groups["columns"] = plain(
        [
            box((0.6, HEIGHT, 0.6), (sx * 9.0, HEIGHT / 2, z))
            for sx in (-1.0, 1.0)
            for z in (-8.0, -3.0, 3.0, 8.0)
        ]
    )

    # sphere grid; some cells get a pedestal box with the sphere on top
    base = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    coords = (np.arange(GRID_N) - (GRID_N - 1) / 2) * GRID_SPACING
    names = list(SPHERE_GROUPS)
    spheres = {n: [] for n in names}
    sphere_normals = {n: [] for n in names}
    pedestals = []
    for gx in coords:
        for gz in coords:
            r = rng.uniform(R_MIN, R_MAX)
            cx, cz = np.array([gx, gz]) + rng.uniform(-JITTER, JITTER, 2)
            support = 0.0
            if rng.random() < 0.15:
                ph = rng.uniform(0.4, 1.2)
                pedestals.append(box((0.9, ph, 0.9), (gx, ph / 2, gz)))
                support = ph
                cx, cz = gx, gz  # centred on its pedestal
            s = base.copy()
            s.apply_scale(r)
            lowest = s.vertices[:, 1].min()
            centre = np.array([cx, support + FLOOR_GAP - lowest, cz])
            s.apply_translation(centre)
            d = np.asarray(s.vertices) - centre
            group = names[rng.integers(len(names))]
            spheres[group].append(s)
            sphere_normals[group].append(d / np.linalg.norm(d, axis=1, keepdims=True))
    for n in names:
        groups[n] = plain(spheres[n], sphere_normals[n])
    groups["pedestals"] = plain(pedestals)

    # ceiling lights, wound to face down
    lw, ld = LIGHT_SIZE[0] / 2, LIGHT_SIZE[1] / 2
    ly = HEIGHT - LIGHT_GAP
    for name, (centres, _) in LIGHTS.items():
        groups[name] = plain(
            [
                quad((x - lw, ly, z - ld), (x + lw, ly, z - ld), (x + lw, ly, z + ld), (x - lw, ly, z + ld))
                for x, z in centres
            ]
        )
    return groups


ALBEDO = {
    "floor": [0.55, 0.55, 0.55],
    "walls": [0.75, 0.74, 0.72],
    "columns": [0.60, 0.55, 0.48],
    "pedestals": [0.35, 0.45, 0.35],
    **SPHERE_GROUPS,
}


def fmt(v):
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def write_toml(files):
    c = CAMERA
    lines = [
        "# Sphere hall: generated by make_sphere_hall.py (do not edit by hand;",
        "# rerun `python scenes/make_sphere_hall.py` instead).",
        "# Closed 20 x 6 x 20 hall, 100 icospheres, pedestals, columns, 6 ceiling lights.",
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
    ]
    for name in files:
        lines += ["", "[[mesh]]", f'file = "sphere_hall/{name}.ply"']
        if name in LIGHTS:
            lines += ["albedo = [0.8, 0.8, 0.8]", f"emission = {fmt(LIGHTS[name][1])}"]
        else:
            lines.append(f"albedo = {fmt(ALBEDO[name])}")
    TOML_PATH.write_text("\n".join(lines) + "\n")


def main():
    groups = build()
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    total = 0
    for name, mesh in groups.items():
        smooth = name in SPHERE_GROUPS  # only the spheres carry vertex normals
        data = trimesh.exchange.ply.export_ply(
            mesh, encoding="binary", vertex_normal=smooth, include_attributes=False
        )
        (OUT_DIR / f"{name}.ply").write_bytes(data)
        total += len(mesh.faces)
        print(f"{name:16s} {len(mesh.faces):7d} triangles" + (" (vertex normals)" if smooth else ""))
    write_toml(list(groups))
    print(f"{'total':16s} {total:7d} triangles -> {OUT_DIR}, {TOML_PATH}")


if __name__ == "__main__":
    main()
