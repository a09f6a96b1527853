"""Surfaces beyond Lambertian (wspd_cl/scene/surface.py, wspd_cl/scene/materials.py) read from the files that
describe them: OBJ + MTL (map_Kd, vt, vn, illum mirrors and glass), glTF / GLB (PBR base colour
texture, metallic mirrors, KHR_materials_transmission glass, NORMAL) and PLY normals. Every
expectation is computed here from what the test wrote into the file (the image's texels, the
`vt` and `vn` lines, the factors), never copied from the loader's output; corners are matched by
position, since trimesh may reorder and split vertices."""
import hashlib
import json
import re
import struct
import subprocess
import sys
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest

from conftest import SCENES, messages
from wspd_cl.base.errors import UserError
from wspd_cl.scene.loader import load_mesh_file, load_scene
from wspd_cl.scene.surface import DIFFUSE, GLASS, MIRROR, WRAP_CLAMP, WRAP_REPEAT, Texture

# 3 wide, 2 high: a transposition or a flip shows
IMAGE = np.array([[[255, 0, 0], [0, 255, 0], [0, 0, 255]],
                  [[10, 20, 30], [128, 128, 128], [250, 200, 150]]], np.uint8)


# --------------------------------------------------------------------------- writers

def write_image(path: Path, pixels: np.ndarray) -> Path:
    import OpenImageIO as oiio
    h, w, c = pixels.shape
    out = oiio.ImageOutput.create(str(path))
    assert out is not None, oiio.geterror()
    out.open(str(path), oiio.ImageSpec(w, h, c, oiio.UINT8))
    out.write_image(np.ascontiguousarray(pixels))
    out.close()
    return path


def png_header(width: int, height: int) -> bytes:
    """A PNG whose IHDR claims width x height (CRCs right), its pixel data a few zero bytes."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\0" * 16)) + chunk(b"IEND", b""))


LIGHT_OBJ = """
v 0 5 0
v 0 5 1
v 1 5 0
usemtl light
f {a} {c} {b}
"""
# (winding normal -y: it lights what lies below it)


def write_obj(tmp_path: Path, body: str, mtl: str | None = None, light: bool = True,
              name: str = "m") -> Path:
    """name.obj (with `mtllib name.mtl` when mtl is given) of body, plus a small downward
    emitter of material 'light' (Ke 5) after it (its vertices counted after body's)."""
    text = body
    if light:
        n = sum(1 for ln in body.splitlines() if ln.startswith("v "))
        text += LIGHT_OBJ.format(a=n + 1, b=n + 2, c=n + 3)
        mtl = (mtl or "") + "\nnewmtl light\nKd 0 0 0\nKe 5 5 5\n"
    if mtl is not None:
        (tmp_path / f"{name}.mtl").write_text(mtl)
        text = f"mtllib {name}.mtl\n" + text
    path = tmp_path / f"{name}.obj"
    path.write_text(text)
    return path


def corner_map(scene_or_parts, attr: str) -> dict:
    """{vertex position (rounded): the value at that corner} over every loaded triangle, checking
    that a position carries one value throughout."""
    out = {}
    if isinstance(scene_or_parts, list):
        items = [(p.triangles, getattr(p.surface, attr)) for p in scene_or_parts if p.surface is not None]
    else:
        items = [(scene_or_parts.triangles, getattr(scene_or_parts.surface, attr))]
    for tris, values in items:
        for tri, vals in zip(tris, values):
            for p, v in zip(tri, vals):
                key = tuple(round(float(x), 5) for x in p)
                assert np.allclose(out.setdefault(key, v), v, atol=1e-6), key
    return out


def caught(fn):
    """fn()'s result and the messages of the warnings it raised."""
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        result = fn()
    return result, [str(x.message) for x in w]


def linear(code) -> np.ndarray:
    """IEC 61966-2-1 sRGB decoding of 8-bit codes, written out."""
    c = np.asarray(code, dtype=np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


# --------------------------------------------------------------------------- OBJ + MTL textures

TEXTURED = """v 0 0 0
v 2 0 0
v 2 1 0
v 0 1 0
vt 0.1 0.2
vt 0.9 0.2
vt 0.8 0.7
vt 0.15 0.95
usemtl tex
f 1/1 2/2 3/3 4/4
"""


@pytest.mark.parametrize("clamp", [None, "on", "off"])
def test_map_kd_texture_texels_uv_and_albedo(tmp_path, clamp):
    write_image(tmp_path / "tex.png", IMAGE)
    option = f"-clamp {clamp} " if clamp else ""
    path = write_obj(tmp_path, TEXTURED, f"newmtl tex\nKd 0.25 0.5 0.75\nmap_Kd {option}tex.png\n")
    scene, said = caught(lambda: load_scene(path))
    assert said == []
    s = scene.surface
    textured = s.texture >= 0
    assert textured.sum() == 2                            # the quad's two triangles
    assert len(s.textures) == 1
    tex = s.textures[0]
    expected = np.concatenate([IMAGE, np.full((2, 3, 1), 255, np.uint8)], axis=2)
    assert tex.texels.dtype == np.uint8 and np.array_equal(tex.texels, expected)
    assert tex.wrap == (WRAP_CLAMP if clamp == "on" else WRAP_REPEAT)
    assert np.allclose(scene.albedo[textured], [0.25, 0.5, 0.75])
    vt = {(0, 0, 0): (0.1, 0.2), (2, 0, 0): (0.9, 0.2), (2, 1, 0): (0.8, 0.7),
          (0, 1, 0): (0.15, 0.95)}
    uv = corner_map(_sub(scene, textured), "uv")
    assert set(uv) == set(vt)
    for p, want in vt.items():
        assert np.allclose(uv[p], want, atol=1e-6), p
    assert (s.kind == DIFFUSE).all()
    assert np.array_equal(s.texture[~textured], [-1])    # the light: no texture


def _sub(scene, index):
    """A stand-in with the triangles and surface of scene at index (for corner_map)."""
    class View:
        triangles = scene.triangles[index]
        surface = scene.surface.take(index)
    return View


def test_missing_map_kd_is_a_warning_and_the_factor_colour(tmp_path):
    path = write_obj(tmp_path, TEXTURED, "newmtl tex\nKd 0.25 0.5 0.75\nmap_Kd nowhere.png\n")
    scene, said = caught(lambda: load_scene(path))
    assert len(said) == 1 and "nowhere.png" in said[0] and "'tex'" in said[0], said
    assert "factor colour" in said[0]
    assert scene.surface is None                       # nothing but the factor colour is left
    quad = scene.triangles[:, :, 1].max(axis=1) < 5          # not the light
    assert quad.sum() == 2 and np.allclose(scene.albedo[quad], [0.25, 0.5, 0.75])


@pytest.mark.parametrize("case", ["garbage", "empty", "truncated", "jpeg named png"])
def test_unreadable_map_kd_is_a_user_error_naming_file_and_material(tmp_path, case):
    data = {"garbage": b"this is no image at all" * 8, "empty": b"",
            "truncated": png_header(3, 2)[:30],
            "jpeg named png": b"\xff\xd8\xff\xe0" + b"\0" * 40}[case]
    (tmp_path / "bad.png").write_bytes(data)
    path = write_obj(tmp_path, TEXTURED, "newmtl tex\nKd 0.5 0.5 0.5\nmap_Kd bad.png\n")
    with pytest.raises(UserError) as exc:
        load_scene(path)
    msg = str(exc.value)
    assert "bad.png" in msg and "'tex'" in msg and "\n" not in msg, msg


@pytest.mark.parametrize("size", [(20000, 4), (4, 16385), (0, 4)])
def test_absurd_texture_size_is_a_user_error(tmp_path, size):
    (tmp_path / "big.png").write_bytes(png_header(*size))
    path = write_obj(tmp_path, TEXTURED, "newmtl tex\nmap_Kd big.png\n")
    with pytest.raises(UserError) as exc:
        load_scene(path)
    assert "big.png" in str(exc.value) and "'tex'" in str(exc.value)


def test_too_many_texels_in_all_is_a_user_error(tmp_path, monkeypatch):
    import wspd_cl.scene.surface
    monkeypatch.setattr(wspd_cl.scene.surface, "MAX_TEXTURE_TEXELS", 5)     # the image has 6
    write_image(tmp_path / "tex.png", IMAGE)
    path = write_obj(tmp_path, TEXTURED, "newmtl tex\nmap_Kd tex.png\n")
    with pytest.raises(UserError, match="6 texels"):
        load_scene(path)


def test_nan_texture_coordinates_are_a_user_error(tmp_path):
    write_image(tmp_path / "tex.png", IMAGE)
    path = write_obj(tmp_path, TEXTURED.replace("vt 0.9 0.2", "vt nan 0.2"),
                     "newmtl tex\nmap_Kd tex.png\n")
    with pytest.raises(UserError, match="NaN"):
        load_scene(path)


# --------------------------------------------------------------------------- vn

SMOOTH = """v 0 0 0
v 1 0 0
v 0 1 0
v 3 0 0
v 4 0 0
v 3 1 0
vn 0 0 3
vn 1 0 1
vn 0 -2 2
f 1//1 2//2 3//3
f 4 5 6
"""


def test_vn_gives_unit_normals_per_corner_and_faces_without_vn_are_flat(tmp_path):
    path = write_obj(tmp_path, SMOOTH)
    scene, said = caught(lambda: load_scene(path))
    assert said == []
    normals = corner_map(scene, "normals")
    s3 = np.sqrt(0.5)
    assert np.allclose(normals[(0, 0, 0)], [0, 0, 1], atol=1e-6)
    assert np.allclose(normals[(1, 0, 0)], [s3, 0, s3], atol=1e-6)
    assert np.allclose(normals[(0, 1, 0)], [0, -s3, s3], atol=1e-6)
    for p in [(3, 0, 0), (4, 0, 0), (3, 1, 0), (0, 5, 0), (0, 5, 1), (1, 5, 0)]:
        assert np.array_equal(normals[p], [0, 0, 0]), p       # the face without vn, the light
    smooth = scene.surface.normals.any(axis=(1, 2))
    assert smooth.sum() == 1
    assert np.allclose(np.linalg.norm(scene.surface.normals[smooth], axis=2), 1, atol=1e-6)


@pytest.mark.parametrize("bad", ["0 0 0", "nan nan nan", "nan 0 1"])
def test_unusable_vn_shades_flat_with_a_warning(tmp_path, bad):
    path = write_obj(tmp_path, SMOOTH.replace("vn 1 0 1", f"vn {bad}"))
    scene, said = caught(lambda: load_scene(path))
    assert len(said) == 1 and "normal" in said[0] and "flat" in said[0], said
    assert scene.surface is None or not scene.surface.normals.any()


def test_a_mesh_without_normals_has_no_surface(tmp_path):
    path = write_obj(tmp_path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    parts = load_mesh_file(path)
    assert all(p.surface is None for p in parts)
    assert load_scene(path).surface is None


def test_transform_takes_normals_by_the_inverse_transpose(tmp_path):
    write_obj(tmp_path, SMOOTH)
    scale = np.diag([2.0, 1.0, 0.5])
    m = np.eye(4)
    m[:3, :3] = scale
    m[:3, 3] = [1, 2, 3]
    rows = ", ".join("[" + ", ".join(f"{x:g}" for x in r) + "]" for r in m)
    (tmp_path / "s.toml").write_text(f'[[mesh]]\nfile = "m.obj"\ntransform = [{rows}]\n')
    scene = load_scene(tmp_path / "s.toml")
    normals = corner_map(scene, "normals")
    for p, vn in {(0, 0, 0): [0, 0, 3], (1, 0, 0): [1, 0, 1], (0, 1, 0): [0, -2, 2]}.items():
        want = np.linalg.inv(scale).T @ np.asarray(vn, float)
        want /= np.linalg.norm(want)
        q = tuple(round(float(x), 5) for x in scale @ np.asarray(p, float) + m[:3, 3])
        assert np.allclose(normals[q], want, atol=1e-6), (p, normals[q], want)
        assert abs(np.linalg.norm(normals[q]) - 1) < 1e-6


# --------------------------------------------------------------------------- MTL kinds

ONE = "v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl m\nf 1 2 3\n"


def _one(tmp_path, mtl):
    path = write_obj(tmp_path, ONE, "newmtl m\n" + mtl)
    scene, said = caught(lambda: load_scene(path))
    (k,) = np.flatnonzero(scene.emission.max(axis=1) == 0)       # the one that is not the light
    first = scene.surface.take([k]) if scene.surface is not None else None
    return scene, first, scene.albedo[k], said


def test_mtl_mirror(tmp_path):
    scene, s, albedo, said = _one(tmp_path, "illum 5\nKs 0.95 0.9 0.85\nKd 0.01 0.01 0.01\n")
    assert said == []
    assert s.kind[0] == MIRROR and np.allclose(s.tint[0], [0.95, 0.9, 0.85])
    assert np.array_equal(albedo, [0, 0, 0])


@pytest.mark.parametrize("illum", [4, 7])
def test_mtl_glass(tmp_path, illum):
    scene, s, albedo, said = _one(tmp_path, f"illum {illum}\nNi 1.5\nKd 0.01 0.01 0.01\n")
    assert said == []
    assert s.kind[0] == GLASS and s.ior[0] == pytest.approx(1.5)
    assert np.allclose(s.tint[0], 1) and np.array_equal(albedo, [0, 0, 0])


def test_mtl_glass_transmission_filter(tmp_path):
    _, s, _, _ = _one(tmp_path, "illum 7\nNi 1.33\nTf 0.9 0.8 0.7\n")
    assert s.kind[0] == GLASS and np.allclose(s.tint[0], [0.9, 0.8, 0.7])
    assert s.ior[0] == pytest.approx(1.33)


@pytest.mark.parametrize("ni", ["0.5", "11"])
def test_mtl_ior_outside_1_10_is_a_user_error(tmp_path, ni):
    path = write_obj(tmp_path, ONE, f"newmtl m\nillum 4\nNi {ni}\n")
    with pytest.raises(UserError, match="index of refraction"):
        load_scene(path)


def test_illum_3_with_a_large_kd_is_diffuse_and_says_the_specular_lobe(tmp_path):
    scene, s, albedo, said = _one(tmp_path, "illum 3\nKs 0.9 0.9 0.9\nKd 0.6 0.5 0.4\n")
    assert s is None or s.kind[0] == DIFFUSE
    assert np.allclose(albedo, [0.6, 0.5, 0.4])
    assert len(said) == 1 and "specular" in said[0] and "'m'" in said[0], said


def test_dropped_features_said_in_one_warning_per_file(tmp_path):
    mtl = ("newmtl a\nKd 0.5 0.5 0.5\nKs 0.3 0.3 0.3\nNs 40\n"
           "newmtl b\nKd 0.5 0.5 0.5\nmap_Bump bump.png\n"
           "newmtl c\nKd 0.5 0.5 0.5\nnorm n.png\n"
           "newmtl d\nKd 0.5 0.5 0.5\nmap_d alpha.png\n")
    body = ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nv 3 0 0\nv 2 1 0\nv 4 0 0\nv 5 0 0\nv 4 1 0\n"
            "v 6 0 0\nv 7 0 0\nv 6 1 0\n"
            "usemtl a\nf 1 2 3\nusemtl b\nf 4 5 6\nusemtl c\nf 7 8 9\nusemtl d\nf 10 11 12\n")
    path = write_obj(tmp_path, body, mtl)
    scene, said = caught(lambda: load_scene(path))
    assert len(said) == 1, said
    msg = said[0]
    assert "m.obj" in msg and "\n" not in msg
    for material, what in [("a", "specular"), ("a", "Ns 40"), ("b", "bump"), ("c", "normal map"),
                           ("d", "map_d")]:
        assert re.search(rf"material '{material}': [^;]*{what}", msg), (material, what, msg)
    assert scene.surface is None
    # two files: one warning each
    other = write_obj(tmp_path, body, mtl, name="n")
    (tmp_path / "two.toml").write_text(f'[[mesh]]\nfile = "{path.name}"\n[[mesh]]\nfile = "{other.name}"\n')
    _, said = caught(lambda: load_scene(tmp_path / "two.toml"))
    assert len(said) == 2 and sum("m.obj" in s for s in said) == 1 and sum("n.obj" in s for s in said) == 1


# --------------------------------------------------------------------------- glTF / GLB

def _glb(tmp_path: Path, name="t.glb", texture=True, normals=None, patch=None, image=None,
         **pbr) -> Path:
    import PIL.Image
    import trimesh
    from trimesh.visual.material import PBRMaterial
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    kw = {} if normals is None else {"vertex_normals": normals}
    mesh = trimesh.Trimesh(v, f, process=False, **kw)
    pixels = IMAGE if image is None else image
    material = PBRMaterial(name="mat", baseColorTexture=PIL.Image.fromarray(pixels) if texture else None,
                           **{"metallicFactor": 0.0, "roughnessFactor": 0.8, **pbr})
    mesh.visual = trimesh.visual.TextureVisuals(uv=GLB_UV, material=material)
    path = tmp_path / name
    mesh.export(path)
    if patch is not None:
        data = path.read_bytes()
        length = struct.unpack("<I", data[12:16])[0]
        doc = json.loads(data[20:20 + length])
        patch(doc)
        chunk = json.dumps(doc).encode()
        chunk += b" " * (-len(chunk) % 4)
        rest = data[20 + length:]
        path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + 8 + len(chunk) + len(rest))
                         + struct.pack("<I", len(chunk)) + b"JSON" + chunk + rest)
    return path


GLB_UV = np.array([[0.0, 0.0], [1.0, 0.125], [0.75, 1.0], [0.25, 0.5]])
# factors of k / 255: trimesh keeps them as 8-bit codes
FACTOR = [51 / 255, 102 / 255, 204 / 255, 1.0]


def test_gltf_base_colour_texture_and_factor(tmp_path):
    path = _glb(tmp_path, baseColorFactor=FACTOR)
    parts, said = caught(lambda: load_mesh_file(path))
    assert said == []
    (part,) = parts
    s = part.surface
    assert (s.texture >= 0).all() and len(s.textures) == 1
    expected = np.concatenate([IMAGE, np.full((2, 3, 1), 255, np.uint8)], axis=2)
    assert np.array_equal(s.textures[0].texels, expected)
    assert s.textures[0].wrap == WRAP_REPEAT
    assert np.allclose(part.albedo, FACTOR[:3], atol=1e-6)
    uv = corner_map(parts, "uv")
    for p, want in zip([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], GLB_UV):
        assert np.allclose(uv[p], want, atol=1e-6), p


def test_gltf_clamped_sampler(tmp_path):
    def patch(doc):
        doc["samplers"] = [{"wrapS": 33071, "wrapT": 33071}]
        doc["textures"][0]["sampler"] = 0
    (part,) = load_mesh_file(_glb(tmp_path, patch=patch))
    assert part.surface.textures[0].wrap == WRAP_CLAMP


def test_gltf_metallic_smooth_is_a_mirror(tmp_path):
    path = _glb(tmp_path, texture=False, baseColorFactor=[204 / 255, 153 / 255, 102 / 255, 1],
                metallicFactor=1.0, roughnessFactor=0.0)
    (part,), said = caught(lambda: load_mesh_file(path))
    assert said == []
    assert (part.surface.kind == MIRROR).all()
    assert np.allclose(part.surface.tint, [204 / 255, 153 / 255, 102 / 255], atol=1e-6)
    assert np.array_equal(part.albedo, np.zeros_like(part.albedo))


def test_gltf_transmission_and_ior_is_glass(tmp_path):
    def patch(doc):
        doc["materials"][0]["extensions"] = {
            "KHR_materials_transmission": {"transmissionFactor": 1.0},
            "KHR_materials_ior": {"ior": 1.33}}
        doc["extensionsUsed"] = ["KHR_materials_transmission", "KHR_materials_ior"]
    path = _glb(tmp_path, texture=False, roughnessFactor=0.0, patch=patch)
    (part,), said = caught(lambda: load_mesh_file(path))
    assert said == []
    assert (part.surface.kind == GLASS).all() and np.allclose(part.surface.ior, 1.33)
    assert np.array_equal(part.albedo, np.zeros_like(part.albedo))


def test_gltf_normal_map_and_unknown_extension_are_said(tmp_path):
    import PIL.Image

    def patch(doc):
        doc["materials"][0]["extensions"] = {"KHR_materials_clearcoat": {"clearcoatFactor": 1}}
    path = _glb(tmp_path, normalTexture=PIL.Image.fromarray(IMAGE), patch=patch)
    _, said = caught(lambda: load_mesh_file(path))
    assert len(said) == 1, said
    assert "t.glb" in said[0] and "'mat'" in said[0]
    assert "normal map" in said[0] and "KHR_materials_clearcoat" in said[0], said


def test_gltf_normal_attribute_gives_smooth_normals(tmp_path):
    given = np.array([[0, 0, 1], [0.6, 0, 0.8], [0, 0.8, 0.6], [-0.6, 0, 0.8]])
    (tmp_path / "s.toml").write_text('[[mesh]]\nfile = "t.glb"\nemission = [1, 1, 1]\n')
    _glb(tmp_path, normals=given)
    scene = load_scene(tmp_path / "s.toml")
    normals = corner_map(scene, "normals")
    for p, want in zip([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], given):
        assert np.allclose(normals[p], want, atol=1e-6), p


# --------------------------------------------------------------------------- PLY

def write_ply_normals(path: Path, normals) -> Path:
    v = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    lines = ["ply", "format ascii 1.0", "element vertex 4",
             *[f"property float {c}" for c in ("x", "y", "z", "nx", "ny", "nz")],
             "element face 2", "property list uchar int vertex_indices", "end_header"]
    lines += [" ".join(str(x) for x in (*p, *n)) for p, n in zip(v, normals)]
    lines += ["3 0 1 2", "3 0 2 3"]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_ply_normals_give_smooth_normals(tmp_path):
    given = [(0, 0, 2), (1, 0, 1), (0, 3, 4), (0, 0, 1)]
    write_ply_normals(tmp_path / "n.ply", given)
    (tmp_path / "s.toml").write_text('[[mesh]]\nfile = "n.ply"\nemission = [1, 1, 1]\n')
    scene = load_scene(tmp_path / "s.toml")
    normals = corner_map(scene, "normals")
    for p, n in zip([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], given):
        n = np.asarray(n, float)
        assert np.allclose(normals[p], n / np.linalg.norm(n), atol=1e-6), p


# --------------------------------------------------------------------------- bundled scenes

# sha256 of the arrays' bytes (float32, C order) as loaded by the loader at commit 8435b31, the
# commit before the surface work: `git worktree add /tmp/old 8435b31`, then in /tmp/old
# `load_scene("<repo>/scenes/<name>.toml")` and hashlib.sha256(np.ascontiguousarray(a).tobytes())
BUNDLED = {
    "cornell_box": (32, {
        "triangles": "9712b445c57b6260a6be5dee5649d571cb4524c52545c10534c3f02c22d5609c",
        "albedo": "ec93d4b93f239bff79765790dae55755d1034a7d229ddd08bc62041ce7632440",
        "emission": "869b6731a46af17dd687b9bdb51fda614e0f11f0e6b96840539b586e7a9c06cd"}),
    "lamp_city": (9164, {
        "triangles": "63708364d1d8dc007454035d71ae61d58c2aac65354a494d8c159ff1dcd5e984",
        "albedo": "8be8b7611255902ddf82d066be747ff8e57cee5e5113f556c7e12dfc81612914",
        "emission": "71d36a265fa422290217d4f8f74266a2604b8bd981123f12263b6fd2f1b84d20"}),
}


@pytest.mark.parametrize("name", sorted(BUNDLED))
def test_bundled_scenes_load_exactly_as_before(name):
    scene = load_scene(SCENES / f"{name}.toml")
    n, digests = BUNDLED[name]
    assert scene.surface is None
    assert len(scene.triangles) == n
    for attr, digest in digests.items():
        a = np.ascontiguousarray(getattr(scene, attr))
        assert a.dtype == np.float32
        assert hashlib.sha256(a.tobytes()).hexdigest() == digest, attr


# --------------------------------------------------------------------------- Texture.lookup

RGBA = np.array([[[0, 64, 128, 0], [255, 200, 10, 51]],          # top row (v = 1)
                 [[30, 90, 250, 102], [120, 5, 180, 255]]], np.uint8)


def _weighted(weights) -> np.ndarray:
    """sum of weights[row][col] x the texel (linear rgb, alpha / 255)."""
    texel = np.concatenate([linear(RGBA[..., :3]), RGBA[..., 3:] / 255.0], axis=2)
    return np.einsum("rc,rck->k", np.asarray(weights, float), texel)


LOOKUPS = [  # (u, v), wrap, weights over [[top-left, top-right], [bottom-left, bottom-right]]
    ((0.25, 0.75), WRAP_REPEAT, [[1, 0], [0, 0]]),               # texel centres
    ((0.75, 0.25), WRAP_REPEAT, [[0, 0], [0, 1]]),
    ((0.5, 0.5), WRAP_REPEAT, [[0.25, 0.25], [0.25, 0.25]]),    # the middle
    ((0.375, 0.875), WRAP_REPEAT, [[0.75 * 0.75, 0.75 * 0.25], [0.25 * 0.75, 0.25 * 0.25]]),
    ((0.375, 0.875), WRAP_CLAMP, [[0.75, 0.25], [0, 0]]),
    ((0.0, 0.75), WRAP_REPEAT, [[0.5, 0.5], [0, 0]]),             # across the left edge
    ((0.0, 0.75), WRAP_CLAMP, [[1, 0], [0, 0]]),
    ((1.0, 0.25), WRAP_CLAMP, [[0, 0], [0, 1]]),
    ((1.0, 0.0), WRAP_REPEAT, [[0.25, 0.25], [0.25, 0.25]]),    # the corner: all four
    ((2.25, -0.25), WRAP_REPEAT, [[1, 0], [0, 0]]),              # whole periods away
    ((-3.0, 5.0), WRAP_CLAMP, [[1, 0], [0, 0]]),
]


@pytest.mark.parametrize("uv, wrap, weights", LOOKUPS)
def test_texture_lookup_is_bilinear_between_texel_centres(uv, wrap, weights):
    got = Texture(RGBA, "test", wrap).lookup(np.array([uv]))[0]
    assert np.allclose(got, _weighted(weights), atol=1e-6), (got, _weighted(weights))


def test_srgb_decoding_per_texel():
    codes = np.arange(256, dtype=np.uint8)
    tex = Texture(np.stack([codes, codes[::-1], codes, np.full(256, 255, np.uint8)], axis=1)
                  .reshape(1, 256, 4), "test")
    c = np.arange(256) / 255.0
    want = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    lin = tex.linear_rgb()[0]
    assert np.allclose(lin[:, 0], want, atol=1e-7) and np.allclose(lin[:, 1], want[::-1], atol=1e-7)
    assert lin[0, 0] == 0 and lin[255, 0] == pytest.approx(1.0)


# --------------------------------------------------------------------------- cut-outs

def test_map_d_cuts_holes_with_its_alpha_or_first_channel(tmp_path):
    """map_d's alpha channel (or its grey) becomes the texture's alpha, cutoff 0.5; without
    map_Kd a white texture carries it (times Kd)."""
    grey = np.array([[[0], [200], [90]], [[255], [10], [128]]], np.uint8)
    write_image(tmp_path / "tex.png", IMAGE)
    write_image(tmp_path / "a.png", grey)
    path = write_obj(tmp_path, FLOOR, "newmtl tex\nKd 0.5 0.5 0.5\nmap_Kd tex.png\nmap_d a.png\n")
    scene, said = caught(lambda: load_scene(path))
    assert said == []
    s = scene.surface
    floor = s.texture >= 0
    assert floor.sum() == 2 and np.allclose(s.alpha_cutoff[floor], 0.5)
    assert np.array_equal(s.textures[0].texels[..., :3], IMAGE)
    assert np.array_equal(s.textures[0].texels[..., 3], grey[..., 0])
    path = write_obj(tmp_path, FLOOR, "newmtl tex\nKd 0.5 0.5 0.5\nmap_d a.png\n", name="w")
    s = load_scene(path).surface
    assert np.array_equal(s.textures[0].texels[..., :3], np.full((2, 3, 3), 255))
    assert np.array_equal(s.textures[0].texels[..., 3], grey[..., 0])


def test_map_d_of_another_size_is_said_and_opaque(tmp_path):
    write_image(tmp_path / "tex.png", IMAGE)
    write_image(tmp_path / "a.png", np.zeros((4, 4, 1), np.uint8))
    path = write_obj(tmp_path, FLOOR, "newmtl tex\nKd 0.5 0.5 0.5\nmap_Kd tex.png\nmap_d a.png\n")
    scene, said = caught(lambda: load_scene(path))
    assert len(said) == 1 and "map_d" in said[0] and "'tex'" in said[0]
    assert not scene.surface.alpha_cutoff.any()


def test_gltf_alpha_mask_cutoff_over_the_factor_alpha(tmp_path):
    """glTF: alpha = texel alpha x baseColorFactor's alpha, a hole below alphaCutoff: our
    cutoff on the texel alpha is alphaCutoff / factor alpha."""
    path = _glb(tmp_path, baseColorFactor=[1.0, 1.0, 1.0, 0.5], alphaMode="MASK", alphaCutoff=0.3)
    (part,) = load_mesh_file(path)
    assert np.allclose(part.surface.alpha_cutoff, 0.3 / (128 / 255), rtol=1e-6)


def test_cli_renders_a_cutout(tmp_path):
    write_image(tmp_path / "a.png", np.array([[[0], [255]], [[255], [0]]], np.uint8))
    path = write_obj(tmp_path, FLOOR, "newmtl tex\nKd 0.5 0.5 0.5\nmap_d a.png\n")
    out = tmp_path / "o.exr"
    r = _cli("render", str(path), "-o", str(out), "--resolution", "16x16", "--vpls", "32", "-q")
    assert r.returncode == 0 and messages(r.stderr) == [], r.stderr


# --------------------------------------------------------------------------- CLI

FLOOR = """v -2 0 -2
v 2 0 -2
v 2 0 2
v -2 0 2
vt 0 0
vt 1 0
vt 1 1
vt 0 1
usemtl tex
f 1/1 4/4 3/3 2/2
"""


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "wspd_cl", *args], capture_output=True, text=True,
                          timeout=300)


def test_cli_renders_with_a_missing_texture_and_one_warning_line(tmp_path):
    path = write_obj(tmp_path, FLOOR, "newmtl tex\nKd 0.5 0.5 0.5\nmap_Kd gone.png\n")
    out = tmp_path / "o.png"
    r = _cli("render", str(path), "-o", str(out), "--resolution", "16x16", "--vpls", "32", "-q")
    assert r.returncode == 0, r.stderr
    assert out.is_file()
    lines = r.stderr.splitlines()
    assert all(ln.startswith("wspd-cl: warning: ") for ln in lines), r.stderr
    said = [ln for ln in lines if "gone.png" in ln]
    assert len(said) == 1 and "'tex'" in said[0], r.stderr


def test_cli_renders_a_textured_scene(tmp_path):
    write_image(tmp_path / "tex.png", IMAGE)
    path = write_obj(tmp_path, FLOOR, "newmtl tex\nKd 0.5 0.5 0.5\nmap_Kd tex.png\n")
    out = tmp_path / "o.exr"
    r = _cli("render", str(path), "-o", str(out), "--resolution", "16x16", "--vpls", "32", "-q")
    assert r.returncode == 0 and messages(r.stderr) == [], r.stderr
    from wspd_cl.images.files import read_image
    img = read_image(out)
    assert np.isfinite(img).all() and img.max() > 0


@pytest.mark.parametrize("case", [
    "garbage",
    "truncated"])
def test_cli_refuses_an_unreadable_texture_in_one_line(tmp_path, case):
    (tmp_path / "bad.png").write_bytes(b"not a png" * 20 if case == "garbage"
                                       else png_header(3, 2)[:30])
    path = write_obj(tmp_path, FLOOR, "newmtl tex\nKd 0.5 0.5 0.5\nmap_Kd bad.png\n")
    out = tmp_path / "o.png"
    r = _cli("render", str(path), "-o", str(out), "--resolution", "16x16", "--vpls", "32", "-q")
    assert r.returncode == 2, r.stderr
    lines = messages(r.stderr)
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert re.match(r"wspd-cl( render)?: error: ", lines[0]) and "bad.png" in lines[0] \
        and "'tex'" in lines[0], r.stderr
    assert not out.exists()


def test_cli_renders_a_textured_glb_as_its_texture(tmp_path):
    """A GLB of a quad textured red, green over blue, yellow, lit by an emissive quad: the
    rendered image shows each colour in its own corner (a flip of either axis shows)."""
    import PIL.Image
    import trimesh
    from trimesh.visual.material import PBRMaterial
    from wspd_cl.images.files import read_image
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    quad = trimesh.Trimesh(v, f, process=False)
    image = np.zeros((2, 2, 3), np.uint8)            # rows and columns distinct: a flip shows
    image[0, 0], image[0, 1] = (230, 20, 20), (20, 230, 20)        # top: red, green
    image[1, 0], image[1, 1] = (20, 20, 230), (230, 230, 20)       # bottom: blue, yellow
    quad.visual = trimesh.visual.TextureVisuals(
        uv=[[0, 0], [1, 0], [1, 1], [0, 1]],
        material=PBRMaterial(baseColorTexture=PIL.Image.fromarray(image), metallicFactor=0.0,
                             roughnessFactor=1.0))
    lv = np.array([[-0.3, 0.3, 1.5], [0.3, 0.3, 1.5], [0.3, -0.3, 1.5], [-0.3, -0.3, 1.5]])
    lamp = trimesh.Trimesh(lv, [[0, 1, 2], [0, 2, 3]], process=False)   # faces -z, the quad
    lamp.visual = trimesh.visual.TextureVisuals(material=PBRMaterial(
        baseColorFactor=[0, 0, 0, 255], emissiveFactor=[4.0, 4.0, 4.0], metallicFactor=0.0))
    path = tmp_path / "t.glb"
    trimesh.Scene([quad, lamp]).export(path)
    toml = tmp_path / "t.toml"
    toml.write_text('[camera]\nposition = [0.0, 0.0, 4.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 30.0\n'
                    '[[mesh]]\nfile = "t.glb"\n')
    out = tmp_path / "o.exr"
    r = _cli("render", str(toml), "-o", str(out), "--resolution", "24x24", "--vpls", "500", "-q")
    assert r.returncode == 0, r.stderr
    img = read_image(out)                             # row 0: the top of the image (+y)
    quadrants = {"top left": img[5:10, 5:10], "top right": img[5:10, 14:19],
                 "bottom left": img[14:19, 5:10], "bottom right": img[14:19, 14:19]}
    colour = {k: q.mean(axis=(0, 1)) / q.mean(axis=(0, 1)).max() for k, q in quadrants.items()}
    want = {"top left": (1, 0, 0), "top right": (0, 1, 0), "bottom left": (0, 0, 1),
            "bottom right": (1, 1, 0)}
    for k, w in want.items():            # the texture's top row is at the quad's top (v = 1)
        assert np.all((colour[k] > 0.5) == np.array(w, bool)), (k, colour[k])


def test_cli_renders_what_the_mirror_reflects(tmp_path):
    """A mirror (illum 5) in x = 0 seen obliquely reflects a red wall the camera cannot see
    directly: the mirror's pixels are red."""
    from wspd_cl.images.files import read_image
    obj = ("v 0 -1 -2\nv 0 -1 2\nv 0 3 2\nv 0 3 -2\n"          # the mirror, in x = 0
           "v -1 -3 -3\nv 7 -3 -3\nv 7 5 -3\nv -1 5 -3\n"      # the red wall, in z = -3
           "v 2 4 -1\nv 2.6 4 -1\nv 2.6 4 -0.4\n"              # a small light, facing down
           "usemtl mirror\nf 1 2 3\nf 1 3 4\nusemtl red\nf 5 6 7\nf 5 7 8\nusemtl light\nf 9 10 11\n")
    (tmp_path / "m.mtl").write_text("newmtl mirror\nKd 0 0 0\nKs 0.9 0.9 0.9\nillum 5\n"
                                    "newmtl red\nKd 0.8 0.1 0.1\n"
                                    "newmtl light\nKd 0 0 0\nKe 60 60 60\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\n" + obj)
    (tmp_path / "m.toml").write_text('[camera]\nposition = [3.0, 1.2, 3.0]\n'
                                     'look_at = [0.0, 1.0, 0.0]\nfov = 20.0\n'
                                     '[[mesh]]\nfile = "m.obj"\n')
    out = tmp_path / "o.exr"
    r = _cli("render", str(tmp_path / "m.toml"), "-o", str(out), "--resolution", "16x16",
             "--vpls", "2000", "-q")
    assert r.returncode == 0 and messages(r.stderr) == [], r.stderr
    centre = read_image(out)[6:10, 6:10].mean(axis=(0, 1))
    assert centre[0] > 0 and centre[0] > 4 * centre[1], centre


# --------------------------------------------------------------------------- review cases

def test_obj_vertex_colours_are_kept(tmp_path):
    path = tmp_path / "c.obj"
    path.write_text("v 0 0 0 1 0 0\nv 1 0 0 1 0 0\nv 0 1 0 1 0 0\nf 1 2 3\n"
                    "v 0 0 1 0 1 0\nv 1 0 1 0 1 0\nv 0 1 1 0 1 0\nf 4 5 6\n")
    parts = load_mesh_file(path)
    albedo = np.concatenate([p.albedo for p in parts])
    assert np.allclose(sorted(map(tuple, albedo)), [(0, 1, 0), (1, 0, 0)]), albedo


@pytest.mark.parametrize("mtl", ["newmtl Mat #1\nKd 0.1 0.2 0.3\n", "NEWMTL Mat #1\nKd 0.1 0.2 0.3\n"])
def test_material_names_with_hash_and_uppercase_keywords(tmp_path, mtl):
    path = write_obj(tmp_path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl Mat #1\nf 1 2 3\n", mtl)
    scene = load_scene(path)
    assert any(np.allclose(a, [0.1, 0.2, 0.3]) for a in scene.albedo), scene.albedo


def test_map_kd_scale_with_one_number_still_names_the_file(tmp_path):
    write_image(tmp_path / "tex.png", IMAGE)
    path = write_obj(tmp_path, FLOOR, "newmtl tex\nKd 0.5 0.5 0.5\nmap_Kd -s 2 2 tex.png\n")
    scene, said = caught(lambda: load_scene(path))
    assert (scene.surface.texture >= 0).sum() == 2
    assert len(said) == 1 and "-s" in said[0]


def test_bad_illum_is_a_user_error(tmp_path):
    path = write_obj(tmp_path, ONE, "newmtl m\nillum 2x\n")
    with pytest.raises(UserError, match="illum"):
        load_scene(path)


def test_instances_share_one_texture(tmp_path):
    """A TOML mesh's geometries and a file's instances that use one image upload it once."""
    write_image(tmp_path / "tex.png", IMAGE)
    body = FLOOR + "v -2 1 -2\nv 2 1 -2\nv 2 1 2\nv -2 1 2\nusemtl tex\nf 5/1 8/4 7/3 6/2\n"
    path = write_obj(tmp_path, "g a\n" + body.replace("v -2 1 -2", "g b\nv -2 1 -2"),
                     "newmtl tex\nKd 0.5 0.5 0.5\nmap_Kd tex.png\n")
    s = load_scene(path).surface
    assert (s.texture >= 0).sum() == 4 and len(s.textures) == 1


def test_texture_without_coordinates_is_dropped_entirely(tmp_path):
    write_image(tmp_path / "tex.png", np.concatenate([IMAGE, np.zeros((2, 3, 1), np.uint8)], 2))
    path = write_obj(tmp_path, ONE, "newmtl m\nmap_Kd tex.png\nmap_d tex.png\n")
    scene, said = caught(lambda: load_scene(path))
    assert scene.surface is None and any("texture coordinates" in s for s in said)
