"""The light and lit trees built on the device (kernels/ploc.cl, kernels/lit_build.cl) against
the numpy builds: every invariant of the numpy trees (float32 tolerances), the merge metric the
agglomeration minimises, the representatives' odds, one tree on every device, the memory check."""
import numpy as np
import pytest

from conftest import devices_under_test
from test_lighttree import check_tree, random_normals
from test_octree import KINDS, point_set
from test_wspd_lit import arrays64, check_lit_tree, vpl_set
from wspd_cl.device.opencl import Device
from wspd_cl.structures.light_trees_on_device import (DEVICE_BYTES_PER_VPL, build_light_tree_on_device,
                                      build_lit_tree_on_device)
from wspd_cl.base.errors import UserError
from wspd_cl.structures.lightcuts_tree import build_light_tree
from wspd_cl.structures.wspd_lit_tree import normal_buckets

F32 = dict(rtol=1e-4, angle_tol=1e-5)      # float32 sums; cones widened by ~1e-6 per merge


def vpl_arrays(kind, n, seed):
    """float32 positions, intensities and unit normals of a point set of test_octree."""
    rng = np.random.default_rng(seed)
    pos = point_set(kind, n, rng).astype(np.float32)
    return pos, rng.random((n, 3)).astype(np.float32), random_normals(n, rng).astype(np.float32)


def merge_cost_total(tree, pos):
    """The Lightcuts metric summed over the inner nodes (what the agglomeration keeps low)."""
    inner = tree.left >= 0
    d2 = ((tree.hi[inner] - tree.lo[inner]) ** 2).sum(1)
    c2 = ((pos.max(0) - pos.min(0)).astype(np.float64) ** 2).sum()
    return (tree.luminance[inner] * (d2 + c2 * (1 - np.cos(tree.cone_angle[inner])) ** 2)).sum()


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n", [1, 2, 3, 1000])
@pytest.mark.parametrize("buckets", [False, True])
def test_device_light_tree_invariants(dev, kind, n, buckets):
    pos, inten, nrm = vpl_arrays(kind, n, n)
    tree, times = build_light_tree_on_device(dev, pos, inten, nrm, seed=3, buckets=buckets)
    check_tree(*(a.astype(np.float64) for a in (pos, inten, nrm)), tree, **F32)
    assert (times.rounds == 0) == (n == 1)
    if buckets and n > 1:      # no node below the buckets' join mixes two buckets
        b = normal_buckets(nrm.astype(np.float64))
        mixed = [len(np.unique(b[tree.leaf_order[s:e]])) > 1 for s, e in zip(tree.start, tree.end)]
        assert sum(mixed) == len(np.unique(b)) - 1


@pytest.mark.parametrize("kind", ["random", "duplicates", "coplanar", "colinear"])
def test_device_tree_keeps_the_numpy_trees_merge_cost(dev, kind):
    """The same clustering in float32: the summed merge metric within 2 % of numpy's."""
    pos, inten, nrm = vpl_arrays(kind, 5000, 11)
    device_tree, _ = build_light_tree_on_device(dev, pos, inten, nrm)
    host_tree = build_light_tree(*(a.astype(np.float64) for a in (pos, inten, nrm)))
    dev_cost, host_cost = merge_cost_total(device_tree, pos), merge_cost_total(host_tree, pos)
    assert dev_cost <= 1.02 * host_cost + 1e-30 and host_cost <= 1.02 * dev_cost + 1e-30


def max_rounds(n):
    return int(np.ceil(np.log(n) / -np.log1p(-1 / 64))) + 1


def test_chains_and_duplicates_finish_in_few_rounds(dev):
    """An intensity ramp on a line (nearest neighbours form chains) and 20000 coincident VPLs:
    every round merges at least 1/64 of the clusters (the fallback pairing where mutual pairs
    are fewer), so the rounds are at most log(n) / -log(1 - 1/64)."""
    n = 6000
    pos = np.c_[np.linspace(0, 1, n), np.zeros(n), np.zeros(n)].astype(np.float32)
    inten = (np.linspace(1, 100, n)[:, None] * np.ones(3)).astype(np.float32)
    nrm = np.tile(np.float32([0, 1, 0]), (n, 1))
    tree, times = build_light_tree_on_device(dev, pos, inten, nrm)
    check_tree(pos.astype(np.float64), inten.astype(np.float64), nrm.astype(np.float64), tree,
               **F32)
    assert times.rounds <= max_rounds(n)
    same = np.tile(np.float32([1, 2, 3]), (20000, 1))
    tree, times = build_light_tree_on_device(dev, same, np.ones((20000, 3), np.float32),
                                             np.tile(np.float32([0, 0, 1]), (20000, 1)))
    assert len(tree) == 2 * 20000 - 1 and tree.cone_angle.max() == 0
    assert times.rounds <= max_rounds(20000)


@pytest.mark.parametrize("kind", ["cornell", "two-sided slab", "coincident_vpls", "coplanar_vpls",
                                  "colinear_vpls", "extreme_intensities", "lamp_city"])
def test_device_lit_tree_invariants(dev, kind):
    _, _, vpls = vpl_set(dev, kind)
    tree, _ = build_lit_tree_on_device(dev, vpls.position, vpls.intensity, vpls.normal, seed=1)
    pos, nrm, inten = arrays64(vpls)
    check_lit_tree(pos, nrm, inten, tree, rtol=1e-4)


def test_device_lit_tree_of_one_vpl_and_representative_odds(dev):
    one = np.float32([[0, 0, 0]])
    tree, _ = build_lit_tree_on_device(dev, one, np.ones((1, 3), np.float32),
                                       np.float32([[0, 1, 0]]))
    assert len(tree) == 1 and tree.exact[0] and list(tree.top) == [0]
    # two VPLs of luminance 1 and 3: the brighter represents the root 3 / 4 of the time
    pos, nrm = np.float32([[0, 0, 0], [1, 0, 0]]), np.float32([[0, 1, 0], [0, 1, 0]])
    inten = np.float32([[1, 1, 1], [3, 3, 3]])
    picks = [build_lit_tree_on_device(dev, pos, inten, nrm, seed=s)[0] for s in range(400)]
    bright = np.mean([t.vpl_order[t.rep[0]] == 1 for t in picks])
    assert abs(bright - 0.75) <= 3 * np.sqrt(0.75 * 0.25 / 400)


def test_the_same_seed_builds_the_same_tree(dev):
    pos, inten, nrm = vpl_arrays("random", 3000, 5)
    a, _ = build_lit_tree_on_device(dev, pos, inten, nrm, seed=7)
    b, _ = build_lit_tree_on_device(dev, pos, inten, nrm, seed=7)
    c, _ = build_lit_tree_on_device(dev, pos, inten, nrm, seed=8)
    for key in ("vpl_order", "start", "skip", "rep", "lo", "cone_angle", "top"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    assert (a.rep != c.rep).any() and np.array_equal(a.start, c.start)   # only the draws differ


def test_every_device_builds_one_tree():
    """On every test device (conftest: one PoCL, every other usable runtime), and twice on the
    first (so that something is compared where only one device is usable): the same nodes,
    order and representatives (the draws are keyed by node id), boxes equal, cones equal up to
    float rounding."""
    devices = [Device.open(d) for d in devices_under_test()]
    _, _, vpls = vpl_set(devices[0], "cornell")
    trees = [build_lit_tree_on_device(d, vpls.position, vpls.intensity, vpls.normal)[0]
             for d in devices + [Device.open(devices_under_test()[0])]]
    assert len(trees) >= 2
    for t in trees[1:]:
        for key in ("vpl_order", "start", "end", "skip", "rep", "exact", "bucket", "lo", "hi"):
            np.testing.assert_array_equal(getattr(t, key), getattr(trees[0], key))
        np.testing.assert_allclose(t.cone_angle, trees[0].cone_angle, atol=1e-4)


def test_a_build_that_does_not_fit_is_refused_before_allocating(dev, monkeypatch):
    """The device-memory check (the same one-line error as every other) comes before any array
    of the build is made."""
    made = []

    def refuse(nbytes, largest, what):
        raise UserError(f"{what} needs {nbytes} bytes")
    monkeypatch.setattr(dev, "check_fits", refuse)
    for name in ("array", "upload"):
        monkeypatch.setattr(dev, name, lambda *a, **k: made.append(a))
    pos, inten, nrm = vpl_arrays("random", 1000, 1)
    with pytest.raises(UserError, match=f"the light tree of 1000 VPLs needs {DEVICE_BYTES_PER_VPL * 1000} bytes"):
        build_lit_tree_on_device(dev, pos, inten, nrm)
    assert not made
