"""The path-traced truth (wspd_cl/truth/mitsuba.py): the conversion to Mitsuba 3 keeps the triangles, the
emitted power and the camera rays, and brute force over the VPLs agrees with Mitsuba's path
tracer within Mitsuba's own measured noise. Needs the `truth` extra (CI installs it)."""
import json

import numpy as np
import pytest

from conftest import SCENES, exit_code, messages

mi = pytest.importorskip("mitsuba", reason="the truth tests need Mitsuba 3: pip install '.[truth]'")

from wspd_cl.base.settings import RenderSettings
from wspd_cl.tracing.packed_scene import upload_scene
from wspd_cl.structures.bvh import build_bvh  # noqa: E402
from wspd_cl.device.opencl import Device, select_devices  # noqa: E402
from wspd_cl.methods import make_method  # noqa: E402
from wspd_cl.images.metrics import relative_rmse  # noqa: E402
from wspd_cl.tracing.ray_queries import RayQueries  # noqa: E402
from wspd_cl.tracing.gbuffer import camera_rays  # noqa: E402
from wspd_cl.pipeline.render import render  # noqa: E402
from wspd_cl.scene.loader import load_scene  # noqa: E402
from wspd_cl.truth.mitsuba import (MitsubaTruth, Truth, material_groups, sample_positions,  # noqa: E402
                          truth_key)

RES = (32, 32)


@pytest.fixture(scope="module")
def default_dev():
    return Device.open(select_devices(None)[0])


@pytest.fixture(scope="module", params=["cornell_box", "lamp_city"])
def scene(request):
    return load_scene(SCENES / f"{request.param}.toml")


def test_conversion_keeps_triangles_winding_and_power(scene):
    """Every Mitsuba mesh holds its material's triangles, vertex for vertex in our winding
    order; the emitters' power (pi * area * radiance) is the scene's."""
    mt = MitsubaTruth(scene, RES, 0)
    groups = {f"material_{g}": tris for g, tris in enumerate(material_groups(scene))}
    shapes = mt.mscene.shapes()
    assert sum(s.face_count() for s in shapes) == len(scene.triangles)
    power = np.zeros(3)
    for shape in shapes:
        tris = groups[shape.id()]
        v = np.asarray(mi.traverse(shape)["vertex_positions"], dtype=np.float64).reshape(-1, 3, 3)
        np.testing.assert_array_equal(v, scene.triangles[tris].astype(np.float64))
        if shape.emitter() is not None:
            radiance = np.asarray(mi.traverse(shape.emitter())["radiance.value"], dtype=np.float64)
            np.testing.assert_allclose(radiance.ravel(), scene.emission[tris[0]], rtol=1e-6)
            power += np.pi * float(np.asarray(shape.surface_area()).ravel()[0]) * radiance.ravel()
        else:
            assert not scene.emission[tris].any()
    np.testing.assert_allclose(power, scene.emitted_power(), rtol=1e-5)


def test_camera_rays_hit_the_same_triangles(scene, default_dev):
    """The sensor's pixel-centre rays are ours, and a pixel's primary ray hits the same
    triangle in Mitsuba as in our BVH."""
    mt = MitsubaTruth(scene, RES, 0)
    o, d = mt.camera_rays()
    ours_o, ours_d = camera_rays(scene.camera, RenderSettings(resolution=tuple(RES)))
    np.testing.assert_allclose(d, ours_d, atol=1e-6)
    np.testing.assert_allclose(o, ours_o, atol=1e-5 * scene.diagonal)
    bvh = build_bvh(scene.triangles)
    queries = RayQueries(upload_scene(default_dev, scene, bvh))
    ours, _ = queries.closest(ours_o, ours_d)
    theirs = mt.primary_hits()
    assert (ours >= 0).sum() > 0.5 * len(ours)
    assert (ours == theirs).mean() >= 0.995, (ours != theirs).sum()


def test_sample_positions():
    """centre: exactly each pixel's centre. box: per sample a point of the pixel's footprint
    [x / w, (x + 1) / w) x [y / h, (y + 1) / h) (float32 edges), spread over it: per pixel the
    mean of n = 4000 samples is within 5 sigma (1 / sqrt(12 n) pixels) of the centre and the
    standard deviation within 10 % of a uniform's 1 / sqrt(12) pixels."""
    width, height, n = 7, 5, 4000
    pix = np.arange(width * height)
    x, y = pix % width, pix // width
    u, v = sample_positions(pix, width, height, "centre")
    assert u.dtype == v.dtype == np.float32
    np.testing.assert_array_equal(u, ((x + 0.5) / width).astype(np.float32))
    np.testing.assert_array_equal(v, ((y + 0.5) / height).astype(np.float32))
    u, v = sample_positions(np.repeat(pix, n), width, height, "box", np.random.default_rng(1))
    assert u.dtype == v.dtype == np.float32
    for pos, cell, size in ((u, x, width), (v, y, height)):
        pos = pos.reshape(-1, n)
        assert (pos >= (cell / size).astype(np.float32)[:, None]).all()
        assert (pos < ((cell + 1) / size).astype(np.float32)[:, None]).all()
        in_pixels = pos.astype(np.float64) * size - cell[:, None]       # in [0, 1)
        assert np.abs(in_pixels.mean(axis=1) - 0.5).max() < 5 / np.sqrt(12 * n)
        np.testing.assert_allclose(in_pixels.std(axis=1), 1 / np.sqrt(12), rtol=0.1)
    again = sample_positions(np.repeat(pix, n), width, height, "box", np.random.default_rng(1))
    np.testing.assert_array_equal(again[0], u)
    with pytest.raises(ValueError, match="pixel filter 'gauss'"):
        sample_positions(pix, width, height, "gauss")


def test_box_rays_cross_the_pixel_footprint():
    """The sensor's rays through a pixel's box positions, projected onto the image plane
    (camera space, z = 1), lie within the rectangle of the rays through the pixel's corners
    and fill it (their range is over 90 % of its sides)."""
    scene = load_scene(SCENES / "cornell_box.toml")
    width, height, n = 8, 6, 2000
    mt = MitsubaTruth(scene, (width, height), 0, "box")
    to_camera = mt.sensor.world_transform().inverse()

    def plane(u, v):
        d = to_camera @ mt._rays(np.asarray(u, np.float32), np.asarray(v, np.float32)).d
        d = np.stack([np.asarray(c, dtype=np.float64) for c in d], axis=1)
        return d[:, :2] / d[:, 2:]

    x, y = 5, 2
    corners = plane([x / width, (x + 1) / width] * 2, [y / height] * 2 + [(y + 1) / height] * 2)
    low, high = corners.min(axis=0), corners.max(axis=0)
    samples = plane(*sample_positions(np.full(n, y * width + x), width, height, "box",
                                      np.random.default_rng(0)))
    slack = 1e-6 * (high - low)
    assert (samples >= low - slack).all() and (samples <= high + slack).all()
    assert (samples.max(axis=0) - samples.min(axis=0) > 0.9 * (high - low)).all()


def test_box_filter_is_the_footprint_mean():
    """A box-filtered pixel is the mean over its footprint, so on the Cornell box a 16x16 box
    truth (1024 spp) matches a 64x64 one (64 spp) averaged over 4x4 blocks, within 3 times the
    difference's noise (from both renders' two-halves estimates; 0.4-1.6 measured over seeds),
    while the 16x16 centre truth does not (the emitter's edges: over 50 times measured)."""
    scene = load_scene(SCENES / "cornell_box.toml")
    k, bounces = 4, 1
    box = MitsubaTruth(scene, (16, 16), bounces, "box")(1024, seed=0)
    fine = MitsubaTruth(scene, (16 * k, 16 * k), bounces, "box")(64, seed=1)
    centre = MitsubaTruth(scene, (16, 16), bounces)(1024, seed=0)
    assert box.pixel_filter == fine.pixel_filter == "box" and centre.pixel_filter == "centre"
    blocks = fine.image.reshape(16, k, 16, k, 3).mean(axis=(1, 3))

    def noise(t, scale=1):          # sqrt of the summed pixel variances of t's image / scale^2
        return t.noise * np.linalg.norm(t.image) / scale ** 2

    sigma = np.hypot(noise(box), noise(fine, k))
    assert np.linalg.norm(box.image - blocks) <= 3 * sigma
    assert np.linalg.norm(centre.image - blocks) > 10 * np.hypot(noise(centre), noise(fine, k))


def test_box_and_centre_agree_in_mean_on_a_smooth_scene():
    """On lamp_city (no small bright emitter in view) the box and centre truths' means over all
    pixels agree within 5 sigma (sigma from their noise estimates; |z| <= 2.3 measured)."""
    scene = load_scene(SCENES / "lamp_city.toml")
    box = MitsubaTruth(scene, (16, 16), 1, "box")(1024, seed=0)
    centre = MitsubaTruth(scene, (16, 16), 1)(1024, seed=0)
    sigma = np.hypot(box.noise * np.linalg.norm(box.image),
                     centre.noise * np.linalg.norm(centre.image)) / box.image.size
    assert abs(box.image.mean() - centre.image.mean()) <= 5 * sigma
    assert not np.array_equal(box.image, centre.image)


def test_pixel_filter_in_stats_and_key():
    """Stats record the filter (cached stats from before it default to centre); the centre
    key is the key without a filter, the box key another."""
    scene = load_scene(SCENES / "cornell_box.toml")
    image = np.zeros((2, 2, 3), np.float32)
    old = {"spp": 8, "max_bounces": 1, "noise": 0.1, "render_s": 1.0, "variant": "scalar_rgb"}
    assert Truth.from_stats(image, old).pixel_filter == "centre"
    box = Truth(image, 0.1, 1.0, 8, 1, "scalar_rgb", "box")
    assert box.stats()["pixel_filter"] == "box"
    assert Truth.from_stats(image, box.stats()) == box
    key = truth_key(scene, RES, 8, 1, 0, "scalar_rgb")
    assert truth_key(scene, RES, 8, 1, 0, "scalar_rgb", "centre") == key
    assert truth_key(scene, RES, 8, 1, 0, "scalar_rgb", "box") != key


def _two_truths(scene, bounces: int, spp: int):
    """Two independent Mitsuba renders; (their mean, the mean's noise as relative RMSE)."""
    mt = MitsubaTruth(scene, RES, bounces)
    a, b = mt(spp, seed=0), mt(spp, seed=1)
    sigma = relative_rmse(a.image, b.image) / np.sqrt(2)       # one render's noise
    assert 0.5 < a.noise / sigma < 2.0        # the two-halves estimate is that noise
    return (a.image + b.image) / 2, sigma / np.sqrt(2)


def _brute(scene, device, bounces: int, vpls: int):
    return render(scene, device, make_method("brute", seed=0),
                  RenderSettings(vpl_count=vpls, max_bounces=bounces, clamp=1e-4, seed=0,
                                 resolution=RES)).image


def test_direct_light_agrees_with_mitsuba_within_its_noise(default_dev):
    """Direct light only on the Cornell box: brute force over 20k VPLs against the mean of two
    Mitsuba renders is within twice the mean's own noise plus the VPLs' quadrature error
    (3e-4 measured at 5k-20k VPLs; margin 5e-4)."""
    scene = load_scene(SCENES / "cornell_box.toml")
    truth, noise = _two_truths(scene, 0, 1024)
    image = _brute(scene, default_dev, 0, 20_000)
    err = relative_rmse(image, truth)
    assert err <= 2 * noise + 5e-4, (err, noise)
    assert abs(image.sum() / truth.sum() - 1) < 1e-3


def test_full_light_energy_agrees_with_mitsuba(default_dev):
    """Two bounces on the Cornell box: the same energy (to 1 %; the clamp and the VPL set take
    ~0.4 %) and a small relative RMSE (VPL-set noise 2e-3 measured); with one bounce less the
    image loses light, so the bounce count maps to Mitsuba's max_depth."""
    scene = load_scene(SCENES / "cornell_box.toml")
    truth, noise = _two_truths(scene, 2, 1024)
    image = _brute(scene, default_dev, 2, 20_000)
    assert abs(image.sum() / truth.sum() - 1) < 0.01
    assert relative_rmse(image, truth) <= 2 * noise + 0.006
    one_bounce = _brute(scene, default_dev, 1, 20_000)
    assert one_bounce.sum() / truth.sum() < 0.99


def test_truth_command(tmp_path):
    """`wspd-cl truth` writes the image and its statistics, and reads its cache the second time."""
    out, stats = tmp_path / "t.exr", tmp_path / "t.json"
    args = [str(SCENES / "cornell_box.toml"), "--resolution", "16x12", "--spp", "8", "-q",
            "--cache", str(tmp_path / "cache"), "-o", str(out), "--stats", str(stats)]
    assert exit_code(["truth", *args]) == 0
    first = json.loads(stats.read_text())
    assert first["cached"] is False and first["spp"] == 8 and first["resolution"] == [16, 12]
    from wspd_cl.images.files import read_image
    image = read_image(out)
    assert image.shape == (12, 16, 3) and image.max() > 0 and np.isfinite(image).all()
    assert exit_code(["truth", *args]) == 0
    assert json.loads(stats.read_text())["cached"] is True
    np.testing.assert_array_equal(read_image(out), image)


def test_truth_command_box_filter(tmp_path, capsys):
    """`--pixel-filter box` writes the box truth, says so in the statistics and the summary, and
    keys the cache apart from the centre truth."""
    out, stats = tmp_path / "t.exr", tmp_path / "t.json"
    args = [str(SCENES / "cornell_box.toml"), "--resolution", "16x12", "--spp", "8",
            "--cache", str(tmp_path / "cache"), "-o", str(out), "--stats", str(stats)]
    assert exit_code(["truth", *args, "--pixel-filter", "box"]) == 0
    assert "box pixel filter" in capsys.readouterr().err
    first = json.loads(stats.read_text())
    assert first["pixel_filter"] == "box" and first["cached"] is False
    from wspd_cl.images.files import read_image
    image = read_image(out)
    assert image.shape == (12, 16, 3) and image.max() > 0 and np.isfinite(image).all()
    assert exit_code(["truth", *args, "-q"]) == 0
    centre = json.loads(stats.read_text())
    assert centre["pixel_filter"] == "centre" and centre["cached"] is False
    assert not np.array_equal(read_image(out), image)


@pytest.mark.parametrize("args, message", [
    (["--pixel-filter", "bogus"], "argument --pixel-filter: invalid choice: 'bogus'"),
    (["--spp", "3"], "--spp 3: use an even count"),
    (["--resolution", "0x4"], "width and height must be positive"),
    (["--cache", "x", "--no-cache"], "--cache and --no-cache exclude each other"),
])
def test_truth_bad_options(tmp_path, capsys, args, message):
    out = tmp_path / "t.exr"
    code = exit_code(["truth", str(SCENES / "cornell_box.toml"), "-o", str(out), *args])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(messages(err)) == 1
    assert not out.exists()


def test_truth_without_mitsuba(tmp_path, capsys, monkeypatch):
    """Without the extra: one line naming it, exit 2, nothing written."""
    import sys

    from wspd_cl.truth import mitsuba as truth
    monkeypatch.setitem(sys.modules, "mitsuba", None)        # import mitsuba -> ImportError
    truth.choose_variant.cache_clear()
    try:
        code = exit_code(["truth", str(SCENES / "cornell_box.toml"), "-o", str(tmp_path / "t.exr")])
    finally:
        truth.choose_variant.cache_clear()
    err = capsys.readouterr().err
    assert code == 2 and "pip install 'wspd-cl[truth]'" in err and len(messages(err)) == 1
    assert not list(tmp_path.iterdir())
