"""Compressed octree invariants over random and degenerate VPL sets."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from wspd_cl.structures.octree import build_octree


def point_set(kind, n, rng):
    if kind == "random":
        return rng.random((n, 3))
    if kind == "clustered":
        centres = rng.random((5, 3)) * 10
        return centres[rng.integers(0, 5, n)] + rng.normal(size=(n, 3)) * 0.01
    if kind == "coplanar":
        p = rng.random((n, 3)); p[:, 2] = 0.25
        return p
    if kind == "colinear":
        t = rng.random(n)
        return np.stack([t, 2 * t, -t], axis=1)
    if kind == "duplicates":
        return rng.random((max(1, n // 10), 3))[rng.integers(0, max(1, n // 10), n)]
    if kind == "near-duplicates":   # distinct positions closer than the finest Morton cell
        return np.r_[rng.random((n // 2, 3)), 0.5 + rng.random((n - n // 2, 3)) * 1e-9]
    raise ValueError(kind)


KINDS = ["random", "clustered", "coplanar", "colinear", "duplicates", "near-duplicates"]


def check_octree(pos, inten, tree):
    n, m = len(pos), len(tree)
    leaf = tree.is_leaf
    # every VPL in exactly one leaf; a leaf is one distinct position
    covered = np.zeros(n, int)
    for s, e in zip(tree.start[leaf], tree.end[leaf]):
        covered[tree.vpl_order[s:e]] += 1
        assert len(np.unique(pos[tree.vpl_order[s:e]], axis=0)) == 1
    assert (covered == 1).all()
    assert leaf.sum() == len(np.unique(pos, axis=0))
    assert tree.parent[0] == -1 and tree.skip[0] == m and (tree.parent[1:] >= 0).all()
    # compressed: every inner node has >= 2 children; children partition their parent
    offsets, kids = tree.children()
    nk = np.diff(offsets)
    assert (nk[~leaf] >= 2).all() and (nk[leaf] == 0).all()
    ch = np.flatnonzero(tree.parent >= 0)
    p = tree.parent[ch]
    assert (tree.start[p] <= tree.start[ch]).all() and (tree.end[ch] <= tree.end[p]).all()
    counts = np.bincount(p, weights=tree.count[ch], minlength=m)
    assert (counts[~leaf] == tree.count[~leaf]).all()
    # aggregates equal sums over the leaves
    for x in range(0, m, max(1, m // 200)):
        members = tree.vpl_order[tree.start[x]:tree.end[x]]
        np.testing.assert_allclose(tree.intensity[x], inten[members].sum(axis=0), rtol=1e-9)
        assert tree.count[x] == len(members)
        pts = pos[members]
        np.testing.assert_array_equal(tree.lo[x], pts.min(axis=0))
        np.testing.assert_array_equal(tree.hi[x], pts.max(axis=0))
        slack = 1e-9 * tree.radius[x] + 1e-15 * np.abs(pts).max()     # float64 rounding
        assert (np.linalg.norm(pts - tree.center[x], axis=1) <= tree.radius[x] + slack).all()
        # the representative lies in its node
        assert tree.rep[x] in set(members.tolist())
    assert (tree.radius[leaf] == 0).all() and (tree.radius[~leaf] > 0).all()


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n", [1, 2, 3, 1500])
def test_octree_invariants(kind, n):
    rng = np.random.default_rng(n)
    pos = point_set(kind, n, rng)
    inten = rng.random((n, 3))
    check_octree(pos, inten, build_octree(pos, inten, seed=1))


def test_all_vpls_at_one_point():
    pos = np.tile([[1.0, 2.0, 3.0]], (100, 1))
    tree = build_octree(pos, np.ones((100, 3)))
    assert len(tree) == 1 and tree.is_leaf[0] and tree.count[0] == 100


def test_representatives_follow_luminance():
    """Representatives of the root over many seeds are drawn in proportion to luminance."""
    pos = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    inten = np.array([[1.0, 1, 1], [3.0, 3, 3]])
    picks = [build_octree(pos, inten, seed=s).rep[0] for s in range(400)]
    assert 0.65 < np.mean(picks) < 0.85          # P(VPL 1) = 0.75


def test_normal_cones_bound_the_normals():
    rng = np.random.default_rng(4)
    pos = rng.random((500, 3))
    nrm = rng.normal(size=(500, 3)) * [0.2, 0.2, 1] + [0, 0, 1]
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    tree = build_octree(pos, np.ones((500, 3)), nrm)
    for x in range(len(tree)):
        members = tree.vpl_order[tree.start[x]:tree.end[x]]
        assert (nrm[members] @ tree.cone_axis[x] >= tree.cone_cos[x] - 1e-9).all()


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 200), st.integers(0, 2**31 - 1), st.sampled_from(KINDS))
def test_octree_invariants_property(n, seed, kind):
    rng = np.random.default_rng(seed)
    pos = point_set(kind, n, rng)
    inten = rng.random((n, 3))
    check_octree(pos, inten, build_octree(pos, inten, seed=seed))
