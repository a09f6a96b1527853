"""Well-separated pair decomposition over a compressed octree (numpy, breadth-first).

Two nodes A, B are well separated for eps > 0 when
    2 max(r_A, r_B) < eps (|c_A - c_B| - r_A - r_B)
(bounding balls: centre c, radius r). The standard recursion starts from the pairs of children of
every internal node; a candidate that is well separated is emitted, otherwise the node with the
larger radius is replaced by its children. Every round handles all candidates at once as arrays.
Every pair of distinct positions then lies in exactly one emitted pair.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .node_ranges import concat_ranges
from .octree import Octree


@dataclass
class WSPD:
    """pairs: (k, 2) int32 node pairs (each unordered pair once); partner_offsets: (m + 1,) int64
    and partners: (2k,) int32, CSR: the partners of node i are partners[offsets[i]:offsets[i+1]]
    (each pair stored in both directions); eps: the separation used."""
    pairs: np.ndarray
    partner_offsets: np.ndarray
    partners: np.ndarray
    eps: float

    @property
    def nbytes(self) -> int:
        return self.pairs.nbytes + self.partner_offsets.nbytes + self.partners.nbytes


def well_separated(center_a, radius_a, center_b, radius_b, eps: float) -> np.ndarray:
    """The ball test, vectorised over pairs."""
    d = np.linalg.norm(center_a - center_b, axis=-1)
    return 2.0 * np.maximum(radius_a, radius_b) < eps * (d - radius_a - radius_b)


def _child_pairs(offsets: np.ndarray, kids: np.ndarray):
    """All pairs of siblings (i < j) of every internal node."""
    nk = np.diff(offsets)
    # for the child at position t of a node with k children: partners at positions t+1 .. k-1
    owner = np.repeat(np.arange(len(nk)), nk)
    pos = np.arange(len(kids)) - offsets[owner]
    later = nk[owner] - 1 - pos
    first = np.repeat(np.arange(len(kids)), later)
    second = concat_ranges(np.arange(len(kids)) + 1, np.arange(len(kids)) + 1 + later)[:len(first)] \
        if len(first) else first
    return kids[first], kids[second]


CHUNK = 1 << 24      # candidate pairs handled at once: bounds the build's working memory


class TooManyPairs(MemoryError):
    """The WSPD would exceed the pair budget given to wspd_pairs."""


def wspd_pairs(tree: Octree, eps: float, max_pairs: int | None = None) -> WSPD:
    """The WSPD of the octree's distinct positions for separation eps (> 0). Raises
    TooManyPairs as soon as more than max_pairs pairs would be produced."""
    if not (np.isfinite(eps) and eps > 0):
        raise ValueError(f"eps must be a finite number > 0, got {eps}")
    offsets, kids = tree.children()
    kids = kids.astype(np.int32)                   # node indices: int32 halves the candidates
    nk = np.diff(offsets)
    c, r = tree.center, tree.radius
    pending = [_child_pairs(offsets, kids)]
    out_u, out_v, total = [], [], 0
    while pending:
        u, v = pending.pop()
        if len(u) > CHUNK:
            pending += [(u[CHUNK:], v[CHUNK:]), (u[:CHUNK], v[:CHUNK])]
            continue
        # two leaves (distinct positions) are always separated, also where eps * d underflows
        sep = well_separated(c[u], r[u], c[v], r[v], eps) | ((r[u] == 0) & (r[v] == 0))
        out_u.append(u[sep]); out_v.append(v[sep])
        total += int(sep.sum())
        if max_pairs is not None and total > max_pairs:
            raise TooManyPairs(f"more than {max_pairs} pairs")
        u, v = u[~sep], v[~sep]
        if not len(u):
            continue
        split_u = r[u] >= r[v]            # the larger ball is split (it is internal: r > 0)
        x, y = np.where(split_u, u, v), np.where(split_u, v, u)
        k = nk[x]
        pending.append((kids[concat_ranges(offsets[x], offsets[x] + k)], np.repeat(y, k)))
    pu = np.concatenate(out_u) if out_u else np.zeros(0, np.int32)
    pv = np.concatenate(out_v) if out_v else np.zeros(0, np.int32)
    src, dst = np.r_[pu, pv], np.r_[pv, pu]
    order = np.argsort(src, kind="stable")
    part_off = np.zeros(len(tree) + 1, dtype=np.int64)
    part_off[1:] = np.cumsum(np.bincount(src, minlength=len(tree)))
    return WSPD(pairs=np.stack([pu, pv], axis=1), partner_offsets=part_off,
                partners=dst[order], eps=float(eps))
