"""Compressed octree over VPL positions, built with numpy (no per-point Python loops).

Distinct positions are sorted by 63-bit Morton code. The internal nodes of the compressed octree
are exactly the cells shared by neighbours in that order (their longest common octal prefix), so
there are no chains of one-child nodes; a leaf is one distinct position, holding every VPL at it
(duplicates terminate by construction). Distinct positions that fall into the same finest cell
become the children of that cell. Nodes are stored in depth-first preorder with a `skip` index
(the node after the subtree), so kernels walk subtrees without a stack.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.arrays import LUMINANCE
from .morton import BITS, common_levels, morton_codes
from .node_ranges import cone_min_cosines, depths_from_parents, reduce_ranges



@dataclass
class Octree:
    """m nodes in depth-first preorder (node 0 is the root); n VPLs.

    vpl_order: (n,) int64, VPL index (input order) of each slot of the octree order; every node
               covers the contiguous slots [start, end) of it
    start, end: (m,) int64; parent: (m,) int64 (-1 for the root); skip: (m,) int64, the first node
               after the subtree (m for the last); depth: (m,) int64 (root 0)
    lo, hi: (m, 3) float64 tight box of the positions; center: (m, 3) box centre; radius: (m,)
               half the box diagonal (0 for a leaf)
    count: (m,) int64 VPLs; intensity: (m, 3) float64 summed RGB intensity; luminance: (m,)
    rep: (m,) int64 representative VPL (input index), drawn among the node's VPLs with
               probability proportional to luminance (seeded)
    cone_axis: (m, 3) float64 unit mean normal; cone_cos: (m,) cosine of the half-angle of the
               normal cone about it (-1: the normals span more than a half-space)
    """
    vpl_order: np.ndarray
    start: np.ndarray
    end: np.ndarray
    parent: np.ndarray
    skip: np.ndarray
    depth: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    center: np.ndarray
    radius: np.ndarray
    count: np.ndarray
    intensity: np.ndarray
    luminance: np.ndarray
    rep: np.ndarray
    cone_axis: np.ndarray
    cone_cos: np.ndarray

    def __len__(self) -> int:
        return len(self.start)

    @property
    def is_leaf(self) -> np.ndarray:
        return self.skip == np.arange(len(self.skip)) + 1

    @property
    def nbytes(self) -> int:
        return sum(v.nbytes for v in vars(self).values() if isinstance(v, np.ndarray))

    def children(self) -> tuple[np.ndarray, np.ndarray]:
        """CSR children: (offsets (m + 1,), nodes) with the children of node i in preorder at
        nodes[offsets[i]:offsets[i + 1]]."""
        kids = np.flatnonzero(self.parent >= 0)
        kids = kids[np.argsort(self.parent[kids], kind="stable")]   # by parent, then preorder
        offsets = np.zeros(len(self) + 1, dtype=np.int64)
        offsets[1:] = np.cumsum(np.bincount(self.parent[kids], minlength=len(self)))
        return offsets, kids


def build_octree(positions: np.ndarray, intensity: np.ndarray, normals: np.ndarray | None = None,
                 seed: int = 0) -> Octree:
    """Compressed octree over (n, 3) positions with (n, 3) RGB intensities and optional (n, 3)
    unit normals (for the normal cones)."""
    pos = np.asarray(positions, dtype=np.float64)
    inten = np.asarray(intensity, dtype=np.float64)
    n = len(pos)
    if n == 0:
        raise ValueError("build_octree needs at least one position")
    if normals is None:
        normals = np.zeros((n, 3))
    codes = morton_codes(pos)
    # VPLs sorted by code, then by exact position (equal positions become one leaf), then by
    # normal (a leaf's VPLs with equal normals are consecutive and share a shadow ray)
    nrm = np.asarray(normals, dtype=np.float64)
    vpl_order = np.lexsort((nrm[:, 2], nrm[:, 1], nrm[:, 0], pos[:, 2], pos[:, 1], pos[:, 0], codes))
    sp, sc = pos[vpl_order], codes[vpl_order]
    new_pos = np.r_[True, (sp[1:] != sp[:-1]).any(axis=1)]
    leaf_start = np.flatnonzero(new_pos)                  # first slot of each distinct position
    ucodes = sc[leaf_start]
    u = len(leaf_start)

    # internal nodes: the cell (level, prefix) shared by each pair of neighbours, as unique
    # ranges [a, b) over the distinct positions
    delta = common_levels(ucodes)                         # (u - 1,)
    if u > 1:
        shift = (3 * (BITS - delta)).astype(np.uint64)
        prefix = ucodes[:-1] >> shift
        a = np.searchsorted(ucodes, prefix << shift, side="left")
        last = ((prefix + np.uint64(1)) << shift) - np.uint64(1)
        b = np.searchsorted(ucodes, last, side="right")
        ab = np.unique(np.stack([a, b], axis=1), axis=0)
        ia, ib = ab[:, 0], ab[:, 1]
    else:
        ia = ib = np.zeros(0, dtype=np.int64)
    # all nodes as ranges over distinct positions: internal, then leaves [j, j + 1)
    ra = np.r_[ia, np.arange(u)]
    rb = np.r_[ib, np.arange(u) + 1]
    order = np.lexsort((-(rb - ra), ra))                  # preorder: by start, larger first
    ra, rb = ra[order], rb[order]
    m = len(ra)
    skip = np.searchsorted(ra, rb, side="left")

    # parent: the deeper of the cells shared across the range's two boundaries
    pad = np.r_[-1, delta, -1]                            # pad[j] = level shared by j-1 and j
    plevel = np.maximum(pad[ra], pad[rb])
    parent = np.full(m, -1, dtype=np.int64)
    has = plevel >= 0
    shift = (3 * (BITS - plevel[has])).astype(np.uint64)
    pref = ucodes[ra[has]] >> shift
    pa = np.searchsorted(ucodes, pref << shift, side="left")
    pb = np.searchsorted(ucodes, (((pref + np.uint64(1)) << shift) - np.uint64(1)), side="right")
    key = ra * (u + 1) + rb                               # unique per node
    by_key = np.argsort(key, kind="stable")
    parent[has] = by_key[np.searchsorted(key[by_key], pa * (u + 1) + pb)]
    depth = depths_from_parents(parent)

    start = leaf_start[ra]
    end = np.where(rb < u, leaf_start[np.minimum(rb, u - 1)], n)
    lo = reduce_ranges(np.minimum, sp, start, end, depth)
    hi = reduce_ranges(np.maximum, sp, start, end, depth)
    center = (lo + hi) / 2
    radius = np.linalg.norm(hi - lo, axis=1) / 2
    is_leaf = skip == np.arange(m) + 1
    radius[is_leaf] = 0.0
    count = end - start
    si = inten[vpl_order]
    csum = np.vstack([np.zeros((1, 3)), np.cumsum(si, axis=0)])
    node_int = csum[end] - csum[start]
    lum_slots = np.maximum(si @ LUMINANCE, 0.0)
    lsum = np.r_[0.0, np.cumsum(lum_slots)]
    node_lum = lsum[end] - lsum[start]
    # representative: slot drawn with probability proportional to luminance within the range
    rng = np.random.default_rng(seed)
    target = lsum[start] + rng.random(m) * node_lum
    slot = np.clip(np.searchsorted(lsum, target, side="right") - 1, start, end - 1)
    slot = np.where(node_lum > 0, slot, start)
    rep = vpl_order[slot]
    # normal cones
    sn = nrm[vpl_order]
    nsum = np.vstack([np.zeros((1, 3)), np.cumsum(sn, axis=0)])
    axis = nsum[end] - nsum[start]
    norm = np.linalg.norm(axis, axis=1, keepdims=True)
    axis = np.where(norm > 1e-12, axis / np.maximum(norm, 1e-300), 0.0)
    cos_min = cone_min_cosines(sn, axis, start, end, depth)
    return Octree(vpl_order=vpl_order, start=start, end=end, parent=parent, skip=skip, depth=depth,
                  lo=lo, hi=hi, center=center, radius=radius, count=count, intensity=node_int,
                  luminance=node_lum, rep=rep, cone_axis=axis, cone_cos=cos_min)
