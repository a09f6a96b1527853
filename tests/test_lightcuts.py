"""Lightcuts kernels: true error bounds, cuts that partition the VPLs, error control, limits."""
import numpy as np
import pytest

from conftest import SCENES
from scenes_util import open_floor_with_vpls, random_shading_points
from wspd_cl.base.settings import RenderSettings
from wspd_cl.base.arrays import padded4
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.tracing.packed_scene import upload_scene
from wspd_cl.structures.lightcuts_tree import build_light_tree
from wspd_cl.methods import make_method
from wspd_cl.structures.lightcuts_tree import light_tree_arrays
from wspd_cl.methods.lightcuts import Lightcuts
from wspd_cl.pipeline.render import render
from wspd_cl.scene.loader import load_scene
from wspd_cl.tracing.vpls import VPLs, generate_vpls

LUM = np.array([0.2126, 0.7152, 0.0722])


def cornell_vpls(dev, n, seed=0):
    scene = load_scene(SCENES / "cornell_box.toml")
    bvh = build_bvh(scene.triangles)
    vpls, _ = generate_vpls(upload_scene(dev, scene, bvh),
                            RenderSettings(vpl_count=n, max_bounces=2, seed=seed))
    return scene, bvh, vpls


@pytest.mark.parametrize("vpl_set", ["cornell", "two-sided slab"])
def test_bounds_are_upper_bounds(dev, vpl_set):
    scene, _, vpls = cornell_vpls(dev, 3000)
    if vpl_set == "two-sided slab":    # pairs of VPLs at one point with opposite normals
        vpls.normal[1::2, :3] = -vpls.normal[0::2, :3]
        vpls.position[1::2] = vpls.position[0::2]
    pos, nrm, inten = (a[:, :3].astype(np.float64) for a in (vpls.position, vpls.normal, vpls.intensity))
    tree = build_light_tree(pos, inten, nrm)
    rng = np.random.default_rng(1)
    k = 4000
    points, normals = random_shading_points(scene, k, rng)
    size = tree.end - tree.start
    candidates = np.flatnonzero((tree.left >= 0) & (size <= 600))
    nodes = rng.choice(candidates, k)
    nodes[:200] = tree.root                     # and the largest clusters
    nodes[200:400] = rng.choice(np.flatnonzero(size > 600), 200)
    dmin2 = (0.01 * scene.diagonal) ** 2
    arrays = light_tree_arrays(tree)
    bufs = {name: dev.upload(arrays[name]) for name in ("lt_lo", "lt_hi", "lt_cone")}
    out = dev.array(np.float32, k)
    kernel = dev.programs.kernel("lightcuts.cl", "node_bounds")
    kernel(dev.queue, (k,), points=dev.upload(padded4(points)),
           normals=dev.upload(padded4(normals)), node_ids=dev.upload(nodes.astype(np.int32)),
           n=k, **bufs, dmin2=dmin2, out=out)
    bound = dev.read(out).astype(np.float64)
    tight = 0
    for i in range(k):
        members = tree.leaf_order[tree.start[nodes[i]]:tree.end[nodes[i]]]
        w = pos[members] - points[i]
        d2 = (w * w).sum(1)
        d = np.sqrt(d2)
        cos_p = np.maximum((w @ normals[i]) / d, 0)
        cos_x = np.maximum(-(w * nrm[members]).sum(1) / d, 0)
        exact = (inten[members] * (cos_p * cos_x / np.maximum(d2, dmin2) / np.pi)[:, None]).sum(0)
        upper = tree.intensity[nodes[i]] * bound[i]
        assert (exact <= upper * (1 + 1e-4) + 1e-12 * upper.max()).all(), (i, exact, upper)
        tight += exact @ LUM > 0.1 * (upper @ LUM)
    assert tight > 0.05 * k            # not vacuous: often within 10x of the truth


def _render(dev, scene, bvh, vpls, method, res=(24, 24), clamp=0.01):
    return render(scene, dev, method,
                  RenderSettings(vpl_count=len(vpls), max_bounces=2, clamp=clamp, seed=0,
                                 resolution=res),
                  vpls=vpls, bvh=bvh)


def test_cuts_partition_the_vpls(dev):
    scene, bvh, vpls = cornell_vpls(dev, 2000)
    capacity, res = 400, (20, 20)
    method = Lightcuts(error=0.02, max_cut=400, record_cuts=capacity)
    result = _render(dev, scene, bvh, vpls, method, res)
    cuts = result.diagnostics["cut_nodes"]
    sizes = result.clusters.ravel()
    tree = result.structure.tree
    checked = 0
    for i, size in enumerate(sizes):
        if size == 0:
            continue
        c = cuts[i, :size]
        s, e = np.sort(tree.start[c]), np.sort(tree.end[c])
        assert s[0] == 0 and e[-1] == len(vpls) and (s[1:] == e[:-1]).all()
        checked += 1
    assert checked > 0.8 * len(sizes) and sizes.max() > 1


def test_error_is_bounded_without_occluders(dev):
    """With visibility 1 everywhere, a pixel's error is at most the sum of its cut's bounds, and
    the cut stops once each bound is below `error` of the estimate."""
    scene, vpls = open_floor_with_vpls()
    n = len(vpls)
    bvh = build_bvh(scene.triangles)
    ref = _render(dev, scene, bvh, vpls, make_method("brute"), (32, 32))
    error = 0.02
    method = make_method("lightcuts", error=error, max_cut=3000)
    r = _render(dev, scene, bvh, vpls, method, (32, 32))
    lum_ref, lum = (ref.image @ LUM).ravel(), (r.image @ LUM).ravel()
    assert (lum_ref > 0).mean() > 0.9 and r.stats["cut_truncated_pixels"] == 0
    bound = r.diagnostics["pixel_bounds"].astype(np.float64)
    assert (np.abs(lum - lum_ref) <= bound * (1 + 1e-4) + 1e-6 * lum_ref).all()
    assert (bound > 0).mean() > 0.9                                  # the test is not vacuous
    assert r.stats["clusters_per_pixel"]["mean"] < n / 4            # and it does cluster
    rel = np.abs(lum - lum_ref)[lum_ref > 0] / lum_ref[lum_ref > 0]
    assert np.median(rel) < 2 * error        # measured: median 0.017, p99 0.056 (README)


@pytest.mark.parametrize("case", ["error 0", "one vpl", "duplicates"])
def test_limits_reproduce_brute_force(dev, case):
    scene, bvh, vpls = cornell_vpls(dev, 300)
    if case == "one vpl":
        vpls = VPLs(vpls.position[:1], vpls.normal[:1], vpls.intensity[:1], 1, 0, 0)
    if case == "duplicates":        # every VPL three times over
        vpls = VPLs(*(np.repeat(a, 3, axis=0) for a in (vpls.position, vpls.normal, vpls.intensity)),
                    vpls.n_paths, 0, 2)
    ref = _render(dev, scene, bvh, vpls, make_method("brute"))
    error = 0.0 if case != "one vpl" else 0.02
    r = _render(dev, scene, bvh, vpls, make_method("lightcuts", error=error, max_cut=len(vpls)))
    np.testing.assert_allclose(r.image, ref.image, rtol=1e-4, atol=1e-5 * ref.image.max())
    assert r.stats["cut_truncated_pixels"] == 0


def test_identical_vpls_are_one_exact_cluster(dev):
    scene, bvh, vpls = cornell_vpls(dev, 50)
    for a in (vpls.position, vpls.normal, vpls.intensity):
        a[:] = a[7]
    ref = _render(dev, scene, bvh, vpls, make_method("brute"))
    r = _render(dev, scene, bvh, vpls, make_method("lightcuts", error=0.0))
    np.testing.assert_allclose(r.image, ref.image, rtol=1e-4, atol=1e-6 * ref.image.max())
    assert r.stats["clusters_per_pixel"]["max"] == 1


def test_no_cluster_of_a_cut_holds_its_point(dev):
    """A cluster whose box holds the shading point is always refined (its bound, clamped at the
    clamp distance, could be small), whatever the error."""
    from wspd_cl.tracing.gbuffer import primary_gbuffer
    scene, bvh, vpls = cornell_vpls(dev, 2000)
    for error in (0.02, 0.5):
        method = Lightcuts(error=error, max_cut=2000, record_cuts=2000)
        result = _render(dev, scene, bvh, vpls, method, (20, 20))
        g = primary_gbuffer(upload_scene(dev, scene, bvh), RenderSettings(resolution=(20, 20)))
        tree = result.structure.tree
        for i in np.flatnonzero(g.hit):
            c = result.diagnostics["cut_nodes"][i, :result.clusters.ravel()[i]]
            c = c[tree.left[c] >= 0]                 # inner nodes
            p = g.pos[i, :3]
            inside = ((tree.lo[c] <= p) & (p <= tree.hi[c])).all(axis=1)
            point_like = (tree.lo[c] == tree.hi[c]).all(axis=1) & (tree.cone_angle[c] == 0)
            assert not (inside & ~point_like).any()
