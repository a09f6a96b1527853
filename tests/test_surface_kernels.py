"""Textures, shading normals, mirrors and glass in the kernels (kernels/include/surface.h, primary.cl,
vpl.cl) against numpy references worked out from the geometry: analytic ray-plane hits, the
bilinear lookup of wspd_cl/scene/surface.py, the law of reflection, Fresnel's equations."""
import numpy as np
import pytest

from reference import point_triangle_distance
from scenes_util import make_scene, quad
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.base.settings import RenderSettings
from wspd_cl.tracing.packed_scene import upload_scene
from wspd_cl.tracing.gbuffer import camera_rays, primary_gbuffer
from wspd_cl.scene.loader import Camera
from wspd_cl.scene.surface import GLASS, MIRROR, WRAP_CLAMP, WRAP_REPEAT, Surface, Texture
from wspd_cl.tracing.vpls import generate_vpls

RES = (32, 32)
LIGHT = (quad([0, 3.0, 0], [0.3, 0, 0], [0, 0, 0.3]), (0.5, 0.5, 0.5), (20, 20, 20))  # faces -y


def _gbuffer(dev, scene, spp=1, seed=0):
    return primary_gbuffer(upload_scene(dev, scene, build_bvh(scene.triangles)),
                           RenderSettings(resolution=scene.resolution, spp=spp, seed=seed))


def _plane_hits(scene, point, normal, spp=1, seed=0):
    """(n, 3) float64: where the scene's camera rays meet the plane (point, normal)."""
    o, d = camera_rays(scene.camera,
                       RenderSettings(resolution=tuple(scene.resolution), spp=spp, seed=seed))
    t = ((np.asarray(point) - o) @ normal) / (d @ normal)
    return o + t[:, None] * d, t


def _textured_wall(wrap=WRAP_REPEAT, uv_scale=1.0, seed=0):
    """A 4 x 4 wall at z = 0 facing the camera (+z), uv (0, 0) at its lower left corner
    (x, y = -2) to (uv_scale, uv_scale) at the upper right, a random 5 x 3 texture."""
    wall = quad([0, 0, 0], [2, 0, 0], [0, 2, 0])
    scene = make_scene([(wall, (0.9, 0.6, 0.3), (0, 0, 0)), LIGHT],
                       Camera((0.3, 0.2, 5.0), (0.1, -0.1, 0.0), fov=50.0), resolution=RES)
    rng = np.random.default_rng(seed)
    texture = Texture(rng.integers(0, 256, (3, 5, 4), dtype=np.uint8), "random", wrap)
    s = Surface.plain(len(scene.triangles))
    corners = scene.triangles[:2].astype(np.float64)
    s.uv[:2] = (corners[..., :2] + 2) / 4 * uv_scale
    s.texture[:2] = 0
    s.textures.append(texture)
    scene.surface = s
    return scene, texture


@pytest.mark.parametrize("wrap,scale", [(WRAP_REPEAT, 1.0), (WRAP_REPEAT, 2.7),
                                        (WRAP_CLAMP, 1.6)])
def test_textured_albedo_is_the_bilinear_texel_times_the_factor(dev, wrap, scale):
    scene, texture = _textured_wall(wrap, scale)
    g = _gbuffer(dev, scene)
    hits, _ = _plane_hits(scene, [0, 0, 0], np.array([0, 0, 1.0]))
    on_wall = (np.abs(hits[:, :2]) < 1.95).all(axis=1)
    assert on_wall.sum() > 500 and g.hit[on_wall].all()
    uv = (hits[on_wall, :2] + 2) / 4 * scale
    expected = texture.lookup(uv)[:, :3] * np.float32([0.9, 0.6, 0.3])
    np.testing.assert_allclose(g.albedo[on_wall, :3], expected, rtol=2e-3, atol=2e-4)
    np.testing.assert_allclose(g.pos[on_wall, :3], hits[on_wall], atol=1e-4)


def test_a_white_texture_and_flat_normals_give_the_plain_gbuffer(dev):
    """A surface record that changes nothing (white texels, no normals, diffuse) gives the
    G-buffer of the scene without one, bit for bit."""
    scene, _ = _textured_wall()
    scene.surface.textures[0] = Texture(np.full((3, 5, 4), 255, np.uint8), "white")
    with_surface = _gbuffer(dev, scene)
    scene.surface = None
    plain = _gbuffer(dev, scene)
    for a, b in zip((with_surface.pos, with_surface.normal, with_surface.albedo,
                     with_surface.emission), (plain.pos, plain.normal, plain.albedo,
                                              plain.emission)):
        assert np.array_equal(a, b)


def test_shading_normal_is_the_interpolated_vertex_normal(dev):
    scene, _ = _textured_wall()
    s = scene.surface
    s.texture[:] = -1
    rng = np.random.default_rng(3)
    corner_normals = {}                       # one normal per distinct corner position
    for t in range(2):
        for k in range(3):
            key = tuple(scene.triangles[t, k])
            corner_normals.setdefault(key, np.array([0, 0, 1.0]) + rng.normal(0, 0.4, 3))
            s.normals[t, k] = corner_normals[key] / np.linalg.norm(corner_normals[key])
    g = _gbuffer(dev, scene)
    hits, _ = _plane_hits(scene, [0, 0, 0], np.array([0, 0, 1.0]))
    on = (np.abs(hits[:, :2]) < 1.95).all(axis=1)
    tri = scene.triangles[:2].astype(np.float64)
    expected = np.zeros((on.sum(), 3))
    for t in range(2):                        # barycentric interpolation on each triangle
        a, b, c = tri[t]
        m = np.linalg.inv(np.c_[b - a, c - a, [0, 0, 1]])
        w = (hits[on] - a) @ m.T
        inside = (w[:, 0] >= -1e-9) & (w[:, 1] >= -1e-9) & (w[:, 0] + w[:, 1] <= 1 + 1e-9)
        n = ((1 - w[:, :1] - w[:, 1:2]) * s.normals[t, 0] + w[:, :1] * s.normals[t, 1]
             + w[:, 1:2] * s.normals[t, 2])
        expected[inside] = n[inside]
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    np.testing.assert_allclose(g.normal[on, :3], expected, atol=2e-5)


def _mirror_scene(tint=(0.9, 0.8, 0.7)):
    """A mirror in the plane x = 0 (facing +x) seen obliquely; its reflection of the camera's
    rays meets a red wall at z = -3."""
    mirror = quad([0, 1, 0], [0, 0, 2], [0, 2, 0])          # winding normal -x
    wall = quad([3, 1, -3], [4, 0, 0], [0, 4, 0])           # normal +z
    scene = make_scene([(mirror, (0, 0, 0), (0, 0, 0)), (wall, (0.8, 0.1, 0.1), (0, 0, 0)),
                        LIGHT], Camera((3.0, 1.2, 3.0), (0.0, 1.0, 0.0), fov=20.0),
                       resolution=RES)
    s = Surface.plain(len(scene.triangles))
    s.kind[:2] = MIRROR
    s.tint[:2] = tint
    scene.surface = s
    return scene


def test_mirror_reflects_by_the_law_of_reflection(dev):
    scene = _mirror_scene()
    g = _gbuffer(dev, scene)
    o, d = camera_rays(scene.camera, RenderSettings(resolution=tuple(RES)))
    t = -o[:, 0] / d[:, 0]                                 # the mirror plane x = 0
    p = o + t[:, None] * d
    on_mirror = (np.abs(p[:, 2]) < 1.9) & (np.abs(p[:, 1] - 1) < 1.9)
    r = d * np.array([-1, 1, 1])                            # reflected about +x
    s = (-3 - p[:, 2]) / r[:, 2]                            # the wall z = -3
    q = p + s[:, None] * r
    on_wall = on_mirror & (np.abs(q[:, 0] - 3) < 3.9) & (np.abs(q[:, 1] - 1) < 3.9) & (s > 0)
    assert on_wall.sum() > 200 and g.hit[on_wall].all()
    np.testing.assert_allclose(g.pos[on_wall, :3], q[on_wall], atol=1e-3)
    np.testing.assert_allclose(g.albedo[on_wall, :3],
                               np.tile(np.float32([0.8, 0.1, 0.1]) * [0.9, 0.8, 0.7],
                                       (on_wall.sum(), 1)), rtol=1e-6)
    np.testing.assert_allclose(g.normal[on_wall, :3], np.tile([0, 0, 1.0], (on_wall.sum(), 1)),
                               atol=1e-6)


def _fresnel(cos_i, eta):
    sin2 = eta ** 2 * (1 - cos_i ** 2)
    cos_t = np.sqrt(1 - sin2)
    rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    return 0.5 * (rs ** 2 + rp ** 2)


def test_glass_slab_transmits_by_fresnel(dev):
    """A glass slab (ior 1.5, two faces) in front of a grey wall, seen at normal incidence by a
    narrow camera: a gather point reaches the wall through the slab after 2k internal
    reflections with probability (1 - F)^2 F^2k, in all (1 - F) / (1 + F), F = 0.04; the others
    are reflected back out (and miss). The straight-through hits are where the unrefracted
    rays meet the wall."""
    front = quad([0, 0, 0.2], [3, 0, 0], [0, 3, 0])
    back = quad([0, 0, -0.2], [3, 0, 0], [0, 3, 0], flip=True)
    wall = quad([0, 0, -2], [3, 0, 0], [0, 3, 0])
    scene = make_scene([(front, (0, 0, 0), (0, 0, 0)), (back, (0, 0, 0), (0, 0, 0)),
                        (wall, (0.5, 0.5, 0.5), (0, 0, 0))],
                       Camera((0, 0, 50.0), (0, 0, 0.0), fov=0.5), resolution=(64, 64))
    scene.emission[-2:] = 1.0                         # the wall glows: no light needed
    s = Surface.plain(len(scene.triangles))
    s.kind[:4] = GLASS
    s.ior[:4] = 1.5
    s.tint[:4] = (0.9, 1.0, 1.0)
    scene.surface = s
    g = _gbuffer(dev, scene, spp=4, seed=7)
    f = _fresnel(1.0, 1 / 1.5)
    p = (1 - f) / (1 + f)
    n = len(g.hit)
    assert abs(g.hit.mean() - p) < 4 * np.sqrt(p * (1 - p) / n)
    hits, _ = _plane_hits(scene, [0, 0, -2], np.array([0, 0, 1.0]), spp=4, seed=7)
    np.testing.assert_allclose(g.pos[g.hit, :3], hits[g.hit], atol=2e-3)
    # the red channel: tint 0.9 at each of the two refractions
    np.testing.assert_allclose(g.albedo[g.hit, 0], 0.5 * 0.81, rtol=1e-5)
    np.testing.assert_allclose(g.emission[g.hit, 1], 1.0, rtol=1e-5)


def test_vpls_lie_only_on_diffuse_surfaces_and_follow_the_mirror(dev):
    """Light falls on a floor mirror; the VPLs lie on diffuse triangles only (none on the
    mirror), and the ceiling above it receives VPLs of the reflected light."""
    mirror = quad([0, 0, 0], [2, 0, 0], [0, 0, 2], flip=True)          # normal +y
    ceiling = quad([0, 3.5, 0], [3, 0, 0], [0, 0, 3])
    light = quad([0, 3.0, 0], [0.3, 0, 0], [0, 0, 0.3])                 # faces -y
    scene = make_scene([(mirror, (0, 0, 0), (0, 0, 0)), (ceiling, (0.5, 0.5, 0.5), (0, 0, 0)),
                        (light, (0.5, 0.5, 0.5), (20, 20, 20))],
                       Camera((0, 1.5, 6.0), (0, 1.5, 0.0)), resolution=(8, 8))
    s = Surface.plain(len(scene.triangles))
    s.kind[:2] = MIRROR
    s.tint[:2] = 0.5
    scene.surface = s
    dscene = upload_scene(dev, scene, build_bvh(scene.triangles))
    vpls, _ = generate_vpls(dscene, RenderSettings(vpl_count=4000, max_bounces=2, seed=0))
    pos = vpls.position[:, :3]
    dist = point_triangle_distance(pos, scene.triangles)
    nearest = dist.argmin(axis=1)
    assert (dist.min(axis=1) < 1e-3).all()
    assert not np.isin(nearest, [0, 1]).any()                  # never on the mirror
    on_ceiling = np.isin(nearest, [2, 3])
    bounce = vpls.position[:, 3]
    # the first bounce: the light goes down, off the mirror, up to the ceiling (or the back of
    # the light itself, between the two); without the mirror nothing would come back up
    first = bounce == 1
    assert (on_ceiling | np.isin(nearest, [4, 5]))[first].all() and on_ceiling[first].sum() > 500
    assert np.allclose(vpls.normal[on_ceiling, :3], [0, -1, 0], atol=1e-6)
    # each carries the flux of its light path: the direct VPL's power times the mirror's tint
    # times the ceiling's albedo (the light's power over the paths, rgb equal here)
    direct = vpls.intensity[bounce == 0, 0].mean()
    np.testing.assert_allclose(vpls.intensity[first & on_ceiling, 0], direct * 0.5 * 0.5,
                               rtol=1e-4)


def _cutout_scene(dev, wrap=WRAP_REPEAT):
    """The textured wall at z = 0 (_textured_wall, uv scale 1.6) made a cut-out by a checker
    alpha (cutoff 0.5), before a grey back wall at z = -1; and its device (the cut-out
    build)."""
    scene, texture = _textured_wall(wrap, 1.6, seed=5)
    texels = texture.texels.copy()
    y, x = np.mgrid[0:texels.shape[0], 0:texels.shape[1]]
    texels[..., 3] = np.where((x + y) % 2, 255, 0)            # a checker of holes
    scene.surface.textures[0] = Texture(texels, "cut", wrap)
    scene.surface.alpha_cutoff[:2] = 0.5
    back = quad([0, 0, -1], [4, 0, 0], [0, 4, 0])
    scene.triangles = np.concatenate([scene.triangles, back.astype(np.float32)])
    scene.albedo = np.concatenate([scene.albedo, np.full((2, 3), 0.25, np.float32)])
    scene.emission = np.concatenate([scene.emission, np.zeros((2, 3), np.float32)])
    plain = Surface.plain(2)
    scene.surface = Surface.concatenate([scene.surface, plain])
    return (scene, scene.surface.textures[0],
            upload_scene(dev, scene, build_bvh(scene.triangles)).device)


def _cut_alpha(texture, points):
    return texture.lookup((points[:, :2] + 2) / 4 * 1.6)[:, 3]


@pytest.mark.parametrize("wrap", [WRAP_REPEAT, WRAP_CLAMP])
def test_cutout_holes_let_camera_rays_through(dev, wrap):
    scene, texture, cdev = _cutout_scene(dev, wrap)
    assert cdev is not dev and upload_scene(cdev, scene, build_bvh(scene.triangles)).device is cdev
    assert cdev.variant.cutouts and cdev.context is dev.context and cdev.queue is dev.queue
    g = _gbuffer(cdev, scene)
    hits, _ = _plane_hits(scene, [0, 0, 0], np.array([0, 0, 1.0]))
    on = (np.abs(hits[:, :2]) < 1.95).all(axis=1)
    alpha = _cut_alpha(texture, hits)
    clear = np.abs(alpha - 0.5) > 1e-3
    solid, hole = on & clear & (alpha >= 0.5), on & clear & (alpha < 0.5)
    assert solid.sum() > 100 and hole.sum() > 100
    np.testing.assert_allclose(g.pos[solid, 2], 0, atol=1e-5)
    back, _ = _plane_hits(scene, [0, 0, -1], np.array([0, 0, 1.0]))
    np.testing.assert_allclose(g.pos[hole, :3], back[hole], atol=1e-4)
    np.testing.assert_allclose(g.albedo[hole, :3], 0.25, rtol=1e-6)


def test_cutout_holes_let_shadow_rays_through(dev):
    """Segments from behind the back wall's front to random points in front of the cut-out
    wall: occluded exactly where they cross the wall at an alpha at or above the cutoff."""
    from wspd_cl.tracing.ray_queries import RayQueries
    scene, texture, cdev = _cutout_scene(dev)
    bvh = build_bvh(scene.triangles)
    rays = RayQueries(upload_scene(cdev, scene, bvh))
    rng = np.random.default_rng(2)
    n = 4000
    a = np.c_[rng.uniform(-1.8, 1.8, (n, 2)), np.full(n, -0.5)]
    b = np.c_[rng.uniform(-1.8, 1.8, (n, 2)), np.full(n, 0.5)]
    cross = (a + b) / 2                                   # where each crosses z = 0
    alpha = _cut_alpha(texture, cross)
    clear = np.abs(alpha - 0.5) > 1e-3
    occluded = rays.occluded(a, b, 1e-4)
    assert np.array_equal(occluded[clear].astype(bool), alpha[clear] >= 0.5)
    assert 0.2 < occluded[clear].mean() < 0.8


def test_any_device_of_the_context_traces_with_the_build_the_scene_needs(dev):
    """The G-buffer of a cut-out scene is the same from the base device and from its cut-out
    twin, and so is that of a plain scene (each function switches to the build its DeviceScene
    needs: DeviceScene.device)."""
    scene, _, cdev = _cutout_scene(dev)
    assert cdev.with_variant(cutouts=False) is dev and dev.with_variant(cutouts=True) is cdev
    for s in (scene, _textured_wall()[0]):
        a, b = _gbuffer(dev, s), _gbuffer(cdev, s)
        assert np.array_equal(a.pos, b.pos) and np.array_equal(a.albedo, b.albedo)
