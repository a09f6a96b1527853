"""The mesh loader (wspd_cl.scene.loader.load_mesh_file over wspd_cl.scene.mesh_files) checked against the
file formats' specifications, not against trimesh: generated files, read here by an independent
minimal parser (OBJ, from the Wavefront OBJ specification) or known from how they were written
(PLY, glTF / GLB, STL), compared triangle by triangle with their materials, as multisets of
oriented triangles (winding kept: emitters are one-sided); files whose contents contradict their
suffix; and tests/data/cornell_relative.obj, a Cornell box in the relative-index style of the
public-domain Cornell box files, which trimesh 5.2.5 alone reads as four triangles on the light."""
import base64
import io
import json
import struct
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import trimesh

from wspd_cl.base.settings import RenderSettings
from wspd_cl.base.errors import UserError
from wspd_cl.scene.mesh_files import canonical_obj
from wspd_cl.methods import make_method
from wspd_cl.pipeline.render import render
from wspd_cl.scene.loader import DEFAULT_ALBEDO, load_mesh_file, load_scene

DATA = Path(__file__).parent / "data"
FIXTURE = DATA / "cornell_relative.obj"
GREY, BLACK = tuple(round(a, 4) for a in DEFAULT_ALBEDO), (0.0, 0.0, 0.0)


# --------------------------------------------------------------------------- comparison

def oriented(tri) -> tuple:
    """A triangle (3 points) as a key: coordinates rounded to 6 decimals, rotated so that the
    smallest vertex comes first (the winding is kept)."""
    rows = [tuple(round(float(x), 6) + 0.0 for x in p) for p in tri]
    k = rows.index(min(rows))
    return tuple(rows[k:] + rows[:k])


def colour(c) -> tuple:
    return tuple(round(float(x), 4) + 0.0 for x in c)


def loaded(path: Path) -> Counter:
    """What load_mesh_file makes of a file: a multiset of (triangle, albedo, emission)."""
    return Counter((oriented(t), colour(a), colour(e)) for part in load_mesh_file(path)
                   for t, a, e in zip(part.triangles, part.albedo, part.emission))


def fan(corners: list) -> list[tuple]:
    """A polygon's triangles as a fan from its first corner (the triangulation of trimesh, and
    for quads also corners 0 1 2 + 2 3 0)."""
    return [(corners[0], corners[i], corners[i + 1]) for i in range(1, len(corners) - 1)]


# --------------------------------------------------------------------------- OBJ reference

def reference_mtl(path: Path) -> dict:
    """{material: (Kd, Ke)} of an MTL file (defaults: the loader's grey, no emission)."""
    materials, name = {}, None
    for line in path.read_text().splitlines():
        words = line.split()
        if words and words[0] == "newmtl":
            name = words[1]
            materials[name] = [GREY, BLACK]
        elif words and words[0] in ("Kd", "Ke") and name is not None:
            materials[name][words[0] == "Ke"] = colour(map(float, words[1:4]))
    return {k: tuple(v) for k, v in materials.items()}


def reference_obj(path: Path) -> Counter:
    """An OBJ file read as the specification says: statements one per line (a trailing backslash
    continues one), '#' starts a comment, `v x y z`, faces `f` of corners v, v/vt, v//vn or
    v/vt/vn whose indices count from 1, a negative one back from the last element declared
    before the face (`fo` the old spelling of `f`); polygons as fans; each face has the
    material of the last `usemtl`."""
    text = path.read_bytes().decode().replace("\r\n", "\n").replace("\\\n", " ")
    vertices, faces, materials, current = [], [], {}, None
    for line in text.split("\n"):
        words = line.split("#")[0].split()
        if not words:
            continue
        if words[0] == "mtllib":
            materials = reference_mtl(path.parent / words[1])
        elif words[0] == "v":
            vertices.append([float(x) for x in words[1:4]])
        elif words[0] == "usemtl":
            current = words[1]
        elif words[0] in ("f", "fo"):              # fo: superseded by f (spec, appendix)
            index = [int(c.split("/")[0]) for c in words[1:]]
            index = [i - 1 if i > 0 else len(vertices) + i for i in index]
            faces += [(t, current) for t in fan(index)]
    return Counter((oriented([vertices[i] for i in t]), *materials.get(m, (GREY, BLACK)))
                   for t, m in faces)


def absolute(text: str) -> str:
    """OBJ text with its relative vertex indices made absolute (vt and vn dropped)."""
    out, count = [], 0
    for line in text.splitlines():
        words = line.split()
        count += bool(words) and words[0] == "v"
        if words and words[0] == "f":
            index = [int(c.split("/")[0]) for c in words[1:]]
            line = "f " + " ".join(str(i if i > 0 else count + 1 + i) for i in index)
        out.append(line)
    return "\n".join(out) + "\n"


MTL = ("newmtl red\nKd 0.6 0.1 0.1\nnewmtl green\nKd 0.1 0.6 0.1\n"
       "newmtl lamp\nKd 0.5 0.5 0.5\nKe 4 5 6\n")


def write_obj(tmp_path: Path, text: str, name="m.obj", newline="\n") -> Path:
    (tmp_path / "m.mtl").write_text(MTL)
    path = tmp_path / name
    path.write_bytes(text.replace("\n", newline).encode())
    return path


def test_the_reference_parser_reads_a_file_worked_out_by_hand(tmp_path):
    text = ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 0 0 1\nf 1 -3 -1\n"
            "v 1 1 1\nf 1/1 2//3 -1/2/1 -2\n")
    path = write_obj(tmp_path, text)
    o, x, y, z, w = (0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1)
    expected = [(o, x, y), (o, x, z), (o, x, w), (o, w, z)]
    assert reference_obj(path) == Counter((oriented(t), GREY, BLACK) for t in expected)


MATERIALS = ["red", "green", "lamp"]
CORNERS = {"v": "{v}", "v/vt": "{v}/{t}", "v//vn": "{v}//{n}", "v/vt/vn": "{v}/{t}/{n}"}


def random_obj(rng: np.random.Generator) -> tuple[str, str]:
    """An OBJ file of interleaved blocks of `v` (with `vt`, `vn`) and faces of 3 to 7 corners
    in every corner form, absolute, relative and mixed indices, groups, objects, smoothing
    groups, `usemtl` switching inside groups, comments, blank lines, odd spacing, continuation
    lines; and the line end (LF or CRLF) to write it with."""
    lines = ["# generated by tests/test_mesh_loader.py", "mtllib m.mtl", ""]
    counts = {"v": 0, "t": 0, "n": 0}

    def ref(kind, i):                 # i: 0-based; absolute or relative to what is declared
        return str(i + 1) if rng.random() < 0.5 else str(i - counts[kind])

    for block in range(int(rng.integers(1, 6))):
        lines += [str(rng.choice(["", f"g part{block}", f"o thing{block}", f"g a b{block}", "s 1",
                                  "s off", "# block", f"usemtl {MATERIALS[block % 3]}"]))]
        for kind, key, width in (("v", "v", 3), ("t", "vt", 2), ("n", "vn", 3)):
            for _ in range(int(rng.integers(1 if kind != "v" else 3, 7))):
                words = [key] + [f"{x:.5f}" for x in rng.uniform(-2, 2, width)]
                sep = str(rng.choice([" ", "  ", "\t"]))
                lines.append(str(rng.choice(["", "  "])) + sep.join(words) +
                             str(rng.choice(["", "", " # a vertex"])))
                counts[kind] += 1
        for _ in range(int(rng.integers(1, 6))):
            if rng.random() < 0.3:
                lines.append(f"usemtl {rng.choice(MATERIALS + ['unknown'])}")
            form = CORNERS[str(rng.choice(list(CORNERS)))]
            corners = rng.choice(counts["v"], size=min(counts["v"], int(rng.integers(3, 8))),
                                 replace=False)
            words = ["f"] + [form.format(v=ref("v", int(i)),
                                         t=ref("t", int(rng.integers(counts["t"]))),
                                         n=ref("n", int(rng.integers(counts["n"]))))
                             for i in corners]
            if rng.random() < 0.1:                   # a continuation line
                words.insert(3, "\\\n ")
            lines.append(" ".join(words))
        if rng.random() < 0.3:
            lines.append("")
    return "\n".join(lines) + "\n", str(rng.choice(["\n", "\r\n"]))


@pytest.mark.parametrize("seed", range(40))
def test_generated_obj_files_load_as_the_spec_reads_them(tmp_path, seed):
    text, newline = random_obj(np.random.default_rng(seed))
    path = write_obj(tmp_path, text, newline=newline)
    expected = reference_obj(path)
    assert sum(expected.values()) > 0
    assert loaded(path) == expected


OBJ_CASES = {   # one feature each; the expected triangles come from the reference parser
    "triangles v": "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 1\nf 1 2 3\nf 1 2 4\n",
    "v/vt": "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nf 1/1 2/2 3/1\n",
    "v//vn": "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\n",
    "v/vt/vn": "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1\n",
    "relative": "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 0 0 2\nv 2 0 2\nv 0 2 2\nf -3 -2 -1\n",
    "relative vt vn": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf -3/-1/-1 -2/-1/-1 -1/-1/-1\n"
                       "v 5 5 5\nvt 1 1\nf -1/-1 -2/-2 -4/-1\n"),
    "mixed": "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 -3 3\nf -4 2 -1\n",
    "quads": "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nf 1 2 3 4\nf -5 -4 -1 -2\n",
    "n-gons": "v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 2 0\nv -1 1 0\nf 1 2 3 4 5 6\nf 1 2 3 4 5\n",
    "mixed sizes and forms in one material": ("v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 2 0\n"
                                              "v -1 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf 1 2 3 4 5 6\n"),
    "interleaved blocks": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nv 0 0 1\nf 1 2 4\nv 5 0 0\n"
                           "f -1 -2 -3\n"),
    "groups and objects": ("o a\ng g1\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\no b\ng g2 g3\n"
                           "v 0 0 1\nf -1 1 2\n"),
    "usemtl inside a group": ("mtllib m.mtl\ng box\nusemtl red\nv 0 0 0\nv 1 0 0\nv 0 1 0\n"
                              "v 0 0 1\nf 1 2 3\nusemtl green\nf 1 2 4\nusemtl lamp\nf 1 3 4\n"
                              "usemtl red\nf 2 3 4\n"),
    "comments and blank lines": ("# mtllib nothing.mtl\n\n   \nv 0 0 0 # origin\n# v 9 9 9\n"
                                 "v 1 0 0\n\nv 0 1 0\n# f 1 2 3 4\nf 1 2 3 # a face\n"),
    "indented and tab-separated": "  v 0 0 0\nv\t1 0 0\n\tv 0  1   0\nf\t1 2\t3\n  f 3 2 1\n",
    "continuation": "v 0 0 0\nv 1 0 \\\n 0\nv 0 1 0\nf 1 \\\n2 3\n",
    "fo (superseded f)": "v 0 0 0\nv 1 0 0\nv 0 1 0\nfo 1 2 3\n",
}


@pytest.mark.parametrize("case", sorted(OBJ_CASES))
@pytest.mark.parametrize("newline", ["\n", "\r\n"], ids=["LF", "CRLF"])
def test_obj_features_load_as_the_spec_reads_them(tmp_path, case, newline):
    path = write_obj(tmp_path, OBJ_CASES[case], newline=newline)
    expected = reference_obj(path)
    assert sum(expected.values()) > 0
    assert loaded(path) == expected


BAD_OBJ = {
    "index 0": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "line 4: vertex index 0"),
    "relative before the start": ("v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n",
                                  "line 3: relative vertex index -3 in '-3' reaches before"),
    "relative vt before the start": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/-1 2/-1 3/-1\nvt 0 0\n",
                                     "line 4: relative texture coordinate index -1"),
    "past the last vertex": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
                             "refers to vertex 9, but the file declares 3 vertices"),
    "past the last normal": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//2\n",
                             "refers to normal 2, but the file declares 1 normals"),
    "two corners": ("v 0 0 0\nv 1 0 0\nf 1 2\n", "line 3: a face needs at least 3 corners"),
    "not an index": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", "line 4: malformed face corner 'x'"),
    "four fields": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3/1/1/1\n",
                    "malformed face corner '3/1/1/1'"),
}


@pytest.mark.parametrize("case", sorted(BAD_OBJ))
def test_obj_references_to_nothing_are_one_line_errors(tmp_path, case):
    text, expected = BAD_OBJ[case]
    path = write_obj(tmp_path, text)
    with pytest.raises(UserError) as err:
        load_mesh_file(path)
    assert str(err.value).startswith(str(path)) and expected in str(err.value)
    assert "\n" not in str(err.value)


def _trimesh_scene_arrays(scene) -> list:
    """Per geometry of a trimesh scene: name, triangles, material keywords, transform."""
    out = []
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        geom = scene.geometry[name]
        out.append((name, np.asarray(geom.vertices)[geom.faces],
                    getattr(getattr(geom.visual, "material", None), "kwargs", None), transform))
    return out


BUNDLED_OBJ = sorted((Path(__file__).resolve().parent.parent / "scenes").rglob("*.obj"))


@pytest.mark.parametrize("path", BUNDLED_OBJ, ids=lambda p: p.name)
def test_absolute_index_files_load_exactly_as_trimesh_reads_them(path):
    """The bundled OBJ files (absolute indices, one spelling): trimesh reads the canonical text
    into the same geometries, names, triangles (same order, bit for bit), materials and
    transforms as the file itself."""
    direct = _trimesh_scene_arrays(trimesh.load_scene(str(path), process=False))
    ours = _trimesh_scene_arrays(trimesh.load_scene(
        io.BytesIO(canonical_obj(path.read_bytes(), str(path))), file_type="obj", process=False,
        resolver=trimesh.resolvers.FilePathResolver(str(path))))
    assert len(ours) == len(direct) > 0
    for (n1, t1, m1, x1), (n2, t2, m2, x2) in zip(ours, direct):
        assert n1 == n2 and m1 == m2 and np.array_equal(t1, t2) and np.array_equal(x1, x2)


# --------------------------------------------------------------------------- the fixture

def test_relative_cornell_box_is_the_box(tmp_path):
    """tests/data/cornell_relative.obj: 8 objects, 16 quads written `f -4 -3 -2 -1`, loads into
    exactly the triangles of its absolute-index version and of the reference parser: red wall
    at x = -1, green at x = +1, the light facing down."""
    flat = tmp_path / "cornell_relative.obj"
    flat.write_text(absolute(FIXTURE.read_text()))
    (tmp_path / "cornell_relative.mtl").write_bytes((DATA / "cornell_relative.mtl").read_bytes())
    assert "\nf -4 -3 -2 -1\n" in FIXTURE.read_text() and "\nf -" not in flat.read_text()
    assert loaded(FIXTURE) == loaded(flat) == reference_obj(FIXTURE)
    scene = load_scene(FIXTURE)
    assert len(scene.triangles) == 32
    red = np.isclose(scene.albedo, [0.63, 0.065, 0.05]).all(axis=1)
    green = np.isclose(scene.albedo, [0.14, 0.45, 0.091]).all(axis=1)
    assert red.sum() == green.sum() == 2
    np.testing.assert_allclose(scene.triangles[red][..., 0], -1)
    np.testing.assert_allclose(scene.triangles[green][..., 0], 1)
    light = scene.triangles[scene.emitter_mask]
    normal = np.cross(light[:, 1] - light[:, 0], light[:, 2] - light[:, 0])
    assert len(light) == 2 and (normal[:, 1] < 0).all()


def test_trimesh_alone_misreads_the_fixture():
    """The case the fixture keeps: trimesh 5.2.5 resolves `f -4 -3 -2 -1` against the end of the
    file (its issue #2364), putting every face on the light's four vertices. Skips, saying so,
    once a trimesh reads it right (then canonical_obj's index resolution can go)."""
    scene = trimesh.load_scene(str(FIXTURE), process=False)
    raw = Counter(oriented(t) for _, tris, _, x in _trimesh_scene_arrays(scene)
                  for t in tris @ x[:3, :3].T + x[:3, 3])
    if raw == Counter(key for key, _, _ in reference_obj(FIXTURE).elements()):
        pytest.skip(f"trimesh {trimesh.__version__} reads relative OBJ indices right: "
                    f"canonical_obj's resolution of them is no longer needed")
    assert {p[1] for tri in raw for p in tri} == {1.98}           # all on the light's plane


def test_relative_cornell_box_renders_red_left_green_right(dev):
    """The bare file with its default camera (from +z): the left third of the image is red,
    the right third green."""
    scene = load_scene(FIXTURE)
    image = render(scene, dev, make_method("brute"),
                   RenderSettings(vpl_count=64, max_bounces=1, clamp=0.01, seed=0,
                                  resolution=(24, 24))).image
    left, right = (image[:, columns].reshape(-1, 3).mean(axis=0)
                   for columns in (slice(0, 8), slice(16, 24)))
    assert left[0] > 2 * left[1] and right[1] > 1.2 * right[0], (left, right)


# --------------------------------------------------------------------------- PLY

PLY_VERTICES = np.array([[0, 0, 0], [1, 0, 0], [2, 1, 0], [1, 2, 0], [0, 2, 0], [-1, 1, 0],
                         [0, 0, 1], [1, 0, 1]], dtype=np.float32)
VERTEX_RGB = np.arange(24, dtype=np.uint8).reshape(8, 3) * 10


def write_ply(path: Path, polygons: list, face_rgb=None, vertex_rgb=None, binary=False) -> Path:
    """A PLY file (format 1.0) of PLY_VERTICES and polygons, with uchar colours per face and /
    or per vertex."""
    header = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
              f"element vertex {len(PLY_VERTICES)}"] + [f"property float {c}" for c in "xyz"]
    rgb = [f"property uchar {c}" for c in ("red", "green", "blue")]
    header += rgb if vertex_rgb is not None else []
    header += [f"element face {len(polygons)}", "property list uchar int vertex_indices"]
    header += rgb if face_rgb is not None else []
    body = b""
    rows_v = [(p, () if vertex_rgb is None else vertex_rgb[i]) for i, p in enumerate(PLY_VERTICES)]
    rows_f = [(f, () if face_rgb is None else face_rgb[i]) for i, f in enumerate(polygons)]
    if binary:
        for p, rgb in rows_v:
            body += struct.pack("<3f", *p) + bytes(rgb)
        for f, rgb in rows_f:
            body += struct.pack(f"<B{len(f)}i", len(f), *f) + bytes(rgb)
    else:
        text = [" ".join(f"{x:g}" for x in p) + "".join(f" {c}" for c in rgb)
                for p, rgb in rows_v]
        text += [f"{len(f)} " + " ".join(map(str, f)) + "".join(f" {c}" for c in rgb)
                 for f, rgb in rows_f]
        body = ("\n".join(text) + "\n").encode()
    path.write_bytes(("\n".join(header) + "\nend_header\n").encode() + body)
    return path


def expected_ply(polygons, face_rgb=None, vertex_rgb=None) -> Counter:
    """The polygons as fans, with the face colour, else the mean of the corners' colours."""
    out = Counter()
    for k, polygon in enumerate(polygons):
        for tri in fan(list(polygon)):
            if face_rgb is not None:
                albedo = colour(np.asarray(face_rgb[k]) / 255)
            elif vertex_rgb is not None:
                albedo = colour(vertex_rgb[list(tri)].astype(float).mean(axis=0) / 255)
            else:
                albedo = GREY
            out[(oriented(PLY_VERTICES[list(tri)]), albedo, BLACK)] += 1
    return out


MIXED = [(0, 1, 2), (0, 1, 2, 3), (0, 1, 2, 3, 4, 5), (6, 7, 1, 0), (2, 3, 4, 5, 0)]
QUADS = [(0, 1, 2, 3), (6, 7, 1, 0), (3, 4, 5, 0)]
FACE_RGB = [(250, 10, 10), (10, 250, 10), (10, 10, 250), (200, 100, 50), (30, 60, 90)]


@pytest.mark.parametrize("polygons,binary", [(MIXED, False), (QUADS, False), (QUADS, True),
                                             (MIXED[:1] + MIXED[3:4], True)],
                         ids=["mixed-ascii", "quads-ascii", "quads-binary", "mixed-binary"])
@pytest.mark.parametrize("colours", ["face", "vertex", "both", "none"])
def test_ply_polygons_and_colours(tmp_path, polygons, binary, colours):
    """Faces of 3 to 6 corners, face colours (per polygon, reaching each of its triangles),
    vertex colours (averaged per triangle), both (face colours win), none (grey)."""
    face = FACE_RGB[:len(polygons)] if colours in ("face", "both") else None
    vertex = VERTEX_RGB if colours in ("vertex", "both") else None
    path = write_ply(tmp_path / "p.ply", polygons, face, vertex, binary)
    if binary and len({len(p) for p in polygons}) > 1:
        with pytest.raises(UserError, match="cannot read mesh file"):     # trimesh 5.2.5 cannot
            load_mesh_file(path)
        return
    assert loaded(path) == expected_ply(polygons, face, vertex)


# --------------------------------------------------------------------------- glTF / GLB

def _trs(node) -> np.ndarray:
    """A glTF node's local matrix: `matrix` (column-major) or T * R * S (quaternion x y z w)."""
    if "matrix" in node:
        return np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T
    x, y, z, w = node.get("rotation", [0, 0, 0, 1])
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3] = r * np.asarray(node.get("scale", [1, 1, 1]))
    m[:3, 3] = node.get("translation", [0, 0, 0])
    return m


def gltf_scene():
    """(document, binary buffer, expected triangles): two meshes, the first of two primitives
    with different materials (one emissive), instanced by three nodes of a hierarchy that uses
    translation, rotation, scale and a matrix."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 1]], np.float32)
    index = [np.array(i, np.uint16) for i in ([0, 1, 2, 0, 2, 3], [0, 1, 4], [1, 2, 4, 2, 3, 4])]
    blobs = [positions.tobytes()] + [i.tobytes() + b"\0" * (-i.nbytes % 4) for i in index]
    offsets = np.cumsum([0] + [len(b) for b in blobs])
    materials = [{"pbrMetallicRoughness": {"baseColorFactor": [51 / 255, 102 / 255, 153 / 255, 1]}},
                 {"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1]},
                  "emissiveFactor": [1.0, 0.5, 0.25]},
                 {"pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.6, 1.0, 1]}}]
    prims = [[(1, 0), (2, 1)], [(3, 2)]]          # per mesh: (index accessor, material)
    nodes = [{"translation": [10, 0, 0], "rotation": [0, np.sin(np.pi / 4), 0, np.cos(np.pi / 4)],
              "children": [1, 2]},
             {"mesh": 0, "scale": [2, 2, 2]},
             {"mesh": 1, "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 3, 0, 1]},
             {"mesh": 0}]
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 3]}], "nodes": nodes,
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": a, "material": m}
                                      for a, m in p]} for p in prims],
           "materials": materials, "buffers": [{"byteLength": int(offsets[-1])}],
           "bufferViews": [{"buffer": 0, "byteOffset": int(offsets[k]), "byteLength": len(blobs[k])}
                           for k in range(4)],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": 5, "type": "VEC3",
                          "min": [0, 0, 0], "max": [1, 1, 1]}] +
                        [{"bufferView": k + 1, "componentType": 5123, "count": len(i),
                          "type": "SCALAR"} for k, i in enumerate(index)]}
    expected = Counter()
    for root in doc["scenes"][0]["nodes"]:
        stack = [(root, np.eye(4))]
        while stack:
            k, parent = stack.pop()
            world = parent @ _trs(nodes[k])
            stack += [(c, world) for c in nodes[k].get("children", [])]
            for a, m in prims[nodes[k]["mesh"]] if "mesh" in nodes[k] else []:
                albedo = colour(materials[m]["pbrMetallicRoughness"]["baseColorFactor"][:3])
                emission = colour(materials[m].get("emissiveFactor", BLACK))
                p = positions.astype(np.float64) @ world[:3, :3].T + world[:3, 3]
                for tri in index[a - 1].reshape(-1, 3):
                    expected[(oriented(p[tri]), albedo, emission)] += 1
    return doc, b"".join(blobs), expected


def write_glb(path: Path, doc: dict, buffer: bytes) -> Path:
    """A GLB container (glTF 2.0 binary: 12-byte header, JSON chunk, BIN chunk)."""
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    buffer += b"\0" * (-len(buffer) % 4)
    body = (struct.pack("<II", len(text), 0x4E4F534A) + text
            + struct.pack("<II", len(buffer), 0x004E4942) + buffer)
    path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
    return path


def with_data_uri(doc: dict, buffer: bytes) -> dict:
    """The glTF document with its buffer embedded as a base64 data URI (a .gltf of one file)."""
    uri = "data:application/octet-stream;base64," + base64.b64encode(buffer).decode()
    return dict(doc, buffers=[{"byteLength": len(buffer), "uri": uri}])


@pytest.mark.parametrize("container", ["glb", "gltf"])
def test_gltf_primitives_materials_and_node_transforms(tmp_path, container):
    doc, buffer, expected = gltf_scene()
    if container == "glb":
        path = write_glb(tmp_path / "s.glb", doc, buffer)
    else:                                         # JSON with the buffer as a data URI
        path = tmp_path / "s.gltf"
        path.write_text(json.dumps(with_data_uri(doc, buffer)))
    assert sum(expected.values()) == 2 * (2 + 1) + 2           # 2 instances of mesh 0, 1 of mesh 1
    assert loaded(path) == expected


# --------------------------------------------------------------------------- STL

STL_TRIS = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 0], [0, 1, 0], [0, 0, 1]],
                     [[1, 1, 1], [2, 1, 1], [1, 2, 1.5]]], dtype=np.float32)


def write_stl(path: Path, binary: bool) -> Path:
    """An STL file of STL_TRIS; the binary one's header starts with 'solid', as some do."""
    if binary:
        facets = b"".join(struct.pack("<12fH", *([0.0] * 3), *t.ravel(), 0) for t in STL_TRIS)
        path.write_bytes(b"solid but binary".ljust(80, b" ") + struct.pack("<I", len(STL_TRIS))
                         + facets)
    else:
        facets = ["facet normal 0 0 0\n outer loop\n"
                  + "".join(f"  vertex {x:g} {y:g} {z:g}\n" for x, y, z in t)
                  + " endloop\nendfacet\n"
                  for t in STL_TRIS]
        path.write_text("solid s\n" + "".join(facets) + "endsolid s\n")
    return path


@pytest.mark.parametrize("binary", [False, True], ids=["ascii", "binary"])
def test_stl(tmp_path, binary):
    path = write_stl(tmp_path / "s.stl", binary)
    assert loaded(path) == Counter((oriented(t), GREY, BLACK) for t in STL_TRIS)


# --------------------------------------------------------------------------- suffixes

def contents(tmp_path: Path) -> dict[str, tuple[str, bytes]]:
    """Files of every format: name -> (its suffix, its bytes)."""
    doc, buffer, _ = gltf_scene()
    files = {"obj": (".obj", OBJ_CASES["quads"].encode()),
             "ply ascii": (".ply", write_ply(tmp_path / "a.ply", QUADS).read_bytes()),
             "ply binary": (".ply", write_ply(tmp_path / "b.ply", QUADS, binary=True).read_bytes()),
             "glb": (".glb", write_glb(tmp_path / "c.glb", doc, buffer).read_bytes()),
             "gltf": (".gltf", json.dumps(with_data_uri(doc, buffer)).encode()),
             "stl ascii": (".stl", write_stl(tmp_path / "d.stl", False).read_bytes()),
             "stl binary": (".stl", write_stl(tmp_path / "e.stl", True).read_bytes()),
             "off": (".off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")}
    return files


SUFFIXES = [".obj", ".ply", ".glb", ".gltf", ".stl", ".off"]


def test_every_format_loads_under_its_own_suffix(tmp_path):
    for name, (suffix, data) in contents(tmp_path).items():
        path = tmp_path / f"own{suffix}"
        path.write_bytes(data)
        assert sum(loaded(path).values()) > 0, name


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_contents_of_another_format_are_refused(tmp_path, suffix):
    """Under a suffix of another format, each file is a one-line error naming what it is."""
    names = {".obj": "an OBJ", ".ply": "a PLY", ".glb": "a binary glTF (GLB)",
             ".gltf": "a glTF (JSON)", ".stl": "an STL", ".off": "an OFF"}
    for name, (own, data) in contents(tmp_path).items():
        if own == suffix:
            continue
        path = tmp_path / f"wrong{suffix}"
        path.write_bytes(data)
        with pytest.raises(UserError) as err:
            load_mesh_file(path)
        assert str(err.value).startswith(f"{path}: the contents are {names[own]} file, not "
                                         f"{suffix} "), (name, str(err.value))


@pytest.mark.parametrize("suffix,expected", [(".ply", "does not start with a 'ply' line"),
                                             (".glb", "does not start with 'glTF'"),
                                             (".gltf", "does not start with '{'"),
                                             (".stl", "neither text starting with 'solid'")])
def test_a_missing_header_is_refused(tmp_path, suffix, expected):
    path = tmp_path / f"x{suffix}"
    path.write_bytes(b"hello there\n1 2 3\n")
    with pytest.raises(UserError, match=expected):
        load_mesh_file(path)
