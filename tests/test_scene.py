"""Scene loading: TOML over mesh files, bare mesh files with their materials, strict validation."""
import numpy as np
import pytest
import trimesh
from trimesh.visual.material import PBRMaterial

from conftest import SCENES, messages
from wspd_cl.cli import main
from wspd_cl.base.errors import UserError
from wspd_cl.scene.loader import load_scene, triangle_areas

OBJ = """mtllib m.mtl
v 0 0 0
v 1 0 0
v 1 0 1
v 0 0 1
v 0.2 0.9 0.2
v 0.2 0.9 0.4
v 0.4 0.9 0.4
usemtl floor
f 1 4 3
f 1 3 2
usemtl lamp
f 5 6 7
"""
MTL = "newmtl floor\nKd 0.6 0.3 0.1\nnewmtl lamp\nKd 0.5 0.5 0.5\nKe 4 5 6\n"


@pytest.fixture
def obj_file(tmp_path):
    (tmp_path / "m.mtl").write_text(MTL)
    path = tmp_path / "m.obj"
    path.write_text(OBJ)
    return path


def test_cornell_box_loads_with_materials():
    scene = load_scene(SCENES / "cornell_box.toml")
    assert len(scene.triangles) == 32
    assert scene.resolution == (256, 256) and scene.settings.vpl_count == 50000 and scene.spp == 1
    emitters = scene.emitter_mask
    np.testing.assert_allclose(scene.emission[emitters][0], [17, 12, 4])
    n = np.cross(*(scene.triangles[emitters][:, i] - scene.triangles[emitters][:, 0] for i in (1, 2)))
    assert (n[:, 1] < 0).all()                                  # the light faces down
    red = np.isclose(scene.albedo, [0.63, 0.065, 0.05], atol=1e-6).all(axis=1)
    assert red.sum() == 2 and scene.triangles[red][:, :, 0].min() > 500   # red wall at x ~ 550


def test_sphere_hall_is_large_with_several_lights():
    scene = load_scene(SCENES / "sphere_hall.toml")
    assert len(scene.triangles) >= 100_000
    assert len(np.unique(scene.emission[scene.emitter_mask], axis=0)) >= 3
    assert scene.emitter_mask.sum() >= 8


def test_obj_mtl_materials(obj_file):
    scene = load_scene(obj_file)
    lamp = scene.emitter_mask
    assert lamp.sum() == 1
    np.testing.assert_allclose(scene.emission[lamp][0], [4, 5, 6])    # Ke arrives as strings
    np.testing.assert_allclose(scene.albedo[~lamp], [[0.6, 0.3, 0.1]] * 2)
    np.testing.assert_allclose(triangle_areas(scene.triangles).sum(), 1 + 0.02, rtol=1e-6)
    # default camera frames the bounds from +z
    assert scene.camera.position[2] > scene.bounds[1][2]


def test_gltf_materials(tmp_path):
    box = trimesh.creation.box()
    box.visual = trimesh.visual.TextureVisuals(
        material=PBRMaterial(baseColorFactor=[0.2, 0.4, 0.6, 1.0], emissiveFactor=[1.0, 2.0, 3.0]))
    path = tmp_path / "b.glb"
    box.export(path)
    scene = load_scene(path)
    assert len(scene.triangles) == 12
    np.testing.assert_allclose(scene.albedo, np.tile([0.2, 0.4, 0.6], (12, 1)), atol=1 / 255)
    np.testing.assert_allclose(scene.emission, np.tile([1, 2, 3], (12, 1)))


def test_toml_overrides_and_transform(tmp_path):
    trimesh.creation.box().export(tmp_path / "b.ply")
    (tmp_path / "s.toml").write_text("""
[camera]
position = [0, 0, 10]
look_at = [0, 0, 0]
[image]
spp = 9
[render]
vpls = 100
clamp = 0.05
[[mesh]]
file = "b.ply"
transform = [[2, 0, 0, 5], [0, 2, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]]
albedo = [0.1, 0.2, 0.3]
emission = [1, 1, 1]
""")
    scene = load_scene(tmp_path / "s.toml")
    lo, hi = scene.bounds
    np.testing.assert_allclose(lo, [4, -1, -1])
    np.testing.assert_allclose(hi, [6, 1, 1])
    assert scene.settings.vpl_count == 100 and scene.settings.clamp == 0.05 and scene.spp == 9
    np.testing.assert_allclose(scene.albedo, np.tile([0.1, 0.2, 0.3], (12, 1)))


def test_zero_area_triangles_are_dropped_with_a_warning(tmp_path, obj_file):
    text = OBJ + "usemtl floor\nf 1 1 2\nf 1 2 2\n"
    obj_file.write_text(text)
    with pytest.warns(UserWarning, match="dropped 2 zero-area"):
        scene = load_scene(obj_file)
    assert len(scene.triangles) == 3


BAD_TOML = {
    "malformed": ("[camera\nposition = [1, 2, 3]", "malformed TOML"),
    "unknown table": ('[lights]\nx = 1\n[[mesh]]\nfile = "b.ply"', "unknown table 'lights'"),
    "unknown key": ('[camera]\nposition = [0,0,5]\nlook_at = [0,0,0]\nfocus = 3\n'
                    '[[mesh]]\nfile = "b.ply"', "unknown key 'focus'"),
    "wrong type": ('[render]\nvpls = "many"\n[[mesh]]\nfile = "b.ply"', "vpls: expected an integer"),
    "vec length": ('[camera]\nposition = [0, 0]\nlook_at = [0,0,0]\n[[mesh]]\nfile = "b.ply"',
                   "position: expected a list of 3 numbers"),
    "nan": ('[camera]\nposition = [0, 0, nan]\nlook_at = [0,0,0]\n[[mesh]]\nfile = "b.ply"',
            "must be finite"),
    "no mesh": ("[render]\nvpls = 10\n", "no [[mesh]] entries"),
    "missing mesh": ('[[mesh]]\nfile = "nope.obj"', "nope.obj: mesh file not found"),
    "zero vpls": ('[render]\nvpls = 0\n[[mesh]]\nfile = "b.ply"', "vpls must be positive"),
    "bad resolution": ('[image]\nresolution = [0, 10]\n[[mesh]]\nfile = "b.ply"',
                       "resolution must be positive"),
    "huge resolution": ('[image]\nresolution = [100000, 100000]\n[[mesh]]\nfile = "b.ply"',
                        "larger than"),
    "zero spp": ('[image]\nspp = 0\n[[mesh]]\nfile = "b.ply"', "[image] spp must be an integer"),
    "huge spp": ('[image]\nspp = 1000\n[[mesh]]\nfile = "b.ply"', "from 1 to 256, got 1000"),
    "float spp": ('[image]\nspp = 4.0\n[[mesh]]\nfile = "b.ply"', "spp: expected an integer"),
    "bad camera": ('[camera]\nposition = [0,0,0]\nlook_at = [0,0,0]\n[[mesh]]\nfile = "b.ply"',
                   "position and look_at coincide"),
    "no emitter": ('[[mesh]]\nfile = "b.ply"\nalbedo = [0.5, 0.5, 0.5]', "no emitter"),
    "float32 overflow": ('[[mesh]]\nfile = "b.ply"\nemission = [1, 1, 1]\n'
                         'transform = [[1e39, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]',
                         "coordinates beyond"),
    "projective transform": ('[[mesh]]\nfile = "b.ply"\nemission = [1, 1, 1]\n'
                             'transform = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]',
                             "must be affine"),
    "albedo > 1": ('[[mesh]]\nfile = "b.ply"\nalbedo = [2, 0.5, 0.5]\nemission = [1, 1, 1]',
                   "albedo must lie in [0, 1]"),
}


def assert_cli_refuses(path, expected, capsys):
    """`wspd-cl render path`: exit 2, one line naming the file and the problem, nothing written."""
    before = set(path.parent.iterdir())
    out = path.parent / "out.png"
    assert main(["render", str(path), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert len(messages(err)) == 1 and "Traceback" not in err, err
    assert expected in err and str(path.parent) in err, err
    assert set(path.parent.iterdir()) == before


@pytest.mark.parametrize("case", sorted(BAD_TOML))
def test_bad_toml_is_a_one_line_error(tmp_path, case, capsys):
    text, expected = BAD_TOML[case]
    trimesh.creation.box().export(tmp_path / "b.ply")
    path = tmp_path / "s.toml"
    path.write_text(text + ("\nemission = [1, 1, 1]" if case in ("unknown key", "wrong type",
                    "vec length", "nan", "zero vpls", "bad resolution", "huge resolution",
                    "bad camera") else ""))
    assert_cli_refuses(path, expected, capsys)


BAD_MESH = {
    "nan vertex": ("v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "NaN or infinite"),
    "inf vertex": ("v 0 0 0\nv 1 inf 0\nv 0 1 0\nf 1 2 3\n", "NaN or infinite"),
    "face index": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "refers to vertex 9, but the file declares 3"),
    "empty": ("", "holds no triangles"),
    "garbage": (bytes(range(256)) * 8, "binary data"),
}


@pytest.mark.parametrize("case", sorted(BAD_MESH))
def test_bad_mesh_is_a_one_line_error(tmp_path, case, capsys):
    content, expected = BAD_MESH[case]
    path = tmp_path / "m.obj"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    assert_cli_refuses(path, expected, capsys)


@pytest.mark.parametrize("suffix", [".ply", ".glb", ".stl"])
def test_garbage_binary_formats(tmp_path, suffix, capsys):
    path = tmp_path / f"g{suffix}"
    path.write_bytes(np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8).tobytes())
    assert_cli_refuses(path, str(path), capsys)


def test_missing_scene_and_unknown_suffix(tmp_path):
    with pytest.raises(UserError, match="scene file not found"):
        load_scene(tmp_path / "none.toml")
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(UserError, match="not a scene"):
        load_scene(tmp_path / "x.txt")


def test_lamp_city_has_many_lights():
    scene = load_scene(SCENES / "lamp_city.toml")
    lamps = scene.triangles[scene.emitter_mask]
    assert len(lamps) >= 200                                  # >= 100 area lights
    n = np.cross(lamps[:, 1] - lamps[:, 0], lamps[:, 2] - lamps[:, 0])
    assert (n[:, 1] < 0).all()                                # they shine down
    lo, hi = scene.bounds
    assert (hi - lo)[[0, 2]].min() >= 100                     # spread through a large space
