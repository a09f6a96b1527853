"""Files render as their formats specify (issue 39's loader items): a mirroring transform keeps
the front faces, glTF's factors are exact and its emissive strength applies, a 16-bit grey PNG
and a floating-point texture keep their values. Each test fails on the loader before the fix."""

import numpy as np
import PIL.Image
import pytest

from test_materials import IMAGE, _glb, caught, corner_map, write_image, write_obj
from wspd_cl.scene.loader import load_mesh_file, load_scene
from wspd_cl.base.settings import RenderSettings
from wspd_cl.scene.materials import _pil_texture
from wspd_cl.scene.surface import SRGB_TABLE, Surface


def winding_normals(triangles) -> np.ndarray:
    t = np.asarray(triangles, dtype=np.float64)
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def emitter_normals(scene) -> np.ndarray:
    return winding_normals(scene.triangles[scene.emitter_mask])


def toml_with_transform(tmp_path, m: np.ndarray) -> object:
    rows = ", ".join("[" + ", ".join(f"{x:g}" for x in r) + "]" for r in m)
    (tmp_path / "s.toml").write_text(f'[[mesh]]\nfile = "m.obj"\ntransform = [{rows}]\n')
    return load_scene(tmp_path / "s.toml")


SMOOTH_TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 0 1\nvn 0 0 1\nvt 0 0\nvt 1 0\nvt 0 1\n" \
             "usemtl m\nf 1/1/1 2/2/2 3/3/3\n"


def test_a_mirroring_toml_transform_keeps_the_emitters_side(tmp_path):
    """The OBJ's light faces -y (it lights what is below it). Mirrored in x it must still face
    -y: a mirror image of a downlight is a downlight. Its normals and uvs follow the corners."""
    write_image(tmp_path / "c.png", IMAGE)
    write_obj(tmp_path, SMOOTH_TRI, "newmtl m\nKd 1 1 1\nmap_Kd c.png\n")
    plain = toml_with_transform(tmp_path, np.eye(4))
    assert np.allclose(emitter_normals(plain), [0, -1, 0])
    for m in (np.diag([-1.0, 1, 1, 1]), np.diag([1.0, 1, -2, 1]), np.diag([-1.0, -1, -1, 1])):
        assert np.linalg.det(m) < 0
        scene = toml_with_transform(tmp_path, m)
        want = winding_normals(plain.triangles[plain.emitter_mask] @ m[:3, :3].T)
        assert np.allclose(emitter_normals(scene), -want), m   # the winding flipped with m
        assert np.allclose(emitter_normals(scene) @ [0, -np.sign(m[1, 1]), 0], 1)
        # shading normals and uvs stay with their corners
        normals, uv = corner_map(scene, "normals"), corner_map(scene, "uv")
        for p, t in {(0, 0, 0): (0, 0), (1, 0, 0): (1, 0), (0, 1, 0): (0, 1)}.items():
            q = tuple(round(float(x), 5) + 0.0 for x in m[:3, :3] @ np.asarray(p, float))
            assert np.allclose(uv[q], t), (p, q)
            assert np.allclose(normals[q], [0, 0, np.sign(m[2, 2])])


def test_mirrors_is_a_negative_determinant():
    from wspd_cl.scene.loader import mirrors
    assert mirrors(np.diag([-1.0, 1, 1, 1])) and mirrors(np.diag([-1.0, -1, -1]))
    assert not mirrors(np.diag([-1.0, -1, 1, 1])) and not mirrors(np.eye(4))   # a rotation


def test_a_mirroring_gltf_node_keeps_the_front_faces(tmp_path):
    """A glTF node with scale (-1, 1, 1) over a quad facing +z: the instance still faces +z."""
    def patch(doc):
        doc["nodes"][0]["scale"] = [-1, 1, 1]
    (part,) = load_mesh_file(_glb(tmp_path, texture=False, patch=patch))
    assert np.allclose(winding_normals(part.triangles), [0, 0, 1])
    (plain,) = load_mesh_file(_glb(tmp_path, name="p.glb", texture=False))
    assert np.allclose(winding_normals(plain.triangles), [0, 0, 1])


def exact_factor(factor):
    """A patch that writes baseColorFactor into the file's JSON as given (trimesh's own export
    writes it rounded to 8 bits)."""
    def patch(doc):
        doc["materials"][0]["pbrMetallicRoughness"]["baseColorFactor"] = factor
    return patch


def test_gltf_base_colour_factor_is_exact(tmp_path):
    """trimesh rounds baseColorFactor to 8 bits ([0.01, 0.5, 0.001] becomes [3, 128, 0] / 255,
    18 % off and one channel zeroed): the loader takes the JSON's value."""
    factor = [0.01, 0.5, 0.001, 1.0]
    (part,) = load_mesh_file(_glb(tmp_path, texture=False, patch=exact_factor(factor)))
    np.testing.assert_allclose(part.albedo, np.tile(factor[:3], (2, 1)), rtol=1e-12)
    (textured,) = load_mesh_file(_glb(tmp_path, name="t2.glb", patch=exact_factor(factor)))
    np.testing.assert_allclose(textured.albedo[:, :3], np.tile(factor[:3], (2, 1)), rtol=1e-12)


def test_gltf_mirror_tint_and_mask_alpha_are_exact(tmp_path):
    tint = [0.9, 0.013, 0.5, 1.0]
    (mirror,) = load_mesh_file(_glb(tmp_path, texture=False, metallicFactor=1.0,
                                    roughnessFactor=0.0, patch=exact_factor(tint)))
    np.testing.assert_allclose(mirror.surface.tint, np.tile(tint[:3], (2, 1)), rtol=1e-6)
    masked = [0.5, 0.5, 0.5, 0.3]
    (part,) = load_mesh_file(_glb(tmp_path, name="m.glb", alphaMode="MASK", alphaCutoff=0.25,
                                  patch=exact_factor(masked)))
    np.testing.assert_allclose(part.surface.alpha_cutoff, 0.25 / 0.3, rtol=1e-6)


def test_gltf_emissive_strength_multiplies_the_emission(tmp_path):
    def patch(doc):
        m = doc["materials"][0]
        m["emissiveFactor"] = [1.0, 0.5, 0.25]
        m.setdefault("extensions", {})["KHR_materials_emissive_strength"] = {
            "emissiveStrength": 40.0}
        doc.setdefault("extensionsUsed", []).append("KHR_materials_emissive_strength")
    parts, said = caught(lambda: load_mesh_file(_glb(tmp_path, texture=False, patch=patch)))
    (part,) = parts
    np.testing.assert_allclose(part.emission, np.tile([40.0, 20.0, 10.0], (2, 1)))
    assert not any("emissive_strength" in s for s in said)


def test_a_16_bit_grey_png_keeps_its_values(tmp_path):
    """Pillow opens a 16-bit greyscale PNG as "I;16" (or "I"); its conversion to RGBA clipped
    every texel to white."""
    grey = np.array([[0, 1000, 30000], [65535, 12850, 257]], np.uint16)
    path = tmp_path / "g.png"
    PIL.Image.fromarray(grey).save(path)
    image = PIL.Image.open(path)
    assert image.mode.startswith("I")
    texture = _pil_texture(image, "g.png", "m", 0)
    want = np.round(grey / 257.0).astype(np.uint8)
    assert np.array_equal(texture.texels[..., 0], want)
    assert np.array_equal(texture.texels[..., 1], want) and (texture.texels[..., 3] == 255).all()


def test_a_float_texture_is_linear(tmp_path):
    """An EXR map_Kd holds linear values: 0.5 is an albedo of 0.5 (it was 0.216, decoded as
    sRGB), and values above 1 are clipped with a warning."""
    values = np.array([[[0.5, 0.25, 0.0], [1.0, 0.04, 0.75]],
                       [[0.001, 0.9, 0.3], [2.0, 0.5, 0.5]]], np.float32)
    import OpenImageIO as oiio
    path = tmp_path / "lin.exr"
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(2, 2, 3, oiio.FLOAT))
    out.write_image(values)
    out.close()
    body = "v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nusemtl m\nf 1/1 2/2 3/3\n"
    write_obj(tmp_path, body, "newmtl m\nKd 1 1 1\nmap_Kd lin.exr\n")
    (tmp_path / "s.toml").write_text('[[mesh]]\nfile = "m.obj"\n')
    scene, said = caught(lambda: load_scene(tmp_path / "s.toml"))
    (texture,) = scene.surface.textures
    decoded = texture.linear_rgb()
    step = np.diff(SRGB_TABLE).max()
    assert np.abs(decoded - np.clip(values, 0, 1)).max() <= step / 2 + 1e-7
    assert abs(decoded[0, 0, 0] - 0.5) < 0.005
    assert any("above 1 clipped" in s and "lin.exr" in s for s in said)
    # an 8-bit texture still reads as sRGB codes
    write_image(tmp_path / "c.png", IMAGE)
    write_obj(tmp_path, body, "newmtl m\nKd 1 1 1\nmap_Kd c.png\n", name="c")
    (tmp_path / "c.toml").write_text('[[mesh]]\nfile = "c.obj"\n')
    assert np.array_equal(load_scene(tmp_path / "c.toml").surface.textures[0].texels[..., :3],
                          IMAGE)


def test_linear_to_srgb8_picks_the_nearest_code():
    from wspd_cl.scene.surface import linear_to_srgb8
    rng = np.random.default_rng(0)
    c = rng.uniform(0, 1, 5000)
    codes = linear_to_srgb8(c)
    err = np.abs(SRGB_TABLE[codes] - c)
    for k in (-1, 1):
        other = np.clip(codes.astype(int) + k, 0, 255)
        assert (err <= np.abs(SRGB_TABLE[other] - c) + 1e-12).all()
    assert np.array_equal(linear_to_srgb8(SRGB_TABLE), np.arange(256))


# --------------------------------------------------------------------------- wrap modes per axis

def test_texture_lookup_wraps_each_axis_its_own_way():
    """Mirrored repeat reverses every other period; u and v each take their own mode. RGBA is
    2 x 2: at u = -0.25 repeat reads column 1 and mirrored repeat column 0; at u = 1.25 the
    other way round; clamp reads the edge column."""
    from test_materials import RGBA, _weighted
    from wspd_cl.scene.surface import CLAMP, MIRRORED, REPEAT, Texture, wrap_code
    top_left, top_right = [[1, 0], [0, 0]], [[0, 1], [0, 0]]
    cases = [((-0.25, 0.75), wrap_code(REPEAT, REPEAT), top_right),
             ((-0.25, 0.75), wrap_code(MIRRORED, REPEAT), top_left),
             ((1.25, 0.75), wrap_code(MIRRORED, REPEAT), top_right),
             ((1.25, 0.75), wrap_code(REPEAT, REPEAT), top_left),
             ((-0.25, 0.75), wrap_code(CLAMP, REPEAT), top_left),
             ((0.25, 1.25), wrap_code(REPEAT, MIRRORED), top_left),     # v past the top: row 0
             ((0.25, 1.25), wrap_code(REPEAT, REPEAT), [[0, 0], [1, 0]]),
             ((0.25, -0.25), wrap_code(CLAMP, MIRRORED), [[0, 0], [1, 0]]),
             ((2.25 + 4, 0.75), wrap_code(MIRRORED, CLAMP), top_left)]  # whole periods (2n)
    for uv, wrap, weights in cases:
        got = Texture(RGBA, "test", wrap).lookup(np.array([uv]))[0]
        assert np.allclose(got, _weighted(weights), atol=1e-6), (uv, wrap)


def test_gltf_samplers_set_each_axis_and_mirrored_repeat(tmp_path):
    from wspd_cl.scene.surface import CLAMP, MIRRORED, REPEAT, wrap_code
    for s, t in ((33648, 33071), (10497, 33648), (33648, 33648)):
        def patch(doc, s=s, t=t):
            doc["samplers"] = [{"wrapS": s, "wrapT": t}]
            doc["textures"][0]["sampler"] = 0
        parts, said = caught(lambda: load_mesh_file(_glb(tmp_path, patch=patch)))
        modes = {10497: REPEAT, 33071: CLAMP, 33648: MIRRORED}
        assert parts[0].surface.textures[0].wrap == wrap_code(modes[s], modes[t])
        assert said == []


@pytest.mark.parametrize("modes", [("mirrored", "mirrored"), ("clamp", "mirrored"),
                                   ("mirrored", "repeat")])
def test_the_kernels_wrap_each_axis_as_the_lookup(dev, modes):
    """The G-buffer's albedo of a textured wall whose uvs run to 2.7: the kernel's lookup is
    Texture.lookup's in every mode (kernels/include/common.h: texel_offset)."""
    from test_surface_kernels import _gbuffer, _plane_hits, _textured_wall
    from wspd_cl.scene.surface import CLAMP, MIRRORED, REPEAT, wrap_code
    code = {"repeat": REPEAT, "clamp": CLAMP, "mirrored": MIRRORED}
    scene, texture = _textured_wall(wrap_code(code[modes[0]], code[modes[1]]), 2.7)
    g = _gbuffer(dev, scene)
    hits, _ = _plane_hits(scene, [0, 0, 0], np.array([0, 0, 1.0]))
    on_wall = (np.abs(hits[:, :2]) < 1.95).all(axis=1)
    uv = (hits[on_wall, :2] + 2) / 4 * 2.7
    expected = texture.lookup(uv)[:, :3] * np.float32([0.9, 0.6, 0.3])
    np.testing.assert_allclose(g.albedo[on_wall, :3], expected, rtol=2e-3, atol=2e-4)


def test_the_truth_takes_one_wrap_mode_for_both_axes():
    pytest.importorskip("mitsuba", reason="needs Mitsuba 3: pip install '.[truth]'")
    from wspd_cl.base.errors import UserError
    from wspd_cl.scene.surface import CLAMP, MIRRORED, REPEAT, Texture, wrap_code
    from wspd_cl.truth.mitsuba import mitsuba_wrap
    texels = np.zeros((2, 2, 4), np.uint8)
    assert [mitsuba_wrap(Texture(texels, "t", wrap_code(m, m))) for m in (REPEAT, CLAMP, MIRRORED)] \
        == ["repeat", "clamp", "mirror"]
    with pytest.raises(UserError, match="t: the texture wraps mirror in u and clamp in v"):
        mitsuba_wrap(Texture(texels, "t", wrap_code(MIRRORED, CLAMP)))


# --------------------------------------------------------------------------- glTF extensions

def with_texture_extension(ext: dict, required=()):
    def patch(doc):
        info = doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]
        info["extensions"] = ext
        doc["extensionsUsed"] = sorted(set(doc.get("extensionsUsed", [])) | set(ext))
        if required:
            doc["extensionsRequired"] = list(required)
    return patch


def test_khr_texture_transform_moves_the_texture_coordinates(tmp_path):
    """offset, rotation and scale act on glTF's coordinates (v down): uv' = offset + R (s uv)."""
    from test_materials import GLB_UV
    t = {"offset": [0.5, -0.25], "rotation": np.pi / 2, "scale": [2.0, 3.0]}
    parts, said = caught(lambda: load_mesh_file(_glb(
        tmp_path, patch=with_texture_extension({"KHR_texture_transform": t},
                                               ["KHR_texture_transform"]))))
    assert said == []
    uv = corner_map(parts, "uv")
    for p, (u, v) in zip([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], GLB_UV):
        gu, gv = 2.0 * u, 3.0 * (1.0 - v)                  # scaled, in glTF's coordinates
        ru, rv = gv + 0.5, -gu - 0.25                      # rotated by 90 degrees, offset
        assert np.allclose(uv[p], [ru, 1.0 - rv], atol=1e-6), (p, uv[p])


def test_texture_extensions_and_texcoord_of_the_transform_are_said(tmp_path):
    ext = {"KHR_texture_transform": {"texCoord": 1}, "EXT_unknown_thing": {}}
    _, said = caught(lambda: load_mesh_file(_glb(tmp_path, patch=with_texture_extension(ext))))
    assert len(said) == 1
    assert "baseColorTexture extension EXT_unknown_thing" in said[0]
    assert "texture coordinate set 1" in said[0]


def test_a_required_extension_the_loader_lacks_is_a_one_line_error(tmp_path):
    import pytest as _pytest
    from wspd_cl.base.errors import UserError
    patch = with_texture_extension({}, ["KHR_draco_mesh_compression", "EXT_meshopt_compression"])
    path = _glb(tmp_path, patch=patch)
    with _pytest.raises(UserError, match="t.glb: requires the glTF extensions "
                        "KHR_draco_mesh_compression, EXT_meshopt_compression"):
        load_mesh_file(path)


def test_no_glass_of_the_stress_scenes_is_coplanar_with_another_surface():
    """A glass face in the plane of another surface overlapping it makes which one a ray meets
    a tie (issue 39, item 14: the specular_cutout box stood on the floor)."""
    from conftest import SCENES
    from wspd_cl.scene.surface import GLASS
    for path in sorted((SCENES / "stress").glob("*.toml")):
        if path.stem.startswith("million"):
            continue
        scene = load_scene(path)
        if scene.surface is None or not (scene.surface.kind == GLASS).any():
            continue
        glass = scene.surface.kind == GLASS
        t = scene.triangles.astype(np.float64)
        n = winding_normals(t)
        for g in np.flatnonzero(glass):
            d = (t[~glass] - t[g, 0]) @ n[g]                    # other corners' plane distances
            coplanar = (np.abs(d) < 1e-6 * scene.diagonal).all(axis=1)
            if not coplanar.any():
                continue
            plane = [k for k in range(3) if k != np.argmax(np.abs(n[g]))]   # in-plane axes
            lo, hi = t[g].min(axis=0)[plane], t[g].max(axis=0)[plane]
            others = t[~glass][coplanar][:, :, plane]
            overlap = ((others.max(axis=1) > lo + 1e-9)
                       & (others.min(axis=1) < hi - 1e-9)).all(axis=1)
            assert not overlap.any(), f"{path.name}: glass triangle {g} lies on another surface"


# --------------------------------------------------------------------------- light transport

def tilted_floor(tmp_path, degrees: float):
    """A 20 x 20 floor at y = 0 whose shading normals lean `degrees` from its geometric normal
    (+y), under the small downward light of test_materials (black itself): nothing but the
    floor to hit, so no light path can bounce twice."""
    s, c = np.sin(np.radians(degrees)), np.cos(np.radians(degrees))
    body = ("v -10 0 -10\nv 10 0 -10\nv 10 0 10\nv -10 0 10\n"
            + f"vn {s:.9f} {c:.9f} 0\n" * 4
            + "usemtl floor\nf 1//1 4//4 3//3 2//2\n")
    write_obj(tmp_path, body, "newmtl floor\nKd 0.8 0.8 0.8\n")
    (tmp_path / "s.toml").write_text('[[mesh]]\nfile = "m.obj"\n')
    return load_scene(tmp_path / "s.toml")


@pytest.mark.parametrize("degrees", [10.0, 30.0])
def test_no_light_path_leaves_a_smooth_surface_below_its_geometric_side(dev, tmp_path, degrees):
    """A direction drawn about the shading normal that points below the geometric surface has
    f = 0 (pbrt): the path ends. Drawn anyway, it left from just above the floor, hit the same
    floor at once and left a second VPL almost where the first was, the albedo applied twice
    (issue 39, item 10: 0.8 % of the directions at 10 degrees, 6.7 % at 30)."""
    from wspd_cl.tracing.packed_scene import upload_scene
    from wspd_cl.tracing.vpls import generate_vpls
    from wspd_cl.structures.bvh import build_bvh
    scene = tilted_floor(tmp_path, degrees)
    assert winding_normals(scene.triangles[~scene.emitter_mask])[:, 1].min() > 0.999
    dscene = upload_scene(dev, scene, build_bvh(scene.triangles))
    vpls, _ = generate_vpls(dscene, RenderSettings(vpl_count=20000, max_bounces=3, seed=0))
    bounce = vpls.position[:, 3]
    assert (bounce == 1).sum() > 5000          # the floor is lit
    assert (bounce >= 2).sum() == 0


def quad_obj(y: float, half: float, up: bool, first: int) -> str:
    """A horizontal square at height y facing +y (up) or -y, as OBJ lines whose vertices are
    numbered from first."""
    corners = [(-half, -half), (half, -half), (half, half), (-half, half)]
    v = "".join(f"v {x:g} {y:g} {z:g}\n" for x, z in corners)
    idx = [first, first + 3, first + 2, first + 1] if up else [first, first + 1, first + 2, first + 3]
    return v, "f " + " ".join(map(str, idx)) + "\n"


def test_light_paths_count_the_specular_depth_per_chain(dev, tmp_path):
    """Four glass slabs span the room between its floor and the ceiling, the light between the
    top slab and the ceiling: every light path crosses 8 glass surfaces down to the floor and 8
    again up to the ceiling. The limit of 8 specular bounces holds per chain (between diffuse
    bounces), as for camera paths and the truth; counted per path, no path reached the ceiling
    (issue 39, item 12)."""
    from wspd_cl.tracing.packed_scene import upload_scene
    from wspd_cl.tracing.vpls import generate_vpls
    from wspd_cl.structures.bvh import build_bvh
    verts, faces, n = "", {"room": "", "glass": ""}, 1
    for y, up, kind in [(0.0, True, "room"), (6.0, False, "room")] + [
            (y0 + dy, dy > 0, "glass") for y0 in (1.0, 1.8, 2.6, 3.4) for dy in (0.0, 0.2)]:
        v, f = quad_obj(y, 30.0, up, n)
        verts, n = verts + v, n + 4
        faces[kind] += f
    body = verts + "usemtl room\n" + faces["room"] + "usemtl glass\n" + faces["glass"]
    write_obj(tmp_path, body, "newmtl room\nKd 0.8 0.8 0.8\nnewmtl glass\nNi 1.5\nillum 7\n")
    (tmp_path / "s.toml").write_text('[[mesh]]\nfile = "m.obj"\n')
    scene = load_scene(tmp_path / "s.toml")
    dscene = upload_scene(dev, scene, build_bvh(scene.triangles))
    vpls, _ = generate_vpls(dscene, RenderSettings(vpl_count=20000, max_bounces=2, seed=0))
    pos = vpls.position
    floor = (pos[:, 3] == 1) & (np.abs(pos[:, 1]) < 0.01)
    ceiling = (pos[:, 3] == 2) & (np.abs(pos[:, 1] - 6.0) < 0.01)
    assert floor.sum() > 2000
    assert ceiling.sum() > 0.3 * floor.sum()      # 0.96^8 of the floor's paths go through


def test_glass_decides_entering_by_the_geometric_side(dev):
    """A ray from outside a glass pane (the geometric normal's side) enters it, even where the
    pane's shading normal leans so far that the ray meets it from behind (near a smooth
    silhouette). Judged by the shading normal it was inside, took eta 1.5 and reflected
    totally, back out to the camera's side (issue 39, item 13)."""
    from scenes_util import make_scene, quad
    from test_surface_kernels import _gbuffer
    from wspd_cl.scene.loader import Camera
    from wspd_cl.scene.surface import GLASS, Surface
    pane = quad([0, 0, 0], [2, 0, 0], [0, 2, 0])                       # normal +z
    wall = quad([0, 0, -2], [8, 0, 0], [0, 8, 0])
    scene = make_scene([(pane, (0, 0, 0), (0, 0, 0)), (wall, (0.5, 0.5, 0.5), (0, 0, 0))],
                       Camera((4.0, 0.0, 2.0), (0, 0, 0), fov=2.0), resolution=(16, 16))
    scene.emission[2:] = 1.0                                           # the wall glows
    s = Surface.plain(len(scene.triangles))
    a = np.radians(60.0)
    s.normals[:2] = [-np.sin(a), 0.0, np.cos(a)]                       # leans toward -x
    s.kind[:2], s.ior[:2] = GLASS, 1.5
    scene.surface = s
    d = np.array([-4.0, 0, -2]) / np.linalg.norm([-4.0, 0, -2])
    assert d @ [0, 0, 1] < 0 < d @ s.normals[0, 0]      # outside by ng, "behind" by ns
    g = _gbuffer(dev, scene, spp=4, seed=1)
    assert g.hit.mean() > 0.5                          # through the pane to the glowing wall
    assert (g.pos[g.hit, 2] < -1.9).all()


def test_a_camera_path_that_ends_inside_glass_takes_one_over_eta_squared(dev):
    """A glowing card inside a closed glass box (ior 1.5), seen at normal incidence: radiance
    leaving the glass is divided by eta^2 = 2.25 (Mitsuba does so). A path that enters and
    leaves the glass has the factor and its inverse (issue 39, item 11)."""
    from scenes_util import box, make_scene, quad
    from test_surface_kernels import _gbuffer
    from wspd_cl.scene.loader import Camera
    from wspd_cl.scene.surface import GLASS, Surface
    glass = box([-1, -1, -1], [1, 1, 1])                                 # 12 triangles
    card = quad([0, 0, 0], [0.5, 0, 0], [0, 0.5, 0])                     # inside, faces +z
    wall = quad([0, 0, -3], [4, 0, 0], [0, 4, 0])                        # behind the box
    scene = make_scene([(glass, (0, 0, 0), (0, 0, 0)), (card, (0.5, 0.5, 0.5), (1, 1, 1)),
                        (wall, (0.5, 0.5, 0.5), (1, 1, 1))],
                       Camera((0, 0, 10.0), (0, 0, 0), fov=8.0), resolution=(24, 24))
    s = Surface.plain(len(scene.triangles))
    s.kind[:12], s.ior[:12] = GLASS, 1.5
    scene.surface = s
    g = _gbuffer(dev, scene, spp=4, seed=3)
    on_card = g.hit & (np.abs(g.pos[:, 2]) < 0.01)
    on_wall = g.hit & (g.pos[:, 2] < -2.9)
    assert on_card.sum() > 100 and on_wall.sum() > 100
    np.testing.assert_allclose(g.emission[on_card, :3], 1 / 2.25, rtol=1e-5)
    np.testing.assert_allclose(g.albedo[on_card, :3], 0.5 / 2.25, rtol=1e-5)
    np.testing.assert_allclose(g.emission[on_wall, :3], 1.0, rtol=1e-5)   # in and out again


# --------------------------------------------------------------------------- tests that can fail

@pytest.mark.parametrize("inside, degrees", [(False, 60.0), (True, 30.0), (True, 60.0)])
def test_glass_refracts_by_fresnel_and_snell_at_oblique_incidence(dev, inside, degrees):
    """One glass surface (ior 1.5) hit at an angle, from outside (its normal faces the camera)
    or from inside: a gather point goes through with probability 1 - F(cos, eta) and bends by
    Snell's law; from inside beyond the critical angle (41.8 degrees) none does. At normal
    incidence only, swapped eta or a swapped inside passed (the old test's blind spot)."""
    from scenes_util import make_scene, quad
    from test_surface_kernels import _fresnel, _gbuffer
    from wspd_cl.scene.loader import Camera
    from wspd_cl.scene.surface import GLASS, Surface
    pane = quad([0, 0, 0], [20, 0, 0], [0, 20, 0], flip=inside)        # +z, or -z from inside
    wall = quad([0, 0, -2], [40, 0, 0], [0, 40, 0])
    a = np.radians(degrees)
    eye = 10.0 * np.array([np.sin(a), 0.0, np.cos(a)])
    scene = make_scene([(pane, (0, 0, 0), (0, 0, 0)), (wall, (0.5, 0.5, 0.5), (0, 0, 0))],
                       Camera(tuple(eye), (0, 0, 0), fov=0.5), resolution=(32, 32))
    scene.emission[2:] = 1.0
    s = Surface.plain(len(scene.triangles))
    s.kind[:2], s.ior[:2] = GLASS, 1.5
    scene.surface = s
    g = _gbuffer(dev, scene, spp=4, seed=5)
    eta = 1.5 if inside else 1 / 1.5
    sin_t = eta * np.sin(a)
    if sin_t >= 1:
        assert not g.hit.any()                                         # total reflection
        return
    p = 1 - _fresnel(np.cos(a), eta)
    n = len(g.hit)
    assert abs(g.hit.mean() - p) < 4 * np.sqrt(p * (1 - p) / n), (g.hit.mean(), p)
    # through the surface at the origin's neighbourhood, bent by Snell: x at the wall
    x_wall = -2.0 * np.tan(np.arcsin(sin_t))
    centre = g.pos[g.hit, 0].mean()
    assert abs(centre - x_wall) < 0.05, (centre, x_wall)


def test_camera_paths_stop_at_the_specular_depth_limit_and_not_before(dev):
    """A camera between two facing mirrors looks along the corridor they make toward a glowing
    wall past its end; a ray reaches the wall after k mirror bounces, k set by its angle (about
    5 to 14 over the image). It shows the wall exactly when k <= MAX_SPECULAR_DEPTH. (The old
    test's rays bounced forever at normal incidence: it passed for any limit.)"""
    from scenes_util import make_scene, quad
    from test_surface_kernels import _gbuffer
    from wspd_cl.device.kernel_constants import MAX_SPECULAR_DEPTH
    from wspd_cl.scene.loader import Camera
    from wspd_cl.scene.surface import MIRROR, Surface
    from wspd_cl.tracing.gbuffer import camera_rays
    low = quad([2.5, 0, -1], [2.5, 0, 0], [0, 5, 0])                   # z = -1, x in [0, 5]
    high = quad([2.5, 0, 1], [2.5, 0, 0], [0, 5, 0], flip=True)       # z = +1
    wall = quad([5.5, 0, 0], [0, 0, 5], [0, 5, 0])                     # x = 5.5, faces -x
    look = np.radians(72.0)
    scene = make_scene([(low, (0, 0, 0), (0, 0, 0)), (high, (0, 0, 0), (0, 0, 0)),
                        (wall, (0.5, 0.5, 0.5), (1, 1, 1))],
                       Camera((0.0, 0.0, 0.0), (np.cos(look), 0.0, np.sin(look)), up=(0, 1, 0),
                              fov=4.0), resolution=(64, 8))   # wide in the xz-plane
    s = Surface.plain(len(scene.triangles))
    s.kind[:4] = MIRROR
    scene.surface = s
    g = _gbuffer(dev, scene)
    o, d = camera_rays(scene.camera,
                       RenderSettings(resolution=tuple(scene.resolution), spp=1, seed=0))
    # in numpy: the crossings of z = +-1 before x = 5, for rays climbing in z
    t_first = 1.0 / np.abs(d[:, 2])
    x_first = o[:, 0] + t_first * d[:, 0]
    dx = 2.0 * d[:, 0] / np.abs(d[:, 2])
    k = np.where(x_first < 5, np.floor((5 - x_first) / dx) + 1, 0)
    edge = np.abs((5 - x_first) / dx - np.round((5 - x_first) / dx)) < 1e-3   # a corner hit
    ok = (d[:, 0] > 0) & (np.abs(o[:, 1] + d[:, 1] * 5.5 / d[:, 0]) < 4) & ~edge
    assert (k[ok] <= MAX_SPECULAR_DEPTH).sum() > 20 and (k[ok] > MAX_SPECULAR_DEPTH).sum() > 20
    assert np.array_equal(g.hit[ok], k[ok] <= MAX_SPECULAR_DEPTH)


def glb_accessor(path, index: int) -> np.ndarray:
    """The float32 VEC2/VEC3 data of accessor index of a GLB file, read from its binary chunk
    without trimesh."""
    import json
    import struct
    data = path.read_bytes()
    n_json = struct.unpack("<I", data[12:16])[0]
    doc = json.loads(data[20:20 + n_json])
    binary = data[20 + n_json + 8:]
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    width = {"VEC2": 2, "VEC3": 3}[acc["type"]]
    assert acc["componentType"] == 5126 and view.get("byteStride", 4 * width) == 4 * width
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    return np.frombuffer(binary, np.float32, acc["count"] * width, start).reshape(-1, width), doc


def test_gltf_texture_coordinates_follow_the_file_not_a_round_trip(tmp_path):
    """glTF's TEXCOORD_0 has v = 0 at the image's top; ours at its bottom. The loaded uv are
    (u, 1 - v) of the values in the file's own buffer, read here without trimesh (a round trip
    through trimesh's export and import would hide a flip made twice)."""
    path = _glb(tmp_path)
    import json
    import struct
    data = path.read_bytes()
    doc = json.loads(data[20:20 + struct.unpack("<I", data[12:16])[0]])
    prim = doc["meshes"][0]["primitives"][0]["attributes"]
    raw_uv, _ = glb_accessor(path, prim["TEXCOORD_0"])
    raw_pos, _ = glb_accessor(path, prim["POSITION"])
    (part,) = load_mesh_file(path)
    uv = corner_map([part], "uv")
    for p, (u, v) in zip(raw_pos, raw_uv):
        key = tuple(round(float(x), 5) + 0.0 for x in p)
        assert np.allclose(uv[key], [u, 1 - v], atol=1e-6), (key, uv[key], (u, v))


def glb_with_colours(tmp_path, colours, name="c.glb", **pbr):
    import trimesh
    from trimesh.visual.material import PBRMaterial
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    mesh = trimesh.Trimesh(v, np.array([[0, 1, 2], [0, 2, 3]]), process=False)
    mesh.visual = trimesh.visual.TextureVisuals(
        uv=np.zeros((4, 2)), material=PBRMaterial(name="mat", **{"metallicFactor": 0.0, **pbr}))
    mesh.visual.vertex_attributes["color"] = np.asarray(colours, np.uint8)
    path = tmp_path / name
    mesh.export(path)
    return path


def test_gltf_color_0_multiplies_the_base_colour(tmp_path):
    """glTF 2.0: base colour = baseColorFactor x texture x COLOR_0. Kept per triangle (the mean
    of its corners; varying colours inside a triangle said), it was dropped without a word
    (issue 39, item 2)."""
    red, white = [255, 51, 51, 255], [255, 255, 255, 255]
    path = glb_with_colours(tmp_path, [red, red, red, red], baseColorFactor=[0.6, 1.0, 1.0, 1.0])
    (part,), said = caught(lambda: load_mesh_file(path))
    np.testing.assert_allclose(part.albedo, np.tile([0.6, 0.2, 0.2], (2, 1)), atol=1e-6)
    assert not any("COLOR_0" in s for s in said)
    mixed = glb_with_colours(tmp_path, [red, white, white, red], name="m.glb")
    (part,), said = caught(lambda: load_mesh_file(mixed))
    want = np.array([[1, (0.2 + 2) / 3, (0.2 + 2) / 3], [1, (0.4 + 1) / 3, (0.4 + 1) / 3]])
    np.testing.assert_allclose(part.albedo, want, atol=1e-6)          # faces (0,1,2), (0,2,3)
    assert any("COLOR_0 varying inside triangles" in s for s in said)
    mirror = glb_with_colours(tmp_path, [red] * 4, name="r.glb", metallicFactor=1.0,
                              roughnessFactor=0.0)
    (part,) = load_mesh_file(mirror)
    np.testing.assert_allclose(part.surface.tint, np.tile([1.0, 0.2, 0.2], (2, 1)), atol=1e-6)


def test_a_nearest_sampler_filter_is_said(tmp_path):
    def patch(doc):
        doc["samplers"] = [{"magFilter": 9728, "minFilter": 9986}]
        doc["textures"][0]["sampler"] = 0
    _, said = caught(lambda: load_mesh_file(_glb(tmp_path, patch=patch)))
    assert len(said) == 1 and "magFilter nearest" in said[0] and "minFilter nearest" in said[0]
    def linear(doc):
        doc["samplers"] = [{"magFilter": 9729, "minFilter": 9987}]
        doc["textures"][0]["sampler"] = 0
    _, said = caught(lambda: load_mesh_file(_glb(tmp_path, name="l.glb", patch=linear)))
    assert said == []


# --------------------------------------------------------------------------- single-sided

def test_gltf_double_sided_false_makes_single_sided_triangles(tmp_path):
    """glTF 2.0: doubleSided false (the default) culls back faces. The loader marks such
    triangles single-sided; doubleSided true leaves a plain surface; OBJ has no such notion
    (issue 39, item 8: the flag was ignored without a word)."""
    def sided(value):
        def patch(doc):
            if value is None:
                doc["materials"][0].pop("doubleSided", None)
            else:
                doc["materials"][0]["doubleSided"] = value
        return patch
    for value, single in ((None, True), (False, True), (True, False)):
        (part,) = load_mesh_file(_glb(tmp_path, name=f"{value}.glb", texture=False,
                                      patch=sided(value)))
        if single:
            assert part.surface.single_sided.all(), value
        else:
            assert part.surface is None, value            # nothing else to model
    def glowing(doc):
        doc["materials"][0].update(doubleSided=True, emissiveFactor=[1.0, 1.0, 1.0])
    _, said = caught(lambda: load_mesh_file(_glb(tmp_path, name="e.glb", texture=False,
                                                 patch=glowing)))
    assert any("back of a double-sided material" in s for s in said)
    write_obj(tmp_path, SMOOTH_TRI, "newmtl m\nKd 1 1 1\n")
    parts = load_mesh_file(tmp_path / "m.obj")
    assert any(p.surface is not None for p in parts)                  # smooth: a surface
    assert not any(p.surface.single_sided.any() for p in parts if p.surface is not None)


def single_sided_scene(single: bool, with_card: bool = True):
    """A wall at z = -1 (emitting (0.2, 0.3, 0.4) toward the camera) and a grey card at z = 0
    whose front (winding) faces the wall, away from the camera at z = 4, single-sided or not;
    a lamp at the camera's side lights the card's back."""
    from scenes_util import make_scene, quad
    from wspd_cl.scene.loader import Camera
    wall = quad([0, 0, -1], [3, 0, 0], [0, 3, 0])                     # normal +z
    card = quad([0, 0, 0], [0, 0.6, 0], [0.6, 0, 0])                  # normal -z
    lamp = quad([2.5, 0, 2.5], [0, 0.3, 0], [0.3, 0, -0.3])           # faces (-1, 0, -1)
    assert winding_normals(card)[0, 2] < -0.99 and winding_normals(lamp)[0, 0] < -0.7
    parts = [(wall, (0.5, 0.5, 0.5), (0.2, 0.3, 0.4)), (lamp, (0, 0, 0), (20, 20, 20))]
    if with_card:
        parts.append((card, (0.5, 0.5, 0.5), (0, 0, 0)))
    scene = make_scene(parts, Camera((0, 0, 4.0), (0, 0, 0), fov=40.0), resolution=(24, 24))
    if with_card:
        s = Surface.plain(len(scene.triangles))
        s.single_sided[4:] = single
        scene.surface = s
    return scene


def test_camera_paths_pass_single_sided_triangles_from_behind(dev):
    """The camera sees the wall through the back of a single-sided card (its G-buffer is the
    one without the card), the card itself where it is double-sided; light paths meet both of
    its sides alike (the same VPLs, some on the card's back)."""
    from test_surface_kernels import _gbuffer
    from wspd_cl.tracing.packed_scene import upload_scene
    from wspd_cl.tracing.vpls import generate_vpls
    from wspd_cl.structures.bvh import build_bvh
    single, double = single_sided_scene(True), single_sided_scene(False)
    bare = single_sided_scene(True, with_card=False)
    g1, g2, g0 = (_gbuffer(dev, s) for s in (single, double, bare))
    on_card = g2.hit & (np.abs(g2.pos[:, 2]) < 1e-3)
    assert on_card.sum() > 30 and (~on_card & g2.hit).sum() > 100
    np.testing.assert_allclose(g1.pos, g0.pos, atol=1e-6)
    np.testing.assert_array_equal(g1.emission, g0.emission)
    np.testing.assert_array_equal(g1.albedo, g0.albedo)
    assert (g2.emission[on_card, :3] == 0).all() and (g2.albedo[on_card, :3] == 0.5).all()
    vpls = []
    for s in (single, double):
        dscene = upload_scene(dev, s, build_bvh(s.triangles))
        vpls.append(generate_vpls(dscene,
                                  RenderSettings(vpl_count=4000, max_bounces=2, seed=0))[0])
    np.testing.assert_array_equal(vpls[0].position, vpls[1].position)
    np.testing.assert_array_equal(vpls[0].intensity, vpls[1].intensity)
    on_card = (np.abs(vpls[0].position[:, 2]) < 1e-3) & (vpls[0].position[:, 3] >= 1)
    assert (on_card & (vpls[0].normal[:, 2] > 0)).sum() > 20         # lit from behind
    assert (on_card & (vpls[0].normal[:, 2] < 0)).sum() > 20         # lit by the wall


# --------------------------------------------------------------------------- emissive textures

def test_triangle_means_are_the_textures_mean_over_each_triangle():
    """triangle_means against a dense Monte Carlo mean of Texture.lookup over each triangle (a
    random 7 x 5 texture, triangles small and large, one reaching past [0, 1])."""
    from wspd_cl.scene.materials import triangle_means
    from wspd_cl.scene.surface import Texture
    rng = np.random.default_rng(4)
    texture = Texture(rng.integers(0, 256, (5, 7, 4), dtype=np.uint8), "random")
    uv = np.array([[[0, 0], [1, 0], [0, 1]], [[0.2, 0.3], [0.25, 0.3], [0.2, 0.34]],
                   [[-0.5, 0.1], [1.7, 0.4], [0.3, 1.9]]])
    mean, _ = triangle_means(texture, uv)
    for t, tri in enumerate(uv):
        b = rng.random((400_000, 2))
        b = np.where(b.sum(axis=1, keepdims=True) > 1, 1 - b, b)       # uniform in the triangle
        points = tri[0] + b[:, :1] * (tri[1] - tri[0]) + b[:, 1:] * (tri[2] - tri[0])
        want = texture.lookup(points)[:, :3].mean(axis=0)
        np.testing.assert_allclose(mean[t], want, rtol=0.01, err_msg=str(t))


def test_gltf_emissive_texture_scales_each_triangles_emission(tmp_path):
    """glTF 2.0: emission = emissiveFactor x emissiveTexture (sRGB). A uniform texture gives
    factor x its linear colour exactly; the emitters are then sampled by that power. Varying
    inside a triangle, its mean is taken and that is said (issue 39, item 9: the texture was
    only said before)."""
    def patch(colour):
        def apply(doc):
            doc["materials"][0].update(emissiveFactor=[2.0, 1.0, 4.0],
                                       emissiveTexture={"index": 0})
        return apply
    uniform = np.full((2, 3, 3), [200, 100, 50], np.uint8)
    (part,), said = caught(lambda: load_mesh_file(
        _glb(tmp_path, name="u.glb", patch=patch(uniform), image=uniform)))
    want = np.array([2.0, 1.0, 4.0]) * SRGB_TABLE[[200, 100, 50]]
    np.testing.assert_allclose(part.emission, np.tile(want, (2, 1)), rtol=1e-6)
    assert not any("emissiveTexture" in s or "emission map" in s for s in said)
    (part,), said = caught(lambda: load_mesh_file(_glb(tmp_path, name="v.glb",
                                                       patch=patch(None))))
    assert any("emissiveTexture varying inside triangles" in s for s in said)
    assert (part.emission > 0).all() and not np.allclose(part.emission[0], part.emission[1])
