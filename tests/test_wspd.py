"""WSPD validity: every pair of distinct positions in exactly one pair, every pair well separated."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from test_octree import KINDS, point_set
from wspd_cl.structures.octree import build_octree
from wspd_cl.structures.wspd_pairs import well_separated, wspd_pairs


def leaf_ranges(tree):
    """Per node, its leaves as a range [first, end) of leaf ranks (leaves of a subtree are
    consecutive in preorder)."""
    rank = np.r_[0, np.cumsum(tree.is_leaf)]
    return rank[np.arange(len(tree))], rank[tree.skip]


def diameter(points):
    return np.linalg.norm(points[:, None] - points[None], axis=2).max()


def check_wspd(pos, eps, exhaustive_sets=True):
    tree = build_octree(pos, np.ones((len(pos), 3)))
    w = wspd_pairs(tree, eps)
    u = int(tree.is_leaf.sum())
    a, b = w.pairs[:, 0], w.pairs[:, 1]
    # well separated by the ball test, and the balls hold their points
    # (two single positions are separated for any eps > 0, even where eps * d underflows)
    points = (tree.radius[a] == 0) & (tree.radius[b] == 0)
    assert (well_separated(tree.center[a], tree.radius[a], tree.center[b], tree.radius[b], eps)
            | points).all()
    first, end = leaf_ranges(tree)
    # coverage: +1 on the rectangle of leaf pairs of each WSPD pair (both orders), 2-d prefix sums
    cover = np.zeros((u + 1, u + 1), np.int64)
    for x, y in ((a, b), (b, a)):
        np.add.at(cover, (first[x], first[y]), 1)
        np.add.at(cover, (first[x], end[y]), -1)
        np.add.at(cover, (end[x], first[y]), -1)
        np.add.at(cover, (end[x], end[y]), 1)
    cover = cover.cumsum(0).cumsum(1)[:u, :u]
    np.fill_diagonal(cover, 1)
    assert (cover == 1).all(), f"{(cover != 1).sum()} pairs of positions covered != once"
    # the partner lists hold each pair in both directions
    assert len(w.partners) == 2 * len(w.pairs)
    if exhaustive_sets:     # the point-set definition: max(diam A, diam B) < eps dist(A, B)
        leaf_pos = tree.center[tree.is_leaf]
        for x, y in w.pairs:
            pa, pb = leaf_pos[first[x]:end[x]], leaf_pos[first[y]:end[y]]
            assert max(diameter(pa), diameter(pb)) < eps * np.linalg.norm(pa[:, None] - pb[None], axis=2).min()
    return tree, w


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("eps", [0.25, 1.0])
def test_wspd_valid_exhaustively(kind, eps):
    pos = point_set(kind, 2000, np.random.default_rng(2))
    check_wspd(pos, eps, exhaustive_sets=False)
    check_wspd(pos[:300], eps, exhaustive_sets=True)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_wspd_tiny(n):
    pos = np.random.default_rng(n).random((n, 3))
    tree, w = check_wspd(pos, 0.5)
    assert len(w.pairs) == {1: 0, 2: 1, 3: 2}[n] or (n == 3 and len(w.pairs) == 3)


def test_pairs_shrink_with_eps():
    pos = point_set("coplanar", 2000, np.random.default_rng(3))
    tree = build_octree(pos, np.ones((2000, 3)))
    counts = [len(wspd_pairs(tree, e).pairs) for e in (0.25, 0.5, 1.0, 2.0)]
    assert counts == sorted(counts, reverse=True) and counts[0] > counts[-1]


def test_underflowing_eps_still_covers_every_pair():
    check_wspd(np.random.default_rng(4).random((200, 3)), 5e-324, exhaustive_sets=False)


def test_bad_eps():
    tree = build_octree(np.random.default_rng(0).random((10, 3)), np.ones((10, 3)))
    for eps in (0.0, -1.0, np.nan, np.inf):
        with pytest.raises(ValueError):
            wspd_pairs(tree, eps)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 120), st.integers(0, 2**31 - 1), st.sampled_from(KINDS),
       st.sampled_from([0.1, 0.5, 1.0, 3.0]))
def test_wspd_valid_property(n, seed, kind, eps):
    check_wspd(point_set(kind, n, np.random.default_rng(seed)), eps)
