"""The path-traced truth of scenes with a surface (wspd_cl/truth/mitsuba.py, wspd_cl/scene/surface.py):
textures read back through Mitsuba agree with Texture.lookup, shading normals reach Mitsuba's
meshes, mirrors and glass become the conductor and dielectric they should, and a mirror and a
glass slab render as they must. Needs the `truth` extra, as tests/test_truth.py."""
import numpy as np
import pytest

from conftest import SCENES

mi = pytest.importorskip("mitsuba", reason="the truth tests need Mitsuba 3: pip install '.[truth]'")

from scenes_util import box, make_scene, quad  # noqa: E402
from wspd_cl.scene.loader import Camera, load_scene  # noqa: E402
from wspd_cl.scene.surface import (DIFFUSE, GLASS, MIRROR, WRAP_CLAMP, WRAP_REPEAT, Surface,  # noqa: E402
                             Texture)
from wspd_cl.truth.mitsuba import (MAX_SPECULAR_DEPTH, MitsubaTruth, facing_normals,  # noqa: E402
                           material_groups, mitsuba_scene_dict, truth_key)

LIGHT = (quad([0, 3, 0], [0.2, 0, 0], [0, 0, 0.2]), (0, 0, 0), (1, 1, 1))   # faces -y


def _vectorised(mt):
    if not mt.vectorised:
        pytest.skip("these checks use the vectorised (llvm) variant")


def _lanes(v) -> np.ndarray:
    """(n, k) float64 of a Mitsuba k-vector of n lanes."""
    return np.stack([np.asarray(c, dtype=np.float64) for c in v], axis=1)


def _shape(mt, name):
    return next(s for s in mt.mscene.shapes() if s.id() == name)


def _textured_quad_scene(wrap, factor=(0.8, 0.6, 0.9), seed=3):
    """A quad in z = 0 (normal +z) with a random 5x3 texture, uv reaching beyond [0, 1] so that
    the wrap mode matters, and its factor; a small light beside it. (scene, texture)."""
    rng = np.random.default_rng(seed)
    texture = Texture(rng.integers(0, 256, (3, 5, 4), dtype=np.uint8), "random", wrap)
    tris = quad([0, 0, 0], [1, 0, 0], [0, 1, 0])
    scene = make_scene([(tris, factor, (0, 0, 0)), LIGHT], Camera((0, 0, 3), (0, 0, 0)))
    surface = Surface.plain(len(scene.triangles))
    corners = {(-1, -1): (-0.7, -0.4), (1, -1): (1.6, -0.4), (1, 1): (1.6, 1.3),
               (-1, 1): (-0.7, 1.3)}
    for t in range(2):
        surface.uv[t] = [corners[tuple(np.sign(p[:2]).astype(int))] for p in tris[t]]
    surface.texture[:2] = 0
    surface.textures = [texture]
    scene.surface = surface
    return scene, texture


@pytest.mark.parametrize("wrap", [WRAP_REPEAT, WRAP_CLAMP], ids=["repeat", "clamp"])
def test_texture_in_mitsuba_is_our_lookup(wrap):
    """At 2000 random points of a textured quad, the diffuse reflectance of Mitsuba's BSDF (its
    bitmap through the mesh's texture coordinates) is Texture.lookup's linear rgb at our
    interpolated uv times the factor, to 1e-4; with v flipped, or interpolating the sRGB codes
    before decoding, it is not (over 0.05 apart somewhere)."""
    factor = np.array([0.8, 0.6, 0.9])
    scene, texture = _textured_quad_scene(wrap, factor)
    mt = MitsubaTruth(scene, (8, 8), 0)
    _vectorised(mt)
    rng = np.random.default_rng(0)
    n = 2000
    tri = rng.integers(0, 2, n)
    b = rng.dirichlet((2, 2, 2), n)                       # barycentrics off the edges
    points = np.einsum("nk,nkj->nj", b, scene.triangles[tri].astype(np.float64))
    uv = np.einsum("nk,nkj->nj", b, scene.surface.uv[tri].astype(np.float64))
    rays = mi.Ray3f(mi.Point3f(*(points + [0, 0, 1]).T.astype(np.float32)),
                    mi.Vector3f(0.0, 0.0, -1.0))
    si = mt.mscene.ray_intersect(rays)
    assert np.asarray(si.is_valid()).all()
    group = next(g for g, tris in enumerate(material_groups(scene)) if 0 in tris)
    shape = _shape(mt, f"material_{group}")
    np.testing.assert_array_equal(np.asarray(si.prim_index), tri)
    written = np.asarray(mi.traverse(shape)["vertex_texcoords"]).reshape(-1, 3, 2)
    np.testing.assert_array_equal(written, scene.surface.uv[:2])      # as ours, v not flipped
    theirs = _lanes(shape.bsdf().eval_diffuse_reflectance(si))
    ours = texture.lookup(uv)[:, :3] * factor
    np.testing.assert_allclose(theirs, ours, atol=1e-4)
    flipped = texture.lookup(uv * [1, -1] + [0, 1])[:, :3] * factor
    assert np.abs(theirs - flipped).max() > 0.05
    encoded = _lookup_codes(texture, uv) * factor
    assert np.abs(theirs - encoded).max() > 0.05


def test_mitsuba_bitmap_puts_v0_at_the_top(tmp_path):
    """The convention the conversion relies on: Mitsuba's bitmap texture reads image row 0 (the
    top) at v < 1 / h and the last row at v near 1, the opposite of ours, with texel centres
    at (i + 0.5) / w as ours."""
    from wspd_cl.images.files import write_image
    texels = np.array([[[1, 0, 0], [0, 1, 0]], [[0, 0, 1], [1, 1, 1]]], np.float32)  # row 0: top
    write_image(tmp_path / "t.exr", texels)
    mt = MitsubaTruth(_textured_quad_scene(WRAP_REPEAT)[0], (4, 4), 0)        # the variant
    _vectorised(mt)
    bitmap = mi.load_dict({"type": "bitmap", "filename": str(tmp_path / "t.exr"), "raw": True,
                           "filter_type": "bilinear", "wrap_mode": "clamp"})
    si = mi.SurfaceInteraction3f()
    si.uv = mi.Point2f(mi.Float([0.25, 0.75, 0.25, 0.75, 0.5]),
                       mi.Float([0.25, 0.25, 0.75, 0.75, 0.25]))
    np.testing.assert_allclose(_lanes(bitmap.eval(si)), [*texels.reshape(4, 3), [0.5, 0.5, 0]],
                               atol=1e-6)


def _lookup_codes(texture, uv):
    """Bilinear interpolation of the 8-bit sRGB codes, decoded afterwards (the wrong order)."""
    from wspd_cl.scene.surface import srgb_to_linear
    x = uv[:, 0] * texture.width - 0.5
    y = (1.0 - uv[:, 1]) * texture.height - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    c = texture.texels[..., :3].astype(np.float64) / 255

    def texel(ix, iy):
        if texture.wrap == WRAP_REPEAT:
            ix, iy = np.mod(ix, texture.width), np.mod(iy, texture.height)
        else:
            ix, iy = np.clip(ix, 0, texture.width - 1), np.clip(iy, 0, texture.height - 1)
        return c[iy.astype(int), ix.astype(int)]

    mixed = ((1 - fy) * ((1 - fx) * texel(x0, y0) + fx * texel(x0 + 1, y0))
             + fy * ((1 - fx) * texel(x0, y0 + 1) + fx * texel(x0 + 1, y0 + 1)))
    return srgb_to_linear(mixed)


def _normals_scene():
    """A flat quad (triangles 0-1), a smooth quad (2-3) and a smooth triangle whose corner
    normals point against its winding (4), all of one albedo, and a light (5-6)."""
    flat = quad([-1.5, 0, 0], [0.5, 0, 0], [0, 0.5, 0])
    smooth = quad([0, 0, 0], [0.5, 0, 0], [0, 0.5, 0])
    against = quad([1.5, 0, 0], [0.5, 0, 0], [0, 0.5, 0])[:1]
    scene = make_scene([(flat, (0.5, 0.5, 0.5), (0, 0, 0)), (smooth, (0.5, 0.5, 0.5), (0, 0, 0)),
                        (against, (0.5, 0.5, 0.5), (0, 0, 0)), LIGHT], Camera((0, 0, 4), (0, 0, 0)))
    surface = Surface.plain(len(scene.triangles))
    rng = np.random.default_rng(5)
    n = rng.normal(size=(3, 3, 3)) * 0.3 + [0, 0, 1]
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    n[2] *= -1
    surface.normals[2:5] = n
    scene.surface = surface
    return scene


def test_shading_normals_reach_mitsuba():
    """Smooth triangles form their own mesh (not the flat quad's, of the same albedo) with
    per-corner vertex normals and face_normals off, each triangle's normals turned to its
    winding side (triangle 4's negated); the flat mesh has none; Mitsuba's shading normal at a
    point is our interpolated one, normalised."""
    scene = _normals_scene()
    groups = material_groups(scene)
    assert [list(g) for g in groups] == [[0, 1], [2, 3, 4], [5, 6]]
    mt = MitsubaTruth(scene, (8, 8), 0)
    flat, smooth = _shape(mt, "material_0"), _shape(mt, "material_1")
    assert not flat.has_vertex_normals() and smooth.has_vertex_normals()
    written = np.asarray(mi.traverse(smooth)["vertex_normals"], dtype=np.float64).reshape(-1, 3, 3)
    expected = scene.surface.normals[2:5].astype(np.float64)
    expected[2] *= -1
    np.testing.assert_allclose(written, expected, atol=1e-6)
    np.testing.assert_array_equal(facing_normals(scene.triangles[2:5], scene.surface.normals[2:5]),
                                  expected.astype(np.float32))
    _vectorised(mt)
    rng = np.random.default_rng(1)
    tri = rng.integers(2, 5, 200)
    b = rng.dirichlet((2, 2, 2), 200)
    points = np.einsum("nk,nkj->nj", b, scene.triangles[tri].astype(np.float64))
    si = mt.mscene.ray_intersect(mi.Ray3f(mi.Point3f(*(points + [0, 0, 1]).T.astype(np.float32)),
                                          mi.Vector3f(0.0, 0.0, -1.0)))
    ours = np.einsum("nk,nkj->nj", b, expected[tri - 2])
    ours /= np.linalg.norm(ours, axis=1, keepdims=True)
    np.testing.assert_allclose(_lanes(si.sh_frame.n), ours, atol=1e-5)
    np.testing.assert_allclose(_lanes(si.n), np.tile([0, 0, 1], (200, 1)), atol=1e-6)


def _specular_scene():
    """Triangles 0-1 plain diffuse, 2-3 textured diffuse, 4-5 a mirror, 6-7 glass, 8-9 a light,
    10-11 a second mirror of another tint."""
    parts = [(quad([x, 0, 0], [0.4, 0, 0], [0, 0.4, 0]), (0.5, 0.4, 0.3), (0, 0, 0))
             for x in (-3, -2, -1, 0)]
    parts[2] = (parts[2][0], (0, 0, 0), (0, 0, 0))
    parts[3] = (parts[3][0], (0, 0, 0), (0, 0, 0))
    parts += [LIGHT, (quad([1, 0, 0], [0.4, 0, 0], [0, 0.4, 0]), (0, 0, 0), (0, 0, 0))]
    scene = make_scene(parts, Camera((0, 0, 5), (0, 0, 0)))
    surface = Surface.plain(len(scene.triangles))
    surface.textures = [Texture(np.full((2, 2, 4), 200, np.uint8), "grey", WRAP_CLAMP)]
    surface.texture[2:4] = 0
    surface.kind[4:6] = MIRROR
    surface.tint[4:6] = (0.9, 0.7, 0.5)
    surface.kind[6:8] = GLASS
    surface.tint[6:8] = (0.95, 0.9, 1.0)
    surface.ior[6:8] = 1.45
    surface.kind[10:12] = MIRROR
    surface.tint[10:12] = (0.5, 0.5, 0.5)
    scene.surface = surface
    return scene


def test_mirror_glass_and_texture_bsdfs(tmp_path):
    """The dict of a scene with a surface: plain diffuse a twosided diffuse of rgb albedo,
    textured diffuse a twosided diffuse of a bilinear raw bitmap in the texture's wrap mode,
    mirrors a twosided `none` conductor of their tint (each tint its own mesh), glass a bare
    dielectric of its ior against 1 and its tint; the diffuse-depth integrator with B + 1
    diffuse vertices and MAX_SPECULAR_DEPTH delta bounces."""
    from wspd_cl.truth.mitsuba import choose_variant
    mi.set_variant(choose_variant()[0])
    scene = _specular_scene()
    d = mitsuba_scene_dict(scene, 2, (8, 8), tmp_path)
    assert d["integrator"] == {"type": "wspd_diffuse_path", "max_diffuse": 3,
                               "max_specular": MAX_SPECULAR_DEPTH}
    assert [list(g) for g in material_groups(scene)] == [[0, 1], [2, 3], [4, 5], [6, 7], [8, 9],
                                                          [10, 11]]
    bsdf = {g: d[f"material_{g}"]["bsdf"] for g in range(6)}
    assert bsdf[0] == {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": {
        "type": "rgb", "value": pytest.approx([0.5, 0.4, 0.3])}}}
    tex = bsdf[1]["bsdf"]["reflectance"]
    assert bsdf[1]["type"] == "twosided" and bsdf[1]["bsdf"]["type"] == "diffuse"
    assert tex["type"] == "bitmap" and tex["raw"] is True and tex["filter_type"] == "bilinear"
    assert tex["wrap_mode"] == "clamp"
    for g, tint in ((2, [0.9, 0.7, 0.5]), (5, [0.5, 0.5, 0.5])):
        assert bsdf[g] == {"type": "twosided", "bsdf": {
            "type": "conductor", "material": "none",
            "specular_reflectance": {"type": "rgb", "value": pytest.approx(tint)}}}
    assert bsdf[3] == {"type": "dielectric", "int_ior": pytest.approx(1.45), "ext_ior": 1.0,
                       "specular_transmittance": {"type": "rgb",
                                                  "value": pytest.approx([0.95, 0.9, 1.0])}}
    assert "emitter" in d["material_4"] and all("emitter" not in d[f"material_{g}"]
                                                 for g in (0, 1, 2, 3, 5))
    assert all(d[f"material_{g}"]["face_normals"] for g in range(6))
    from wspd_cl.truth.integrator import register
    register()                                       # the integrator, in this variant
    loaded = mi.load_dict(d)
    assert sum(s.face_count() for s in loaded.shapes()) == len(scene.triangles)


def test_surfaceless_conversion_is_the_plain_one(tmp_path):
    """A scene without a surface: one mesh per (albedo, emission), each a twosided diffuse of
    rgb albedo with face normals, max_depth B + 2 and rr_depth B + 3, no texture written. A
    plain surface (flat, untextured, diffuse) groups and converts the same way."""
    from wspd_cl.truth.mitsuba import choose_variant
    mi.set_variant(choose_variant()[0])
    scene = load_scene(SCENES / "cornell_box.toml")
    assert scene.surface is None
    d = mitsuba_scene_dict(scene, 3, (8, 8), tmp_path)
    assert d["integrator"] == {"type": "path", "max_depth": 5, "rr_depth": 6,
                               "hide_emitters": False}
    shapes = {k: v for k, v in d.items() if k.startswith("material_")}
    assert len(shapes) == len(material_groups(scene))
    for shape in shapes.values():
        assert set(shape) <= {"type", "filename", "face_normals", "bsdf", "emitter"}
        assert shape["type"] == "ply" and shape["face_normals"] is True
        assert shape["bsdf"]["type"] == "twosided"
        assert shape["bsdf"]["bsdf"]["type"] == "diffuse"
        assert shape["bsdf"]["bsdf"]["reflectance"]["type"] == "rgb"
    assert sorted(p.suffix for p in tmp_path.iterdir()) == [".ply"] * len(shapes)
    plain = load_scene(SCENES / "cornell_box.toml")
    plain.surface = Surface.plain(len(plain.triangles))
    assert [list(g) for g in material_groups(plain)] == [list(g) for g in material_groups(scene)]
    (tmp_path / "plain").mkdir()
    d2 = mitsuba_scene_dict(plain, 3, (8, 8), tmp_path / "plain")
    assert d2["integrator"] == d["integrator"]
    for k, shape in shapes.items():
        assert d2[k]["bsdf"] == shape["bsdf"] and d2[k].get("emitter") == shape.get("emitter")


def test_truth_key_hashes_the_surface():
    """A surface (even a plain one), a changed texel or a changed kind changes the key."""
    scene = _specular_scene()
    keys = {truth_key(scene, (8, 8), 8, 1, 0, "scalar_rgb")}
    scene.surface.textures[0].texels[0, 0, 0] += 1
    keys.add(truth_key(scene, (8, 8), 8, 1, 0, "scalar_rgb"))
    scene.surface.kind[4] = DIFFUSE
    keys.add(truth_key(scene, (8, 8), 8, 1, 0, "scalar_rgb"))
    scene.surface = None
    keys.add(truth_key(scene, (8, 8), 8, 1, 0, "scalar_rgb"))
    scene.surface = Surface.plain(len(scene.triangles))
    keys.add(truth_key(scene, (8, 8), 8, 1, 0, "scalar_rgb"))
    assert len(keys) == 5


def _closest_hits(o, d, triangles):
    """(n,) int64 the first triangle each ray hits (Moeller-Trumbore in float64), -1: none."""
    t = triangles.astype(np.float64)
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    p = np.cross(d[:, None], e2[None])
    det = np.einsum("nmk,mk->nm", p, e1)
    s = o[:, None] - t[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.einsum("nmk,nmk->nm", s, p) / det
        q = np.cross(s, e1[None])
        v = np.einsum("nk,nmk->nm", d, q) / det
        dist = np.einsum("mk,nmk->nm", e2, q) / det
    ok = (np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (dist > 1e-9)
    dist = np.where(ok, dist, np.inf)
    return np.where(ok.any(axis=1), dist.argmin(axis=1), -1)


def test_primary_hits_with_surface_groups():
    """primary_hits maps the surface groups back to scene triangles: a pixel's first hit is the
    triangle a float64 ray cast over all of them finds (but for rays grazing an edge)."""
    scene = _specular_scene()
    scene.camera = Camera((-1, 0.5, 3), (-1, 0, 0), fov=90.0)
    mt = MitsubaTruth(scene, (24, 24), 1)
    o, d = mt.camera_rays()
    ours = _closest_hits(o, d, scene.triangles)
    theirs = mt.primary_hits()
    assert len(set(ours[ours >= 0]) & set(range(12))) >= 8     # most triangles in view
    assert (ours == theirs).mean() >= 0.99, (ours != theirs).sum()


def _mirror_periscope(tint):
    """Camera at the origin looking down -z at a mirror tilted 45 degrees (normal (1, 0, 1) /
    sqrt 2), which shows an emitting wall at x = 2 facing -x (radiance (2, 1.5, 1)) the camera
    does not see directly."""
    s = np.sqrt(0.5)
    mirror = quad([0, 0, -2], [0.5 * s, 0, -0.5 * s], [0, 0.5, 0])
    wall = quad([2, 0, -2], [0, 0, 1.5], [0, 1.5, 0])                  # normal -x
    scene = make_scene([(mirror, (0, 0, 0), (0, 0, 0)), (wall, (0, 0, 0), (2, 1.5, 1))],
                       Camera((0, 0, 0), (0, 0, -1), fov=10.0), resolution=(16, 16))
    surface = Surface.plain(len(scene.triangles))
    surface.kind[:2] = MIRROR
    surface.tint[:2] = tint
    scene.surface = surface
    return scene


def test_mirror_reflects_the_wall_with_its_tint():
    """Every pixel of a 16x16 view filled by a mirror shows the emitting wall behind the
    camera's back times the mirror's tint (deterministic: one specular bounce to an emitter);
    a diffuse or black mirror would show (nearly) nothing."""
    tint = np.array([0.9, 0.6, 0.3], np.float32)
    scene = _mirror_periscope(tint)
    mt = MitsubaTruth(scene, (16, 16), 0)
    assert (mt.primary_hits() >= 0).all() and (mt.primary_hits() < 2).all()
    image = mt(4, seed=0).image
    np.testing.assert_allclose(image.reshape(-1, 3), np.tile(tint * [2, 1.5, 1], (256, 1)),
                               rtol=1e-4)


def test_glass_slab_transmits_tint_squared():
    """An emitting panel seen through a closed glass box (ior 1.5, tint t) at near-normal
    incidence: the mean pixel is Le t^2 (1 - F)^2 / (1 - F^2) (both surfaces' Fresnel F = 0.04,
    reflections between them included; Mitsuba's eta^2 factors cancel in and out) within 2 %,
    noise of the Fresnel choices ~0.3 %; without the glass, Le."""
    tint = np.array([0.9, 0.8, 0.7])
    le = np.array([1.0, 2.0, 3.0])
    panel = quad([0, 0, -3], [3, 0, 0], [0, 3, 0])                   # normal +z
    slab = box([-1, -1, -1.2], [1, 1, -0.8])                          # outward
    scene = make_scene([(panel, (0, 0, 0), le), (slab, (0, 0, 0), (0, 0, 0))],
                       Camera((0, 0, 3), (0, 0, 0), fov=12.0), resolution=(16, 16))
    surface = Surface.plain(len(scene.triangles))
    surface.kind[2:] = GLASS
    surface.tint[2:] = tint
    surface.ior[2:] = 1.5
    scene.surface = surface
    mt = MitsubaTruth(scene, (16, 16), 0)
    image = mt(64, seed=0).image.reshape(-1, 3)
    f = ((1.5 - 1) / (1.5 + 1)) ** 2
    expected = le * tint ** 2 * (1 - f) ** 2 / (1 - f * f)
    np.testing.assert_allclose(image.mean(axis=0), expected, rtol=0.02)
    scene.surface.kind[2:] = DIFFUSE                                  # albedo 0: black box
    assert MitsubaTruth(scene, (16, 16), 0)(4, seed=0).image.max() < 1e-6


def _polygon_irradiance(p, normal, polygon):
    """(n,) float64: the irradiance at points p ((n, 3), normal (3,)) from a Lambertian polygon
    (k, 3) of unit radiance (Lambert's formula: sum over edges of angle times the normal's cosine
    with the edge plane's normal, over 2)."""
    v = polygon[None] - p[:, None]
    v /= np.linalg.norm(v, axis=2, keepdims=True)
    w = np.roll(v, -1, axis=1)
    angle = np.arccos(np.clip((v * w).sum(axis=2), -1, 1))
    gamma = np.cross(v, w)
    gamma /= np.linalg.norm(gamma, axis=2, keepdims=True)
    return np.abs((angle * (gamma @ normal)).sum(axis=1)) / 2


def test_mirror_shows_a_lit_diffuse_wall():
    """The periscope with a red diffuse wall lit by a small lamp (facing +x, out of the
    mirror's view) instead of the emitting one: each pixel is the mirror's tint times the
    wall's radiance at the point its reflected ray hits, albedo / pi times the lamp's
    irradiance there (Lambert's polygon formula), within 2 % (2048 spp; the mean 0.1 % off)."""
    tint = np.array([0.9, 0.9, 0.9])
    albedo, le = np.array([0.8, 0.2, 0.1]), np.array([50.0, 50.0, 50.0])
    scene = _mirror_periscope(tint)
    lamp_c, lamp_half = np.array([1.0, 0.8, -2.0]), 0.1
    lamp = quad(lamp_c, [0, lamp_half, 0], [0, 0, lamp_half])            # normal +x
    assert np.cross(lamp[0, 1] - lamp[0, 0], lamp[0, 2] - lamp[0, 0])[0] > 0
    scene.triangles = np.concatenate([scene.triangles, lamp]).astype(np.float32)
    scene.albedo = np.concatenate([np.zeros((2, 3)), [albedo] * 2,
                                   np.zeros((2, 3))]).astype(np.float32)
    scene.emission = np.concatenate([np.zeros((4, 3)), [le] * 2]).astype(np.float32)
    surface = Surface.plain(6)
    surface.kind[:2] = MIRROR
    surface.tint[:2] = tint
    scene.surface = surface
    mt = MitsubaTruth(scene, (16, 16), 0)
    _vectorised(mt)                                                     # 2048 spp
    image = mt(2048, seed=0).image.reshape(-1, 3)
    o, d = mt.camera_rays()
    n = np.array([1.0, 0, 1]) / np.sqrt(2)
    t = ((np.array([0, 0, -2.0]) - o) @ n) / (d @ n)
    hit = o + t[:, None] * d
    r = d - 2 * (d @ n)[:, None] * n
    p = hit + ((2 - hit[:, 0]) / r[:, 0])[:, None] * r                  # on the wall, x = 2
    corners = lamp_c + lamp_half * np.array([[0, -1, -1], [0, 1, -1], [0, 1, 1], [0, -1, 1]])
    irradiance = le * _polygon_irradiance(p, np.array([-1.0, 0, 0]), corners)[:, None]
    expected = tint * albedo / np.pi * irradiance
    np.testing.assert_allclose(image, expected, rtol=0.02)
    assert (image[:, 0] > 3 * image[:, 1]).all()


def test_cutout_becomes_a_mask_with_our_threshold(tmp_path):
    """A cut-out's Mitsuba shape is a `mask` whose opacity image is 1 exactly where our
    bilinear alpha reaches the cutoff (at the opacity texels' centres)."""
    from wspd_cl.images.files import read_image
    from wspd_cl.scene.surface import Surface, Texture
    from wspd_cl.truth.mitsuba import CUTOUT_SUPERSAMPLING, mitsuba_scene_dict
    from scenes_util import make_scene, quad
    from wspd_cl.scene.loader import Camera
    mi = pytest.importorskip("mitsuba")
    mi.set_variant("scalar_rgb")
    wall = quad([0, 0, 0], [1, 0, 0], [0, 1, 0])
    light = quad([0, 2, 0], [0.2, 0, 0], [0, 0, 0.2])
    scene = make_scene([(wall, (0.5, 0.5, 0.5), (0, 0, 0)), (light, (0.5, 0.5, 0.5), (5, 5, 5))],
                       Camera((0, 0, 3.0), (0, 0, 0.0)))
    s = Surface.plain(4)
    texels = np.zeros((2, 3, 4), np.uint8)
    texels[..., 3] = [[0, 255, 90], [200, 30, 255]]
    s.textures.append(Texture(texels, "cut"))
    s.texture[:2] = 0
    s.alpha_cutoff[:2] = 0.4
    s.uv[:2] = (scene.triangles[:2, :, :2] + 1) / 2
    scene.surface = s
    d = mitsuba_scene_dict(scene, 2, (8, 8), tmp_path)
    masks = [v["bsdf"] for v in d.values() if isinstance(v, dict) and
             v.get("bsdf", {}).get("type") == "mask"]
    assert len(masks) == 1
    opacity = read_image(masks[0]["opacity"]["filename"])[..., 0]
    k = CUTOUT_SUPERSAMPLING
    assert opacity.shape == (2 * k, 3 * k)
    y, x = np.mgrid[0:2 * k, 0:3 * k]
    uv = np.column_stack([(x.ravel() + 0.5) / (3 * k), (y.ravel() + 0.5) / (2 * k)])  # row 0: v 0
    ours = s.textures[0].lookup(uv)[:, 3] >= 0.4
    assert np.array_equal(opacity.ravel() > 0.5, ours)
    assert 0 < ours.mean() < 1
    from wspd_cl.truth.integrator import register
    register()
    mi.load_dict(d)                                  # Mitsuba accepts it


def test_diffuse_depth_integrator_is_path_without_delta_surfaces(tmp_path):
    """On a scene without mirrors or glass (the Cornell box, 8x8), the diffuse-depth
    integrator with B + 1 diffuse vertices estimates what `path` with max_depth B + 2 does:
    each pixel's r + g + b within 4.5 standard errors of the difference, and the image's total
    within 3."""
    mi = pytest.importorskip("mitsuba")
    from wspd_cl.truth.mitsuba import choose_variant, mitsuba_scene_dict, sample_positions
    from wspd_cl.truth.integrator import register
    from wspd_cl.scene.loader import load_scene
    from conftest import SCENES
    variant, _ = choose_variant()
    if variant == "scalar_rgb":
        pytest.skip("needs the vectorised variant (llvm_ad_rgb) to render in seconds")
    mi.set_variant(variant)
    scene = load_scene(SCENES / "cornell_box.toml")
    res, spp = (8, 8), 2048
    pix = np.repeat(np.arange(64), spp)
    u, v = sample_positions(pix, *res, "centre")

    def render(d, seed):
        s = mi.load_dict(d)
        ray, _ = s.sensors()[0].sample_ray(0.0, 0.5, mi.Point2f(mi.Float(u), mi.Float(v)),
                                           mi.Point2f(0.5, 0.5))
        sampler = mi.load_dict({"type": "independent"})
        sampler.seed(seed, len(pix))
        spec, _, _ = s.integrator().sample(s, sampler, ray)
        rgb = np.stack([np.asarray(c, np.float64) for c in spec], axis=1).reshape(64, spp, 3)
        total = rgb.sum(axis=2)                  # the channels of one sample are correlated
        return total.mean(axis=1), total.var(axis=1) / spp

    for bounces in (0, 2):
        d = mitsuba_scene_dict(scene, bounces, res, tmp_path)
        a, va = render(d, 1)
        d["integrator"] = {"type": register(), "max_diffuse": bounces + 1, "max_specular": 8}
        b, vb = render(d, 2)
        z = (a - b) / np.sqrt(va + vb + 1e-20)
        assert np.abs(z).max() < 4.5, (bounces, np.abs(z).max())
        assert abs(a.sum() - b.sum()) < 3 * np.sqrt((va + vb).sum()), bounces


def test_single_sided_card_is_passed_from_behind_by_camera_paths_only():
    """An emitting wall (albedo 0) behind a grey card whose front faces the wall: single-sided,
    the camera sees the wall's radiance through the card in every pixel (deterministic); double-
    sided, the card's unlit back is black. The truth's tracer passes the back of a
    single-sided shape on camera paths as our primary rays do (issue 39, item 8)."""
    le = np.array([0.2, 0.3, 0.4])
    wall = quad([0, 0, -1], [3, 0, 0], [0, 3, 0])                     # normal +z
    card = quad([0, 0, 0], [0, 0.6, 0], [0.6, 0, 0])                  # normal -z
    scene = make_scene([(wall, (0, 0, 0), le), (card, (0.5, 0.5, 0.5), (0, 0, 0))],
                       Camera((0, 0, 4.0), (0, 0, 0), fov=30.0), resolution=(16, 16))
    surface = Surface.plain(4)
    surface.single_sided[2:] = True
    scene.surface = surface
    mt = MitsubaTruth(scene, (16, 16), 1)
    hits = mt.primary_hits()
    assert ((hits == 2) | (hits == 3)).sum() > 20                     # the card is in view
    image = mt(4, seed=0).image.reshape(-1, 3)
    np.testing.assert_allclose(image, np.tile(le, (256, 1)), rtol=1e-5)
    scene.surface.single_sided[:] = False
    image = MitsubaTruth(scene, (16, 16), 1)(4, seed=0).image.reshape(-1, 3)
    card_pixels = (hits == 2) | (hits == 3)
    assert np.abs(image[card_pixels]).max() < 1e-6
    np.testing.assert_allclose(image[~card_pixels], np.tile(le, ((~card_pixels).sum(), 1)),
                               rtol=1e-5)
