"""Stochastic Lightcuts (methods/slc.py, kernels/slc.cl): unbiased against brute force on the same
VPLs over many seeds, on the bundled and the stress scenes; a cut of every VPL is brute force
exactly; the cut sizes; its parameter's bad input."""
import warnings
from dataclasses import replace

import numpy as np
import pytest

from conftest import SCENES, exit_code
from wspd_cl.base.settings import RenderSettings
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.base.errors import UserError
from wspd_cl.methods import make_method
from wspd_cl.pipeline.render import render
from wspd_cl.scene.loader import load_scene
from wspd_cl.tracing.vpls import VPLs

SEEDS = 48          # renders averaged per convergence check
Z = 3.0             # the tolerance, in standard errors of the mean


def _load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")        # degenerate_triangles warns of what it drops
        return load_scene(path)


def _inputs(dev, scene, n_vpls, resolution=(12, 12)):
    """Brute force of scene (its VPLs, reference image) and the render arguments every method of
    the check shares."""
    kw = dict(settings=RenderSettings(vpl_count=n_vpls, max_bounces=scene.settings.max_bounces,
                                      clamp=scene.settings.clamp, seed=0, resolution=resolution),
              bvh=build_bvh(scene.triangles), progress=False)
    ref = render(scene, dev, make_method("brute"), **kw)
    return ref, {**kw, "vpls": ref.vpls}


def check_unbiased(dev, scene, n_vpls, cut_size, seeds=SEEDS):
    """The mean of `seeds` SLC images (one light tree, seeds 0 .. seeds - 1) against brute force
    on the same VPLs: (1) ||mean - ref||_2 <= Z * sqrt(sum of the per-pixel variances of the
    mean), the error an unbiased estimator has on average being exactly that root; (2) the image
    total within Z standard errors of the mean total. Returns the images' spread against ref
    (the median relative RMSE of one render, that of the mean), for the caller to see that there
    is noise."""
    ref, kw = _inputs(dev, scene, n_vpls)
    first = render(scene, dev, make_method("slc", cut_size=cut_size), **kw)
    images = np.stack([first.image] + [
        render(scene, dev, make_method("slc", cut_size=cut_size, seed=s),
               structure=first.structure, **kw).image for s in range(1, seeds)]).astype(np.float64)
    target = ref.image.astype(np.float64)
    mean = images.mean(axis=0)
    var_of_mean = images.var(axis=0, ddof=1) / seeds
    err = np.linalg.norm(mean - target)
    tol = 1e-6 * np.linalg.norm(target) + 1e-30       # float rounding where there is no noise
    assert err <= Z * np.sqrt(var_of_mean.sum()) + tol, (scene.name, err, np.sqrt(var_of_mean.sum()))
    totals = images.sum(axis=(1, 2, 3))
    stderr = totals.std(ddof=1) / np.sqrt(seeds)
    assert abs(totals.mean() - target.sum()) <= Z * stderr + tol, (scene.name, totals.mean(),
                                                                    target.sum(), stderr)
    norm = np.linalg.norm(target)
    one = np.median(np.sqrt(((images - target) ** 2).sum(axis=(1, 2, 3)))) / norm
    return one, err / norm


@pytest.mark.parametrize("name", ["cornell_box", "lamp_city", "sphere_hall"])
def test_the_mean_converges_to_brute_force_on_the_bundled_scenes(dev, name):
    one, mean = check_unbiased(dev, _load(SCENES / f"{name}.toml"), 2000, 32)
    assert one > 1e-3 and mean < one / 3        # noise, and it averages away (sqrt(48) ~ 7)


STRESS = ["slat_comb", "thin_occluder", "light_at_wall", "extreme_intensities", "coincident_vpls",
          "colinear_vpls", "coplanar_vpls", "tiny_scale", "huge_scale", "one_vpl"]


@pytest.mark.parametrize("case", STRESS)
def test_the_mean_converges_to_brute_force_on_the_stress_scenes(dev, case):
    scene = _load(SCENES / "stress" / f"{case}.toml")
    n = min(1000, scene.settings.vpl_count)
    check_unbiased(dev, scene, n, min(16, n))


def test_a_cut_of_every_vpl_is_brute_force(dev):
    """cut_size = the VPL count: every VPL drawn with probability 1, the same shadow rays."""
    scene = _load(SCENES / "cornell_box.toml")
    ref, kw = _inputs(dev, scene, 400, (16, 16))
    with warnings.catch_warnings():
        warnings.simplefilter("error")                 # no warning at exactly the count
        r = render(scene, dev, make_method("slc", cut_size=400, seed=5), **kw)
    np.testing.assert_allclose(r.image, ref.image, rtol=1e-5, atol=1e-7 * ref.image.max())
    np.testing.assert_array_equal(r.rays, ref.rays)
    np.testing.assert_array_equal(r.clusters, ref.clusters)
    with pytest.warns(UserWarning, match="--cut-size 5000 is above the 400 VPLs"):
        big = render(scene, dev, make_method("slc", cut_size=5000), **kw)
    np.testing.assert_array_equal(big.image, r.image)       # clamped: the same cut and draws


def test_every_cut_holds_cut_size_nodes_and_a_ray_at_most_each(dev):
    """Where the camera ray hits, the cut has exactly min(cut_size, VPLs) nodes (the tree has
    that many to split); at most one shadow ray per node; seeds change the image, not the cut."""
    scene = _load(SCENES / "lamp_city.toml")
    ref, kw = _inputs(dev, scene, 500, (16, 16))
    hit = ref.clusters > 0
    for k in (1, 3, 64):
        r = render(scene, dev, make_method("slc", cut_size=k), **kw)
        assert (r.clusters[hit] == k).all() and (r.clusters[~hit] == 0).all()
        assert (r.rays <= r.clusters).all()
    other = render(scene, dev, make_method("slc", cut_size=64, seed=1), **kw)
    np.testing.assert_array_equal(other.clusters, r.clusters)
    assert not np.array_equal(other.image, r.image)


def test_one_vpl(dev):
    scene = _load(SCENES / "cornell_box.toml")
    ref, kw = _inputs(dev, scene, 400, (8, 8))
    one = VPLs.from_arrays(ref.vpls.position[:1, :3], ref.vpls.intensity[:1, :3],
                           ref.vpls.normal[:1, :3])
    kw["vpls"], kw["settings"] = one, replace(kw["settings"], vpl_count=1)
    brute = render(scene, dev, make_method("brute"), **kw)
    with pytest.warns(UserWarning, match="above the 1 VPLs"):
        r = render(scene, dev, make_method("slc", cut_size=4), **kw)
    np.testing.assert_allclose(r.image, brute.image, rtol=1e-6)
    assert r.clusters.max() == 1


@pytest.mark.parametrize("value", [0, -3, 2.5, "8", True, [], float("nan"), float("inf")])
def test_bad_cut_sizes_are_user_errors(value):
    with pytest.raises(UserError, match="--cut-size must be a whole number >= 1"):
        make_method("slc", cut_size=value)
    assert make_method("slc", cut_size=16.0).cut_size == 16      # a whole float: the bench's knob


@pytest.mark.parametrize("args", [["--cut-size", "0"], ["--cut-size", "2.5"],
                                  ["--cut-size", "-1"], ["--method", "lightcuts", "--cut-size", "8"]])
def test_bad_cut_sizes_on_the_command_line(tmp_path, capsys, args):
    out = tmp_path / "x.png"
    code = exit_code(["render", str(SCENES / "cornell_box.toml"), "--method", "slc", *args,
                      "--resolution", "8x8", "--vpls", "100", "-o", str(out)])
    assert code == 2 and not out.exists()
    assert "--cut-size" in capsys.readouterr().err
