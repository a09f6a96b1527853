"""Fuzzing of the inputs: malformed scene and mesh files and absurd parameters. Whatever the
input, `wspd-cl render` either renders (exit 0, the image written) or refuses with one line on
stderr, exit 2, no traceback and nothing written; the scene loader raises only UserError."""
import random
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import SCENES, exit_code
from wspd_cl.base.errors import UserError
from wspd_cl.scene.loader import load_scene

CORNELL_TOML = (SCENES / "cornell_box.toml").read_text().replace(
    '"cornell_box/', f'"{SCENES.as_posix()}/cornell_box/')
MESHES = [SCENES / "cornell_box" / "cornell_box.obj", SCENES / "sphere_hall" / "lights_warm.ply",
          SCENES / "stress" / "meshes" / "slat_comb.obj"]
TOKENS = ["nan", "inf", "-1", "0", "1e400", "-1e30", "1e30", '"x"', "[]", "[1, 2]", "{}",
          "true", "[[mesh]]", "[camera]", "=", "\n", "[", "]", '"', "#", "file = 3", "\x00", "é"]
FUZZ = settings(max_examples=30, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def _render_or_refuse(tmp_path, capsys, scene_path, *extra):
    out = tmp_path / "out.png"
    out.unlink(missing_ok=True)
    code = exit_code(["render", str(scene_path), "-o", str(out), "--resolution", "4x4",
                       "--vpls", "8", "-q", *extra])
    err = capsys.readouterr().err
    assert code in (0, 2), err
    errors = [ln for ln in err.splitlines() if not ln.startswith("wspd-cl: warning:")]
    if code == 2:
        assert len(errors) == 1 and re.match(r"wspd-cl( render)?: error: ", errors[0]), err
        assert "Traceback" not in err and not out.exists()
    else:
        assert not errors and out.is_file()
    return code


def _mutate(text: str, rnd: random.Random, edits: int) -> str:
    for _ in range(edits):
        i = rnd.randrange(len(text) + 1)
        kind = rnd.randrange(4)
        if kind == 0:                                   # delete a slice
            text = text[:i] + text[i + rnd.randrange(1, 40):]
        elif kind == 1:                                 # insert a token
            text = text[:i] + rnd.choice(TOKENS) + text[i:]
        elif kind == 2:                                 # replace a value after an '='
            lines = text.splitlines()
            k = rnd.randrange(len(lines)) if lines else 0
            if lines and "=" in lines[k]:
                lines[k] = lines[k].split("=")[0] + "= " + rnd.choice(TOKENS)
            text = "\n".join(lines)
        else:                                           # duplicate a line
            lines = text.splitlines() or [""]
            k = rnd.randrange(len(lines))
            text = "\n".join(lines[:k + 1] + lines[k:])
    return text


@FUZZ
@given(seed=st.integers(0, 2**32 - 1), edits=st.integers(1, 4))
def test_mutated_scene_files_render_or_refuse(tmp_path, capsys, seed, edits):
    path = tmp_path / "scene.toml"
    path.write_text(_mutate(CORNELL_TOML, random.Random(seed), edits), encoding="utf-8")
    _render_or_refuse(tmp_path, capsys, path)


@FUZZ
@given(data=st.binary(max_size=300))
def test_random_bytes_as_a_scene_file_are_refused(tmp_path, capsys, data):
    path = tmp_path / "scene.toml"
    path.write_bytes(data)
    _render_or_refuse(tmp_path, capsys, path)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(mesh=st.sampled_from(MESHES), seed=st.integers(0, 2**32 - 1), cut=st.floats(0, 1),
       flips=st.integers(0, 20), suffix=st.sampled_from([None, ".obj", ".ply", ".glb", ".stl", ".off"]))
def test_damaged_mesh_files_load_or_raise_user_error(tmp_path, mesh, seed, cut, flips, suffix):
    """Truncated files and files with flipped bytes (under their own or another suffix)."""
    data = bytearray(mesh.read_bytes())
    data = data[:max(1, int(len(data) * cut))] if cut < 1 else data
    rng = np.random.default_rng(seed)
    for i in rng.integers(0, len(data), flips):
        data[i] = int(rng.integers(0, 256))
    path = tmp_path / f"damaged{suffix or mesh.suffix}"
    path.write_bytes(bytes(data))
    try:
        scene = load_scene(path)
    except UserError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    assert len(scene.triangles) > 0 and np.isfinite(scene.triangles).all()
    assert (scene.albedo >= 0).all() and (scene.albedo <= 1).all() and (scene.emission >= 0).all()


OPTIONS = {  # option -> the method it needs
    "--vpls": None, "--max-bounces": None, "--seed": None, "--clamp": None, "--exposure": None,
    "--eps": "wspd", "--error": "lightcuts", "--max-cut": "lightcuts", "--resolution": None}
ABSURD = ["nan", "inf", "-inf", "-1", "0", "1e30", "-1e30", "1e400", "abc", "", "1x1", "0x5",
          "3.5", "9" * 30]


@pytest.mark.parametrize("option", sorted(OPTIONS))
@pytest.mark.parametrize("value", ABSURD)
def test_absurd_parameters_render_or_refuse(tmp_path, capsys, option, value):
    method = OPTIONS[option]
    extra = ["--method", method] if method else []
    # the helper's own --resolution / --vpls come first, so the fuzzed value wins
    _render_or_refuse(tmp_path, capsys, SCENES / "cornell_box.toml", *extra, option, value)


# --------------------------------------------------------------------------- textures and normals

FLOOR_OBJ = """mtllib m.mtl
v -2 0 -2
v 2 0 -2
v 2 0 2
v -2 0 2
v 0 1 0
v 1 1 0
v 0 1 1
vt 0 0
vt 1 0
vt 1 1
vt 0 1
usemtl tex
f 1/1 4/4 3/3 2/2
usemtl light
f 5/1 6/2 7/3
"""


def _png_bytes(tmp_path) -> bytes:
    import OpenImageIO as oiio
    p = tmp_path / "source.png"
    pixels = np.random.default_rng(1).integers(0, 256, (16, 12, 3), dtype=np.uint8)
    out = oiio.ImageOutput.create(str(p))
    out.open(str(p), oiio.ImageSpec(12, 16, 3, oiio.UINT8))
    out.write_image(pixels)
    out.close()
    return p.read_bytes()


def _load_textured(tmp_path, name: str, data: bytes):
    """load_scene of a floor whose map_Kd is `name` holding data: a one-line UserError naming
    the file and the material, or a scene (a texture read, or the factor colour with a warning)."""
    import warnings
    (tmp_path / name).write_bytes(data)
    (tmp_path / "m.mtl").write_text(f"newmtl tex\nKd 0.5 0.5 0.5\nmap_Kd {name}\n"
                                    "newmtl light\nKd 0 0 0\nKe 5 5 5\n")
    (tmp_path / "m.obj").write_text(FLOOR_OBJ)
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        try:
            scene = load_scene(tmp_path / "m.obj")
        except UserError as exc:
            msg = str(exc)
            assert "\n" not in msg and name in msg and "'tex'" in msg, msg
            return None
    if scene.surface is None:        # the factor colour: only when the file was not there
        assert any(name in str(w.message) for w in said)
    else:
        (tex,) = scene.surface.textures
        assert tex.texels.dtype == np.uint8 and tex.texels.ndim == 3 and tex.texels.shape[2] == 4
    return scene


@pytest.mark.parametrize("case", ["truncated", "random bytes", "zero bytes", "png named jpg",
                                  "png named tga", "png named exr", "flipped bytes"])
def test_damaged_texture_files_refuse_in_one_line_or_load(tmp_path, capsys, case):
    png = _png_bytes(tmp_path)
    rng = np.random.default_rng(7)
    name, data = {
        "truncated": ("t.png", png[:len(png) // 2]),
        "random bytes": ("t.png", rng.integers(0, 256, 500, dtype=np.uint8).tobytes()),
        "zero bytes": ("t.png", b""),
        "png named jpg": ("t.jpg", png),
        "png named tga": ("t.tga", png),
        "png named exr": ("t.exr", png),
        "flipped bytes": ("t.png", bytes(b ^ 0x5A if i % 97 == 50 else b for i, b in enumerate(png))),
    }[case]
    _load_textured(tmp_path, name, data)
    _render_or_refuse(tmp_path, capsys, tmp_path / "m.obj")


@FUZZ
@given(cut=st.floats(0, 1), flips=st.integers(0, 30), seed=st.integers(0, 2**32 - 1))
def test_fuzzed_texture_files_refuse_in_one_line_or_load(tmp_path, cut, flips, seed):
    data = bytearray(_png_bytes(tmp_path))
    data = data[:int(len(data) * cut)]
    rng = np.random.default_rng(seed)
    for i in rng.integers(0, max(1, len(data)), flips if data else 0):
        data[i] = int(rng.integers(0, 256))
    _load_textured(tmp_path, "t.png", bytes(data))


NORMAL_VALUES = ["0 0 0", "nan nan nan", "nan 0 1", "inf 0 0", "0 -inf 1", "1e39 0 0",
                 "1e30 1e30 0", "1e-30 0 0", "0 0 1", "0.3 -0.4 2", "-1 -1 -1"]


def _usable(words: str) -> bool:
    """Whether a normal (as written) survives float32 and has a length >= 1e-8."""
    with np.errstate(over="ignore"):
        v = np.asarray([float(w) for w in words.split()], dtype=np.float32).astype(np.float64)
    return bool(np.isfinite(v).all() and np.linalg.norm(v) >= 1e-8)


def _check_normals(scene, given: dict):
    """given: {vertex position: normal as written}. Each triangle is smooth with the normalised
    file normals when all its corners' normals are usable, else flat (all zero)."""
    assert np.isfinite(scene.triangles).all()
    normals = np.zeros(scene.triangles.shape, np.float32) if scene.surface is None \
        else scene.surface.normals
    assert np.isfinite(normals).all()
    lengths = np.linalg.norm(normals.astype(np.float64), axis=2)
    assert (np.isclose(lengths, 1, atol=1e-5) | (lengths == 0)).all()
    for tri, n in zip(scene.triangles, normals):
        words = [given.get(tuple(float(x) for x in p)) for p in tri]
        if None in words:                                  # the emitter
            assert not n.any()
        elif all(_usable(w) for w in words):
            for w, got in zip(words, n):
                v = np.asarray([float(x) for x in w.split()], np.float32).astype(np.float64)
                assert np.allclose(got, v / np.linalg.norm(v), atol=1e-5), (w, got)
        else:
            assert not n.any(), (words, n)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(picks=st.lists(st.sampled_from(NORMAL_VALUES), min_size=6, max_size=6))
def test_damaged_obj_normals_load_flat_where_unusable(tmp_path, picks):
    import warnings
    positions = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (2, 0, 0), (3, 0, 0), (2, 1, 0)]
    lines = [f"v {x} {y} {z}" for x, y, z in positions]
    lines += [f"vn {w}" for w in picks]
    lines += ["f 1//1 2//2 3//3", "f 4//4 5//5 6//6", "v 0 5 0", "v 1 5 0", "v 0 5 1", "f 7 8 9"]
    (tmp_path / "n.obj").write_text("\n".join(lines) + "\n")
    (tmp_path / "s.toml").write_text('[[mesh]]\nfile = "n.obj"\nemission = [1, 1, 1]\n')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = load_scene(tmp_path / "s.toml")
    _check_normals(scene, {tuple(map(float, p)): w for p, w in zip(positions, picks)})


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(picks=st.lists(st.sampled_from(NORMAL_VALUES), min_size=4, max_size=4))
def test_damaged_ply_normals_load_flat_where_unusable(tmp_path, picks):
    import warnings
    positions = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    lines = ["ply", "format ascii 1.0", "element vertex 4"]
    lines += [f"property float {c}" for c in ("x", "y", "z", "nx", "ny", "nz")]
    lines += ["element face 2", "property list uchar int vertex_indices", "end_header"]
    lines += [f"{x} {y} {z} {w}" for (x, y, z), w in zip(positions, picks)]
    lines += ["3 0 1 2", "3 0 2 3"]
    (tmp_path / "n.ply").write_text("\n".join(lines) + "\n")
    (tmp_path / "s.toml").write_text('[[mesh]]\nfile = "n.ply"\nemission = [1, 1, 1]\n')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = load_scene(tmp_path / "s.toml")
    _check_normals(scene, {tuple(map(float, p)): w for p, w in zip(positions, picks)})
