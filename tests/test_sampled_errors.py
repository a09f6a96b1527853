"""Errors estimated on a sampled subset of pixels (wspd_cl/images/sampled.py; issue 40): the
subset is stratified and fair, brute force over the subset is the full render's pixels bit for
bit, and at 128 x 128 every method's full-image relative RMSE and p99 relative error lie in the
99.9 % intervals estimated from 1 pixel in 16."""
import math
from dataclasses import replace

import numpy as np
import pytest

from conftest import SCENES
from wspd_cl.base.errors import UserError
from wspd_cl.base.settings import RenderSettings
from wspd_cl.images.metrics import compare_images
from wspd_cl.images.sampled import (sampled_error_percentile, sampled_relative_rmse,
                                    stratified_pixels)
from wspd_cl.methods import METHOD_NAMES, make_method
from wspd_cl.pipeline.render import render
from wspd_cl.scene.loader import load_scene
from wspd_cl.tracing.vpls import generate_vpls


@pytest.mark.parametrize("width, height, count", [(128, 128, 1024), (1920, 1080, 16384),
                                                  (64, 48, 7), (5, 3, 15), (640, 2, 64)])
def test_stratified_pixels_are_one_per_stratum(width, height, count):
    pixels = stratified_pixels(width, height, count, seed=3)
    assert len(pixels) == count and (np.diff(pixels) >= 0).all()
    assert pixels.min() >= 0 and pixels.max() < width * height
    again = stratified_pixels(width, height, count, seed=3)
    assert np.array_equal(pixels, again)
    assert not np.array_equal(pixels, stratified_pixels(width, height, count, seed=4)) \
        or count == width * height


def test_every_pixel_has_the_same_chance():
    """Over many seeds each pixel of a 10 x 6 image is drawn 8 / 60 of the time (8 strata of
    7.5 x 1.5 pixels: edges inside pixels), within 5 standard deviations."""
    counts = np.zeros(60)
    seeds = 3000
    for seed in range(seeds):
        np.add.at(counts, stratified_pixels(10, 6, 8, seed), 1)
    p = 8 / 60
    sd = math.sqrt(seeds * p * (1 - p))
    assert np.abs(counts - seeds * p).max() < 5 * sd, counts


@pytest.mark.parametrize("count", [0, -1, 128 * 128 + 1])
def test_a_sample_count_out_of_range_is_a_one_line_error(count):
    with pytest.raises(UserError, match="sampled pixels"):
        stratified_pixels(128, 128, count, 0)


@pytest.fixture(scope="module")
def cornell():
    return load_scene(SCENES / "cornell_box.toml")


@pytest.mark.parametrize("spp", [1, 4])
def test_brute_force_on_sampled_pixels_is_the_full_render_there(dev, cornell, spp):
    settings = replace(cornell.settings, vpl_count=800, resolution=(24, 20), spp=spp)
    full = render(cornell, dev, make_method("brute"), settings)
    pixels = stratified_pixels(24, 20, 60, seed=1)
    part = render(cornell, dev, make_method("brute"), settings, vpls=full.vpls, pixels=pixels)
    assert part.image.shape == (1, 60, 3)
    np.testing.assert_array_equal(part.image[0], full.image.reshape(-1, 3)[pixels])
    np.testing.assert_array_equal(part.rays[0], full.rays.ravel()[pixels])


def test_a_grouped_method_renders_whole_images_only(dev, cornell):
    settings = replace(cornell.settings, vpl_count=200, resolution=(16, 16))
    with pytest.raises(ValueError, match="whole images"):
        render(cornell, dev, make_method("wspd-tiles"), settings, pixels=np.arange(10))


def test_sampled_errors_cover_the_full_images_errors(dev, cornell):
    """128 x 128, 1000 VPLs, every method at its default: the full image's relative RMSE and p99
    relative error lie in the intervals estimated from 1024 stratified pixels of a brute-force
    render of those pixels alone."""
    settings = replace(cornell.settings, vpl_count=1000, resolution=(128, 128))
    from wspd_cl.tracing.packed_scene import upload_scene
    from wspd_cl.structures.bvh import build_bvh
    bvh = build_bvh(cornell.triangles)
    vpls, _ = generate_vpls(upload_scene(dev, cornell, bvh),
                            RenderSettings(vpl_count=1000, max_bounces=settings.max_bounces,
                                           seed=settings.seed))
    common = {"vpls": vpls, "bvh": bvh}
    ref = render(cornell, dev, make_method("brute"), settings, **common).image
    pixels = stratified_pixels(128, 128, 1024, seed=0)
    sub_ref = render(cornell, dev, make_method("brute"), settings, **common,
                     pixels=pixels).image[0]
    np.testing.assert_array_equal(sub_ref, ref.reshape(-1, 3)[pixels])
    for name in METHOD_NAMES:
        if name == "brute":
            continue
        image = render(cornell, dev, make_method(name), settings, **common).image
        full = compare_images(ref, image)
        test = image.reshape(-1, 3)[pixels]
        rmse = sampled_relative_rmse(test, sub_ref)
        p99 = sampled_error_percentile(test, sub_ref, 99.0)
        assert rmse.covers(full["relative_rmse"]), (name, rmse, full["relative_rmse"])
        assert p99.covers(full["relative_error"]["p99"]), (name, p99, full["relative_error"])
        assert rmse.high < 4 * rmse.low, (name, rmse)     # within 2x each way at 1 pixel in 16
