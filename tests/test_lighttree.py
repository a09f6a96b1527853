"""Light tree invariants: leaves, aggregates, boxes, normal cones, representatives."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from test_octree import KINDS, point_set
from wspd_cl.structures.lightcuts_tree import build_light_tree, build_light_tree_greedy, merge_cones


def random_normals(n, rng):
    v = rng.normal(size=(n, 3)) + [0, 0, 1.5]
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def angles(a, b):
    """Angles (radians) between the rows of a and b, normalised; accurate near 0 (arccos of a
    float32 axis' dot product is not)."""
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return 2 * np.arcsin(np.clip(np.linalg.norm(a - b, axis=-1) / 2, 0, 1))


def check_tree(pos, inten, nrm, tree, rtol=1e-12, angle_tol=1e-6):
    """Every invariant of a LightTree over the given VPLs; rtol, angle_tol: the sums' relative
    and the cones' angular tolerance (float32 builds: see test_device_lighttree.py)."""
    n = len(pos)
    m = len(tree)
    assert m == 2 * n - 1 and tree.start[tree.root] == 0 and tree.end[tree.root] == n
    leaf = tree.left < 0
    assert leaf.sum() == n and (leaf[:n]).all()
    # every VPL in exactly one leaf
    assert sorted(tree.leaf_order.tolist()) == list(range(n))
    assert (tree.end[:n] - tree.start[:n] == 1).all()
    assert (tree.leaf_order[tree.start[:n]] == np.arange(n)).all()
    inner = np.flatnonzero(~leaf)
    l, r = tree.left[inner], tree.right[inner]
    # children before parents, each node the child of one parent
    assert (l < inner).all() and (r < inner).all()
    assert sorted(np.r_[l, r].tolist()) == list(range(m - 1))
    # aggregates and ranges
    np.testing.assert_allclose(tree.intensity[inner], tree.intensity[l] + tree.intensity[r], rtol=rtol)
    np.testing.assert_allclose(tree.intensity[tree.root], inten.sum(axis=0), rtol=max(rtol, 1e-9))
    assert (tree.start[l] == tree.start[inner]).all() and (tree.end[r] == tree.end[inner]).all()
    assert (tree.end[l] == tree.start[r]).all()
    for c in (l, r):
        assert (tree.lo[c] >= tree.lo[inner]).all() and (tree.hi[c] <= tree.hi[inner]).all()
        # child cones inside the parent's cone
        ang = angles(tree.cone_axis[c], tree.cone_axis[inner])
        full = tree.cone_angle[inner] >= np.pi          # any direction
        assert (full | (ang + tree.cone_angle[c] <= tree.cone_angle[inner] + angle_tol)).all()
    # the cones hold their VPLs' normals
    for x in inner[tree.cone_angle[inner] < np.pi]:
        members = tree.leaf_order[tree.start[x]:tree.end[x]]
        assert (angles(nrm[members], tree.cone_axis[x][None]) <= tree.cone_angle[x] + angle_tol).all()
    # the representative is a VPL of the node, one of its children's
    members = [set(tree.leaf_order[s:e].tolist()) for s, e in zip(tree.start, tree.end)]
    assert all(tree.rep[x] in members[x] for x in range(m))
    assert ((tree.rep[inner] == tree.rep[l]) | (tree.rep[inner] == tree.rep[r])).all()
    # leaves hold their VPL's box and normal
    np.testing.assert_array_equal(tree.lo[:n], pos)
    np.testing.assert_allclose(tree.cone_axis[:n], nrm, atol=max(rtol, 1e-12))


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n", [1, 2, 3, 1000])
def test_light_tree_invariants(kind, n):
    rng = np.random.default_rng(n)
    pos = point_set(kind, n, rng)
    inten, nrm = rng.random((n, 3)), random_normals(n, rng)
    check_tree(pos, inten, nrm, build_light_tree(pos, inten, nrm, seed=2))


@pytest.mark.parametrize("kind", ["random", "duplicates", "coplanar"])
@pytest.mark.parametrize("n", [1, 2, 300])
def test_greedy_light_tree_invariants_and_cost(kind, n):
    rng = np.random.default_rng(n + 7)
    pos = point_set(kind, n, rng)
    inten, nrm = rng.random((n, 3)), random_normals(n, rng)
    greedy = build_light_tree_greedy(pos, inten, nrm)
    check_tree(pos, inten, nrm, greedy)
    if n > 2 and kind == "random":    # the greedy tree is no worse in total merge cost
        def total(tree):
            inner = tree.left >= 0
            d2 = ((tree.hi[inner] - tree.lo[inner]) ** 2).sum(1)
            c2 = ((pos.max(0) - pos.min(0)) ** 2).sum()
            return (tree.luminance[inner] * (d2 + c2 * (1 - np.cos(tree.cone_angle[inner])) ** 2)).sum()
        assert total(greedy) <= total(build_light_tree(pos, inten, nrm)) * 1.05


def test_chains_of_nearest_neighbours_do_not_stall():
    """VPLs on a line with an intensity ramp: every cluster prefers the same side."""
    n = 6000
    pos = np.c_[np.linspace(0, 1, n), np.zeros(n), np.zeros(n)]
    inten = np.linspace(1, 100, n)[:, None] * np.ones(3)
    nrm = np.tile([[0, 1.0, 0]], (n, 1))
    check_tree(pos, inten, nrm, build_light_tree(pos, inten, nrm))


def test_duplicates_build_quickly():
    n = 20000
    pos = np.tile([[1.0, 2.0, 3.0]], (n, 1))
    tree = build_light_tree(pos, np.ones((n, 3)), np.tile([[0, 0, 1.0]], (n, 1)))
    assert len(tree) == 2 * n - 1 and tree.cone_angle.max() == 0


def test_merged_cone_holds_both():
    rng = np.random.default_rng(0)
    a1, a2 = random_normals(1000, rng), random_normals(1000, rng)
    a2[:100] = -a1[:100]                           # exactly opposite axes
    a2[100:200] = a1[100:200]                      # exactly parallel axes
    t1, t2 = rng.random(1000) * 1.5, rng.random(1000) * 1.5
    t1[:50] = t2[:50] = 0.0
    axis, theta = merge_cones(a1, t1, a2, t2)
    for a, t in ((a1, t1), (a2, t2)):
        ang = np.arccos(np.clip((a * axis).sum(1), -1, 1))
        assert ((theta >= np.pi) | (ang + t <= theta + 1e-7)).all()   # arccos rounding
    assert (theta <= np.pi).all()


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 150), st.integers(0, 2**31 - 1), st.sampled_from(KINDS))
def test_light_tree_property(n, seed, kind):
    rng = np.random.default_rng(seed)
    pos = point_set(kind, n, rng)
    inten, nrm = rng.random((n, 3)), random_normals(n, rng)
    check_tree(pos, inten, nrm, build_light_tree(pos, inten, nrm, seed=seed))
