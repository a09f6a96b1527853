"""Primary rays (G-buffer) and brute-force shading against numpy references."""
import numpy as np
import pytest

from reference import closest_hits, shade_brute
from scenes_util import occluder_scene
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.tracing.packed_scene import upload_scene
from wspd_cl.methods import make_method
from wspd_cl.base.settings import RenderSettings, sample_grid
from wspd_cl.tracing.gbuffer import camera_rays, jitter, primary_gbuffer
from wspd_cl.base.rng import philox4x32
from wspd_cl.pipeline.render import render
from wspd_cl.tracing.vpls import generate_vpls


@pytest.fixture(scope="module")
def scene():
    return occluder_scene()


def test_philox_matches_random123s_known_answers():
    """The numpy twin of kernels/include/rng.h's Philox4x32-10 against Random123's kat_vectors."""
    cases = [((0, 0, 0, 0), (0, 0), (0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8)),
             ((0xFFFFFFFF,) * 4, (0xFFFFFFFF,) * 2, (0x408F276D, 0x41C83B0E, 0xA20BC7C6, 0x6D5451FD)),
             ((0x243F6A88, 0x85A308D3, 0x13198A2E, 0x03707344), (0xA4093822, 0x299F31D0),
              (0xD16CFE09, 0x94FDCCEB, 0x5001E420, 0x24126EA1))]
    for counter, key, expected in cases:
        got = philox4x32(np.array([counter], np.uint32), key)[0]
        assert [int(v) for v in got] == list(expected)


@pytest.mark.parametrize("spp", [1, 2, 6, 7, 16, 64, 256])
def test_sample_grids_are_strata_as_square_as_spp_allows(spp):
    cols, rows = sample_grid(spp)
    assert cols * rows == spp and cols >= rows
    assert not any(spp % r == 0 and r * r <= spp for r in range(rows + 1, spp + 1))
    j = jitter(4096, spp, seed=5)
    assert j.shape == (4096, 2) and ((j >= 0) & (j < 1)).all()
    if spp == 1:
        assert (j == 0.5).all()                         # one gather point: the pixel centre
    else:                                               # jittered, different for another seed
        assert abs(j.mean() - 0.5) < 0.02 and 0.07 < j.var() < 0.1
        assert not np.array_equal(j, jitter(4096, spp, seed=6))


@pytest.mark.parametrize("spp", [1, 6])
def test_gbuffer_matches_numpy_ray_casting(dev, scene, spp):
    w, h = 40, 30
    bvh = build_bvh(scene.triangles)
    dscene = upload_scene(dev, scene, bvh)
    g = primary_gbuffer(dscene, RenderSettings(resolution=(w, h), spp=spp, seed=9))
    assert (g.width, g.height) == RenderSettings(resolution=(w, h), spp=spp).gather_grid
    assert g.spp == spp
    pos, nrm, alb, emi = g.pos, g.normal, g.albedo, g.emission
    o, d = camera_rays(scene.camera,
                       RenderSettings(resolution=(w, h), spp=spp,
                                      seed=9))      # the kernel's jitter drawn in numpy
    hit, t = closest_hits(o, d, scene.triangles)
    assert ((pos[:, 3] > 0.5) == (hit >= 0)).mean() > 0.995
    both = (pos[:, 3] > 0.5) & (hit >= 0)
    assert both.sum() > 0.5 * g.n_pixels and (~both).any()
    np.testing.assert_allclose(pos[both, :3], (o + t[:, None] * d)[both], atol=1e-4 * scene.diagonal)
    tri = scene.triangles[hit[both]].astype(np.float64)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    front = (n * d[both]).sum(axis=1) < 0
    n[~front] *= -1
    same_tri = np.abs((n * nrm[both, :3]).sum(axis=1)) > 0.9999
    assert same_tri.mean() > 0.99                 # pixels on shared edges may differ
    np.testing.assert_allclose(nrm[both][same_tri, :3], n[same_tri], atol=1e-5)
    np.testing.assert_allclose(alb[both][same_tri, :3], scene.albedo[hit[both]][same_tri])
    expect_e = scene.emission[hit[both]] * front[:, None]
    np.testing.assert_allclose(emi[both][same_tri, :3], expect_e[same_tri])
    on_emitter = scene.emitter_mask[hit[both]]
    assert (on_emitter & front).any() and (on_emitter & ~front).any()   # both sides in view


def test_gather_points_of_a_pixel_lie_in_their_strata(scene):
    """Each gather point's ray crosses the image plane inside its own stratum of its pixel."""
    w, h, spp = 5, 4, 6
    cols, rows = sample_grid(spp)
    o, d = camera_rays(scene.camera, RenderSettings(resolution=(w, h), spp=spp, seed=2))
    cam = scene.camera
    forward = np.subtract(cam.look_at, cam.position)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, cam.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    tan_half = np.tan(np.radians(cam.fov) / 2)
    plane = d / (d @ forward)[:, None]                  # on the image plane at distance 1
    u = ((plane @ right) / (tan_half * w / h) + 1) / 2 * w          # pixel units, from the left
    v = (1 - (plane @ up) / tan_half) / 2 * h                        # from the top
    gy, gx = np.divmod(np.arange(w * h * spp), w * cols)
    assert (np.floor(u * cols + 1e-9) == gx).all() and (np.floor(v * rows + 1e-9) == gy).all()


@pytest.mark.parametrize("spp", [1, 4])
def test_brute_matches_numpy_sum(dev, scene, spp):
    """The image is the box filter (mean) of the numpy sums at the pixel's gather points."""
    w, h = 32, 32
    bvh = build_bvh(scene.triangles)
    dscene = upload_scene(dev, scene, bvh)
    vpls, _ = generate_vpls(dscene, RenderSettings(vpl_count=64, max_bounces=1, seed=3))
    clamp = 0.01
    result = render(scene, dev, make_method("brute"),
                    RenderSettings(vpl_count=64, max_bounces=1, clamp=clamp, seed=3,
                                   resolution=(w, h), spp=spp),
                    vpls=vpls, bvh=bvh)
    g = primary_gbuffer(dscene, RenderSettings(resolution=(w, h), spp=spp, seed=3))
    buf = [b.astype(np.float64) for b in (g.pos, g.normal, g.albedo, g.emission)]
    args = (buf[0][:, :3], buf[1][:, :3], buf[2][:, :3], buf[3][:, :3], buf[0][:, 3] > 0.5,
            vpls.position[:, :3].astype(np.float64), vpls.normal[:, :3].astype(np.float64),
            vpls.intensity[:, :3].astype(np.float64), scene.triangles,
            (clamp * scene.diagonal) ** 2, dscene.eps)
    cols, rows = sample_grid(spp)
    gy, gx = np.divmod(np.arange(g.n_pixels), g.width)
    pixel = gy // rows * w + gx // cols                 # the pixel of each gather point

    def mean_per_pixel(values):
        return np.stack([np.bincount(pixel, values[:, c], w * h) for c in range(3)], 1) / spp

    ref = mean_per_pixel(shade_brute(*args))
    unoccluded = mean_per_pixel(shade_brute(*args, occlusion=False))
    img = result.image.reshape(-1, 3).astype(np.float64)
    lum = ref @ [0.2126, 0.7152, 0.0722]
    rel = np.abs(img - ref).max(axis=1) / np.maximum(lum, 1e-6 * lum.max())
    assert np.isfinite(img).all()
    assert (lum > 0).mean() > 0.5
    assert rel.max() <= 1e-4, f"worst pixel {rel.argmax()}: {img[rel.argmax()]} vs {ref[rel.argmax()]}"
    # the occluders matter: a good part of the pixels lose light to shadows
    shadowed = (unoccluded - ref).max(axis=1) > 1e-3 * unoccluded.max()
    assert 0.05 < shadowed.mean() < 0.95
    # the benchmark's no-shadow-ray build counts every light as visible: the unoccluded sum
    bare = dev.with_variant(skip_shadow_rays=True)
    skipped = render(scene, bare, make_method("brute"),
                     RenderSettings(vpl_count=64, max_bounces=1, clamp=clamp, seed=3,
                                    resolution=(w, h), spp=spp),
                     vpls=vpls, bvh=bvh)
    rel_bare = (np.abs(skipped.image.reshape(-1, 3) - unoccluded).max(axis=1)
                / np.maximum(unoccluded @ [0.2126, 0.7152, 0.0722], 1e-6 * unoccluded.max()))
    assert rel_bare.max() <= 1e-4
    assert result.stats["shadow_rays"] == int(result.rays.sum())
    assert 0 < result.stats["shadow_rays_per_pixel"] <= 64 * spp
