"""The light tree of wspd-lit: a binary tree over the VPLs that separates their normals first.

Every VPL falls into one of six normal buckets by the dominant axis of its normal (+x, -x, +y,
-y, +z, -z; a bucket's normals lie within arccos(1/sqrt 3) = 54.7 degrees of its axis). Each
bucket gets its own agglomerative tree (lightcuts_tree.build_light_tree with groups: the Lightcuts
metric, merging nothing across buckets), and the bucket roots are joined pairwise at the top.
So no node below those few top nodes holds VPLs of two buckets: a down-facing lamp VPL and an
up-facing bounce VPL never share a cluster a pixel could accept with a normal bound. Measured
against a binary radix tree over (bucket, Morton code) on the Cornell box and lamp_city (100k
VPLs, 128x128): 4-10 % fewer clusters at the same error threshold, p99 0.026 against 0.035 on
the Cornell box at error 0.02, and slightly faster renders.

The nodes are stored in depth-first preorder: the subtree of node x is [x, skip[x]), its left
child is x + 1 and its right child skip[x + 1], so kernels walk it without a stack; every leaf
is one VPL. A node's representative is one of its children's (drawn in proportion to their
luminance), so a VPL represents a node with probability its share of the node's luminance and
every node on the path from a node down to its representative's leaf has that representative.
"""
from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

from ..base.arrays import cone_cosines, float4, int_bits
from .lightcuts_tree import LightTree, build_light_tree
from .node_ranges import depths_from_parents, normal_cones, reduce_ranges

TOP_CUT = 32                    # nodes of the fixed coarse cut the pixel estimate starts from


@dataclass
class LitTree:
    """m = 2n - 1 nodes in depth-first preorder (node 0 is the root); n VPLs.

    vpl_order: (n,) int64, the VPL (input index) of each slot; node x covers slots
               [start[x], end[x]); skip: (m,) int64, the node after x's subtree
    depth: (m,) int64; lo, hi: (m, 3) float64 tight box of the positions
    intensity: (m, 3) float64 summed RGB intensity; luminance: (m,)
    rep: (m,) int64 representative slot, drawn between the two children's representatives in
         proportion to their luminance (so a VPL represents the node with probability its
         share of the luminance, and a node's representative is that of a child)
    cone_axis: (m, 3) unit mean normal; cone_angle: (m,) half-angle in radians about it (pi:
         no bound)
    exact: (m,) bool, every VPL of the node at one position with one normal (a leaf, or
         coincident VPLs): its representative carrying its intensity is its exact contribution
    bucket: (m,) int64 the normal bucket of the node's VPLs (-1: several)
    top: (k,) int64 a fixed coarse cut (preorder), refined from the root by the largest
         luminance x (box diagonal + scene diagonal x (1 - cos cone)), k <= TOP_CUT
    """
    vpl_order: np.ndarray
    start: np.ndarray
    end: np.ndarray
    skip: np.ndarray
    depth: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    intensity: np.ndarray
    luminance: np.ndarray
    rep: np.ndarray
    cone_axis: np.ndarray
    cone_angle: np.ndarray
    exact: np.ndarray
    bucket: np.ndarray
    top: np.ndarray

    def __len__(self) -> int:
        return len(self.start)

    @property
    def is_leaf(self) -> np.ndarray:
        return self.end - self.start == 1

    @property
    def nbytes(self) -> int:
        return sum(v.nbytes for v in vars(self).values() if isinstance(v, np.ndarray))


def normal_buckets(normals: np.ndarray) -> np.ndarray:
    """(n,) int64 in 0..5: 2 x (dominant axis of the normal) + (1 where it is negative)."""
    nrm = np.asarray(normals, dtype=np.float64)
    axis = np.argmax(np.abs(nrm), axis=1)
    negative = nrm[np.arange(len(nrm)), axis] < 0
    return 2 * axis + negative


def build_lit_tree(positions: np.ndarray, intensity: np.ndarray, normals: np.ndarray,
                   seed: int = 0, top_cut: int = TOP_CUT) -> LitTree:
    """LitTree over (n, 3) positions, (n, 3) RGB intensities and (n, 3) unit normals, its
    agglomeration built by numpy (lightcuts_tree.build_light_tree)."""
    nrm = np.asarray(normals, dtype=np.float64)
    if len(nrm) == 0:
        raise ValueError("build_lit_tree needs at least one VPL")
    lt = build_light_tree(positions, intensity, nrm, seed=seed, groups=normal_buckets(nrm))
    return lit_tree_from_light_tree(lt, normals, seed, top_cut)


def lit_tree_from_light_tree(lt: LightTree, normals: np.ndarray, seed: int = 0,
                             top_cut: int = TOP_CUT) -> LitTree:
    """The LitTree of an agglomeration grouped by normal_buckets (a LightTree over the VPLs of
    the (n, 3) unit normals, from build_light_tree or light_trees_on_device): its nodes in preorder,
    their boxes and sums as the agglomeration made them, the normals' cones, buckets and the
    representatives (drawn in preorder from the seed) from the VPLs, and the coarse cut."""
    nrm = np.asarray(normals, dtype=np.float64)
    vpl_order, start, end = lt.leaf_order, lt.start, lt.end
    order = np.lexsort((-(end - start), start))             # preorder: by start, larger first
    start, end = start[order], end[order]
    m = len(start)
    skip = np.arange(m) + 2 * (end - start) - 1               # a full binary tree's subtree size
    parent = np.full(m, -1, np.int64)
    inner = np.flatnonzero(end - start >= 2)
    parent[inner + 1] = inner
    parent[skip[inner + 1]] = inner
    depth = depths_from_parents(parent)

    # boxes and sums as the agglomeration made them; the normals' bounds from the VPLs
    lo, hi, node_int, node_lum = lt.lo[order], lt.hi[order], lt.intensity[order], lt.luminance[order]
    sn = nrm[vpl_order]
    nlo = reduce_ranges(np.minimum, sn, start, end, depth)
    nhi = reduce_ranges(np.maximum, sn, start, end, depth)
    exact = (lo == hi).all(axis=1) & (nlo == nhi).all(axis=1)
    bucket_slot = normal_buckets(sn)
    bmin = reduce_ranges(np.minimum, bucket_slot, start, end, depth)
    bmax = reduce_ranges(np.maximum, bucket_slot, start, end, depth)
    bucket = np.where(bmin == bmax, bmin, -1)

    # representatives bottom-up: the left child's with probability lum(left) / lum(node)
    rng = np.random.default_rng(seed)
    u = rng.random(m)
    rep = start.copy()                                      # leaves: their own slot
    for d in np.unique(depth[inner])[::-1]:
        x = inner[depth[inner] == d]
        left, right = x + 1, skip[x + 1]
        take_left = u[x] * node_lum[x] < node_lum[left]
        take_left |= node_lum[x] <= 0
        rep[x] = np.where(take_left, rep[left], rep[right])

    axis, angle = normal_cones(sn, start, end, depth)
    angle[exact] = np.where(np.linalg.norm(axis[exact], axis=1) > 0, 0.0, np.pi)
    axis[exact] = np.where(np.linalg.norm(axis[exact], axis=1, keepdims=True) > 0,
                           sn[start[exact]], 0.0)
    tree = LitTree(vpl_order=vpl_order, start=start, end=end, skip=skip, depth=depth, lo=lo,
                   hi=hi, intensity=node_int, luminance=node_lum, rep=rep, cone_axis=axis,
                   cone_angle=angle, exact=exact, bucket=bucket, top=np.zeros(0, np.int64))
    tree.top = coarse_cut(tree, top_cut)
    return tree


def coarse_cut(tree: LitTree, size: int) -> np.ndarray:
    """A cut of at most size nodes (preorder), refined from the root: the node with the largest
    luminance x (box diagonal + scene diagonal x (1 - cos half-angle)) splits into its children
    until the cut has size nodes or only exact nodes are left."""
    scene = float(np.linalg.norm(tree.hi[0] - tree.lo[0]))
    spread = np.linalg.norm(tree.hi - tree.lo, axis=1) + scene * (1 - np.cos(tree.cone_angle))
    priority = np.where(tree.exact, 0.0, tree.luminance * spread)
    heap = [(-priority[0], 0)]
    done = []
    while heap and len(heap) + len(done) < size:
        p, x = heapq.heappop(heap)
        if p == 0.0 or tree.exact[x]:
            done.append(x)
            continue
        for c in (x + 1, int(tree.skip[x + 1])):
            heapq.heappush(heap, (-priority[c], c))
    return np.sort(np.array(done + [x for _, x in heap], dtype=np.int64))


def lit_tree_arrays(tree: LitTree) -> dict[str, np.ndarray]:
    """The kernels' arrays (kernels/include/lit_tree.h): lit_nodes (m, 4, 4) float32, per node (lo, skip
    bits), (hi, exact bits), (cone axis, arrays.cone_cosines of the half-angle), (RGB intensity,
    representative slot bits); top (k,) int32 the coarse cut."""
    nodes = np.stack([float4(tree.lo, int_bits(tree.skip)), float4(tree.hi, int_bits(tree.exact)),
                      float4(tree.cone_axis, cone_cosines(tree.cone_angle, tree.exact)),
                      float4(tree.intensity, int_bits(tree.rep))], axis=1)
    return {"lit_nodes": nodes, "top": tree.top.astype(np.int32)}
