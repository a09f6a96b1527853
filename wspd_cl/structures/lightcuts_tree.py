"""Binary light tree for Lightcuts, built agglomeratively with numpy.

Clusters are merged bottom-up with the Lightcuts metric
    I_C (alpha_C^2 + c^2 (1 - cos beta_C)^2)
(I_C: luminance of the merged cluster, alpha_C: diagonal of the merged box, beta_C: half-angle
of the merged normal cone, c: the diagonal of the VPLs' bounding box), by parallel locally-ordered
clustering (Walter et al. 2008; Meister and Bittner 2018): the clusters are kept in Morton order,
each finds its cheapest partner among its `window` neighbours on either side, and every pair of
mutual nearest neighbours is merged at once. This is the vectorised heuristic in place of an exact
greedy agglomeration; the window trades build time for tree quality.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.arrays import LUMINANCE, cone_cosines, float4, int_bits
from .morton import morton_codes



@dataclass
class LightTree:
    """m = 2n - 1 nodes: 0 .. n-1 are the leaves (leaf i holds VPL i), then the inner nodes in
    merge order; the root is m - 1.

    left, right: (m,) int64 children (-1 for leaves)
    lo, hi: (m, 3) float64 box; cone_axis: (m, 3) unit; cone_angle: (m,) half-angle in radians
    (pi: any direction); intensity: (m, 3) RGB sum; luminance: (m,); rep: (m,) representative VPL,
    drawn among the children's representatives in proportion to luminance (seeded)
    start, end: (m,) the node's leaves are leaf_order[start:end]; leaf_order: (n,) VPL indices
    """
    left: np.ndarray
    right: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    cone_axis: np.ndarray
    cone_angle: np.ndarray
    intensity: np.ndarray
    luminance: np.ndarray
    rep: np.ndarray
    start: np.ndarray
    end: np.ndarray
    leaf_order: np.ndarray

    def __len__(self) -> int:
        return len(self.left)

    @property
    def root(self) -> int:
        return len(self.left) - 1

    @property
    def nbytes(self) -> int:
        return sum(v.nbytes for v in vars(self).values() if isinstance(v, np.ndarray))


def merge_cones(a1, t1, a2, t2):
    """Smallest cone (axis, half-angle) holding the cones (a1, t1) and (a2, t2), vectorised."""
    cos_phi = np.clip((a1 * a2).sum(axis=-1), -1.0, 1.0)
    phi = np.arccos(cos_phi)
    theta = np.minimum((phi + t1 + t2) / 2, np.pi)
    inside2 = phi + t2 <= t1          # cone 2 inside cone 1
    inside1 = phi + t1 <= t2
    # rotate a1 towards a2 by theta - t1 (slerp), where the axes are far from (anti)parallel
    s = np.sin(phi)
    ok = s > 1e-6
    w = np.where(ok, theta - t1, 0.0)
    k1 = np.where(ok, np.sin(phi - w) / np.where(ok, s, 1.0), 1.0)
    k2 = np.where(ok, np.sin(w) / np.where(ok, s, 1.0), 0.0)
    axis = k1[..., None] * a1 + k2[..., None] * a2
    axis /= np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-300)
    # nearly parallel axes: keep a1 and widen conservatively; nearly opposite: the whole sphere
    theta = np.where(~ok & (cos_phi > 0), np.maximum(t1, t2 + phi), theta)
    theta = np.where(~ok & (cos_phi <= 0), np.pi, theta)
    axis = np.where(inside2[..., None], a1, np.where(inside1[..., None], a2, axis))
    theta = np.where(inside2, t1, np.where(inside1, t2, theta))
    return axis, theta


def merge_cost(lo1, hi1, a1, t1, l1, lo2, hi2, a2, t2, l2, c2):
    """The Lightcuts metric of merging two clusters, vectorised."""
    diag2 = ((np.maximum(hi1, hi2) - np.minimum(lo1, lo2)) ** 2).sum(axis=-1)
    _, theta = merge_cones(a1, t1, a2, t2)
    return (l1 + l2) * (diag2 + c2 * (1.0 - np.cos(theta)) ** 2)


class _Agglomeration:
    """Node arrays of a light tree under construction: leaves first, inner nodes as merged."""

    def __init__(self, positions, intensity, normals, seed):
        pos = np.asarray(positions, np.float64)
        n = self.n = len(pos)
        if n == 0:
            raise ValueError("a light tree needs at least one VPL")
        m = 2 * n - 1
        self.lo = np.zeros((m, 3)); self.hi = np.zeros((m, 3))
        self.axis = np.zeros((m, 3)); self.angle = np.zeros(m)
        self.inten = np.zeros((m, 3)); self.lum = np.zeros(m)
        self.left = np.full(m, -1, np.int64); self.right = np.full(m, -1, np.int64)
        self.rep = np.zeros(m, np.int64)
        self.lo[:n] = self.hi[:n] = pos
        nrm = np.asarray(normals, np.float64)
        self.axis[:n] = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
        self.inten[:n] = intensity
        self.lum[:n] = np.maximum(self.inten[:n] @ LUMINANCE, 0.0)
        self.rep[:n] = np.arange(n)
        self.c2 = float(((pos.max(axis=0) - pos.min(axis=0)) ** 2).sum())
        self.rng = np.random.default_rng(seed)
        self.next_id = n
        self.batches = []

    def cost(self, i, j):
        """The merge metric of the cluster pairs (i, j) (arrays of node ids)."""
        return merge_cost(self.lo[i], self.hi[i], self.axis[i], self.angle[i], self.lum[i],
                          self.lo[j], self.hi[j], self.axis[j], self.angle[j], self.lum[j], self.c2)

    def merge(self, ca, cb) -> np.ndarray:
        """Merge the clusters ca[k] and cb[k] into new nodes; returns their ids."""
        new = np.arange(self.next_id, self.next_id + len(ca))
        self.next_id += len(ca)
        self.lo[new] = np.minimum(self.lo[ca], self.lo[cb])
        self.hi[new] = np.maximum(self.hi[ca], self.hi[cb])
        self.axis[new], self.angle[new] = merge_cones(self.axis[ca], self.angle[ca],
                                                      self.axis[cb], self.angle[cb])
        self.inten[new] = self.inten[ca] + self.inten[cb]
        lum = self.lum[new] = self.lum[ca] + self.lum[cb]
        self.left[new], self.right[new] = ca, cb
        pick_b = self.rng.random(len(ca)) * np.where(lum > 0, lum, 1.0) < \
            np.where(lum > 0, self.lum[cb], 0.5)
        self.rep[new] = np.where(pick_b, self.rep[cb], self.rep[ca])
        self.batches.append(new)
        return new

    def finish(self) -> LightTree:
        """Leaf ranges (sizes bottom-up, starts top-down, one step per merge batch)."""
        m, left, right = len(self.left), self.left, self.right
        size = np.ones(m, np.int64)
        for new in self.batches:
            size[new] = size[left[new]] + size[right[new]]
        start = np.zeros(m, np.int64)
        for new in reversed(self.batches):
            start[left[new]] = start[new]
            start[right[new]] = start[new] + size[left[new]]
        leaf_order = np.empty(self.n, np.int64)
        leaf_order[start[:self.n]] = np.arange(self.n)
        return LightTree(left=left, right=right, lo=self.lo, hi=self.hi, cone_axis=self.axis,
                         cone_angle=self.angle, intensity=self.inten, luminance=self.lum,
                         rep=self.rep, start=start, end=start + size, leaf_order=leaf_order)


def build_light_tree(positions, intensity, normals, seed: int = 0, window: int = 8,
                     groups: np.ndarray | None = None) -> LightTree:
    """Light tree over (n, 3) VPL positions, RGB intensities and unit normals, by parallel
    locally-ordered clustering with `window` neighbours on each side in Morton order. groups:
    optional (n,) integers; VPLs of different groups are merged only once each group is one
    cluster (then the groups' trees are joined pairwise)."""
    g = _Agglomeration(positions, intensity, normals, seed)
    codes = morton_codes(g.lo[:g.n])
    group = np.zeros(g.n, np.int64) if groups is None else np.asarray(groups, np.int64)
    active = np.lexsort((codes, group))             # cluster ids by group, then Morton order
    group_of = np.zeros(2 * g.n - 1, np.int64)
    group_of[:g.n] = group
    while len(active) > 1:
        k = len(active)
        # cost to the neighbours at offsets 1 .. window ahead (and, by symmetry, behind);
        # equal costs prefer the pair whose lower position is even, so that runs of equal
        # clusters (duplicate VPLs) pair up (2q, 2q + 1) instead of one pair per round
        best_cost = np.full(k, np.inf)
        best_odd = np.ones(k, bool)
        best = np.full(k, -1, np.int64)
        pos_i = np.arange(k)
        for off in range(1, min(window, k - 1) + 1):
            cost = g.cost(active[:-off], active[off:])
            cost[group_of[active[:-off]] != group_of[active[off:]]] = np.inf
            odd = (pos_i[:-off] % 2).astype(bool)
            for mine, other in ((slice(None, -off), pos_i[off:]), (slice(off, None), pos_i[:-off])):
                better = (cost < best_cost[mine]) | ((cost == best_cost[mine]) & ~odd & best_odd[mine])
                best_cost[mine] = np.where(better, cost, best_cost[mine])
                best_odd[mine] = np.where(better, odd, best_odd[mine])
                best[mine] = np.where(better, other, best[mine])
        mutual = (best >= 0) & (best[best] == pos_i) & (pos_i < best) & np.isfinite(best_cost)
        a, b = pos_i[mutual], best[mutual]
        if len(a) < max(1, k // 64):
            # nearest neighbours that form chains (e.g. an intensity ramp along a line) leave
            # few mutual pairs: merge Morton neighbours pairwise instead, so rounds stay O(log n)
            # (within a group; across groups only once every group is one cluster)
            g_act = group_of[active]
            run_start = np.flatnonzero(np.r_[True, g_act[1:] != g_act[:-1]])
            in_run = pos_i - np.repeat(run_start, np.diff(np.r_[run_start, k]))
            pair = (in_run[:-1] % 2 == 0) & (g_act[:-1] == g_act[1:])
            if pair.any():
                a = pos_i[:-1][pair]
                b = a + 1
            else:
                a, b = pos_i[0:k - 1:2], pos_i[1:k:2]
        new = g.merge(active[a], active[b])
        group_of[new] = np.where(group_of[active[a]] == group_of[active[b]], group_of[active[a]],
                                 -1)
        keep = np.ones(k, bool)
        keep[b] = False
        active = active.copy()
        active[a] = new
        active = active[keep]
    return g.finish()


def build_light_tree_greedy(positions, intensity, normals, seed: int = 0) -> LightTree:
    """The exact greedy agglomeration: always merge the globally cheapest pair. O(n^2) time:
    a reference for build_light_tree's heuristic, for a few thousand VPLs."""
    g = _Agglomeration(positions, intensity, normals, seed)
    m = 2 * g.n - 1
    alive = np.zeros(m, bool)
    alive[:g.n] = True
    best = np.full(m, -1, np.int64)
    best_cost = np.full(m, np.inf)

    def refresh(x):
        others = np.flatnonzero(alive)
        others = others[others != x]
        if len(others):
            cost = g.cost(np.full(len(others), x), others)
            k = int(np.argmin(cost))
            best[x], best_cost[x] = others[k], cost[k]
        else:
            best[x], best_cost[x] = -1, np.inf

    for x in range(g.n):
        refresh(x)
    for _ in range(g.n - 1):
        i = int(np.argmin(np.where(alive, best_cost, np.inf)))
        j = int(best[i])
        new = int(g.merge(np.array([i]), np.array([j]))[0])
        alive[[i, j]] = False
        alive[new] = True
        refresh(new)
        others = np.flatnonzero(alive)
        others = others[others != new]
        if len(others):
            cost = g.cost(others, np.full(len(others), new))
            closer = cost < best_cost[others]
            best[others[closer]], best_cost[others[closer]] = new, cost[closer]
        for x in np.flatnonzero(alive & ((best == i) | (best == j))):
            refresh(x)
    return g.finish()


def light_tree_arrays(tree: LightTree) -> dict[str, np.ndarray]:
    """The kernels' float4 node arrays (kernels/lightcuts.cl): lt_lo (lo, left bits), lt_hi (hi,
    right bits), lt_cone (axis, arrays.cone_cosines of the half-angle: 1 for a node of one point
    and one normal), lt_power (RGB intensity, representative VPL bits)."""
    point_like = (tree.lo == tree.hi).all(axis=1) & (tree.cone_angle == 0)
    return {"lt_lo": float4(tree.lo, int_bits(tree.left)),
            "lt_hi": float4(tree.hi, int_bits(tree.right)),
            "lt_cone": float4(tree.cone_axis, cone_cosines(tree.cone_angle, point_like)),
            "lt_power": float4(tree.intensity, int_bits(tree.rep))}
