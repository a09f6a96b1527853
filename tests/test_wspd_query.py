"""The octree query kernels: partitions, agreement with a numpy implementation, limits, images."""
import numpy as np
import pytest

from conftest import SCENES
from reference import octree_query
from test_octree import point_set
from wspd_cl.base.settings import RenderSettings
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.structures.octree_arrays import list_clusters, octree_arrays, octree_structure_arrays
from wspd_cl.tracing.packed_scene import upload_scene
from wspd_cl.methods import make_method
from wspd_cl.methods.wspd import DEFAULT_EPS
from wspd_cl.structures.octree import build_octree
from wspd_cl.pipeline.render import render
from wspd_cl.scene.loader import load_scene
from wspd_cl.tracing.vpls import VPLs, generate_vpls
from wspd_cl.structures.wspd_pairs import wspd_pairs

# relative RMSE of wspd at the default eps against brute force on the Cornell box (README)
DOCUMENTED_RMSE = 0.01


def make_vpls(pos, rng):
    return VPLs.from_arrays(pos, rng.random((len(pos), 3)) + 0.1)


def check_partition(tree, clusters):
    """The nodes' VPL ranges tile [0, n) exactly once."""
    s, e = tree.start[clusters], tree.end[clusters]
    order = np.argsort(s)
    return s[order][0] == 0 and e[order][-1] == len(tree.vpl_order) and \
        (s[order][1:] == e[order][:-1]).all()


@pytest.mark.parametrize("kind", ["surface", "clustered", "duplicates"])
@pytest.mark.parametrize("cut", [False, True])
def test_clusters_partition_and_match_numpy(dev, kind, cut):
    rng = np.random.default_rng(5)
    if kind == "surface":        # VPLs on the faces of a box, like a room's
        pos = rng.random((3000, 3))
        face = rng.integers(0, 6, 3000)
        pos[np.arange(3000), face % 3] = face // 3
    else:
        pos = point_set(kind, 3000, rng)
    vpls = make_vpls(pos, rng)
    tree = build_octree(pos, vpls.intensity[:, :3])
    eps = 0.5
    wspd = None if cut else wspd_pairs(tree, eps)
    dtree = {k: dev.upload(a) for k, a in octree_structure_arrays(tree, wspd, vpls).items()}
    # query points on and off the VPLs' surfaces, near and far
    lo, hi = pos.min(0), pos.max(0)
    q = np.r_[pos[rng.integers(0, 3000, 500)] + rng.normal(size=(500, 3)) * 1e-3,
              lo + rng.random((1000, 3)) * (hi - lo),
              lo + (rng.random((500, 3)) * 6 - 3) * (hi - lo)]
    lists = list_clusters(dev, dtree, q, eps, cut)
    arrays = octree_arrays(tree, wspd)
    assert all(check_partition(tree, c) for c in lists)
    same = [sorted(c.tolist()) == sorted(octree_query(arrays, p, eps, cut)) for p, c in zip(q, lists)]
    assert np.mean(same) >= 0.99       # float32 ties at the thresholds may flip a decision
    sizes = np.array([len(c) for c in lists])
    assert sizes.max() < len(tree.vpl_order) and sizes.min() >= 1


@pytest.mark.parametrize("method", ["wspd", "octree-cut"])
def test_small_eps_reproduces_brute_force(dev, method):
    scene = load_scene(SCENES / "cornell_box.toml")
    bvh = build_bvh(scene.triangles)
    vpls, _ = generate_vpls(upload_scene(dev, scene, bvh),
                            RenderSettings(vpl_count=500, max_bounces=2, seed=0))
    kw = dict(settings=RenderSettings(vpl_count=500, max_bounces=2, clamp=0.01, seed=0,
                                      resolution=(24, 24)),
              vpls=vpls, bvh=bvh)
    ref = render(scene, dev, make_method("brute"), **kw)
    r = render(scene, dev, make_method(method, eps=1e-7), **kw)
    np.testing.assert_allclose(r.image, ref.image, rtol=1e-4, atol=1e-6 * ref.image.max())
    np.testing.assert_array_equal(r.clusters, ref.clusters)


@pytest.mark.parametrize("method", ["wspd", "octree-cut"])
@pytest.mark.parametrize("case", ["one vpl", "one point"])
def test_degenerate_vpl_sets_are_exact(dev, method, case):
    scene = load_scene(SCENES / "cornell_box.toml")
    bvh = build_bvh(scene.triangles)
    vpls, _ = generate_vpls(upload_scene(dev, scene, bvh),
                            RenderSettings(vpl_count=200, max_bounces=2, seed=0))
    if case == "one vpl":
        vpls = VPLs(vpls.position[:1], vpls.normal[:1], vpls.intensity[:1], 1, 0, 0)
    else:       # 200 VPLs at the position of the first, with their own normals and intensities
        vpls.position[:, :3] = vpls.position[0, :3]
    kw = dict(settings=RenderSettings(vpl_count=1, max_bounces=0, clamp=0.01, seed=0,
                                      resolution=(16, 16)),
              vpls=vpls, bvh=bvh)
    ref = render(scene, dev, make_method("brute"), **kw)
    r = render(scene, dev, make_method(method, eps=DEFAULT_EPS), **kw)
    np.testing.assert_allclose(r.image, ref.image, rtol=1e-4, atol=1e-6 * ref.image.max())
    assert r.stats["clusters_per_pixel"]["max"] == 1


def test_wspd_default_eps_error_on_cornell_box(dev):
    scene = load_scene(SCENES / "cornell_box.toml")
    bvh = build_bvh(scene.triangles)
    vpls, _ = generate_vpls(upload_scene(dev, scene, bvh),
                            RenderSettings(vpl_count=3000, max_bounces=2, seed=0))
    kw = dict(settings=RenderSettings(vpl_count=3000, max_bounces=2, clamp=0.01, seed=0,
                                      resolution=(48, 48)),
              vpls=vpls, bvh=bvh)
    ref = render(scene, dev, make_method("brute"), **kw)
    r = render(scene, dev, make_method("wspd"), **kw)
    rmse = np.linalg.norm(r.image - ref.image) / np.linalg.norm(ref.image)
    assert rmse <= DOCUMENTED_RMSE
    assert r.stats["clusters_per_pixel"]["mean"] < 0.5 * 3000     # and it clusters
    assert r.stats["wspd_pairs"] > 0 and r.stats["octree_nodes"] > 3000


def test_the_octree_normal_cones_bound_the_vpl_normals(dev):
    """The octree's normal cones as the kernels would read them (float32, through a device
    array and back): each node's cone holds the normals of its VPLs."""
    rng = np.random.default_rng(3)
    pos = rng.random((2000, 3))
    nrm = rng.normal(size=(2000, 3)) + [0, 0, 2.0]
    vpls = VPLs.from_arrays(pos, rng.random((2000, 3)) + 0.1, nrm / np.linalg.norm(nrm, axis=1)[:, None])
    tree = build_octree(pos, vpls.intensity[:, :3], vpls.normal[:, :3])
    cone = dev.read(dev.upload(octree_arrays(tree, None)["cone"]))
    np.testing.assert_array_equal(cone, octree_arrays(tree, None)["cone"])
    slot_normals = vpls.normal[tree.vpl_order, :3]
    for node in rng.choice(len(tree), 300, replace=False):
        members = slot_normals[tree.start[node]:tree.end[node]]
        assert (members @ cone[node, :3] >= cone[node, 3] - 1e-5).all()
    assert (cone[:, 3] > 0).mean() > 0.5          # not vacuous: most cones are narrower than 90°


@pytest.mark.parametrize("cut", [False, True])
@pytest.mark.parametrize("eps", [0.5, 2.0, 4.0])
def test_no_cluster_holds_or_fails_to_separate_the_point(dev, cut, eps):
    """Every cluster of the answer other than a leaf is well separated from {q} as the kernel
    tests it (float32), so q lies outside its ball and box, for eps above 1 too (an
    untested acceptance of far partners let ~0.1 % through, and for eps > 1 clusters holding q)."""
    rng = np.random.default_rng(11)
    pos = rng.random((3000, 3))
    face = rng.integers(0, 6, 3000)
    pos[np.arange(3000), face % 3] = face // 3
    vpls = make_vpls(pos, rng)
    tree = build_octree(pos, vpls.intensity[:, :3])
    wspd = None if cut else wspd_pairs(tree, eps)
    dtree = {k: dev.upload(a) for k, a in octree_structure_arrays(tree, wspd, vpls).items()}
    q = np.r_[pos[rng.integers(0, 3000, 1000)] + rng.normal(size=(1000, 3)) * 1e-2,
              rng.random((1000, 3))]
    arrays = octree_arrays(tree, wspd)
    ball = arrays["ball"]
    for p, clusters in zip(q.astype(np.float32), list_clusters(dev, dtree, q, eps, cut)):
        inner = clusters[~tree.is_leaf[clusters]]
        c, r = ball[inner, :3], ball[inner, 3]
        d = np.sqrt(((c - p) ** 2).sum(1, dtype=np.float32))
        assert (np.float32(2) * r < np.float32(eps) * (d - r)).all()
        inside = ((tree.lo[inner] <= p) & (p <= tree.hi[inner])).all(axis=1)
        assert not inside.any()
