"""Bounding volume hierarchy over triangles, built with numpy and flattened for OpenCL.

Binned SAH, top-down and breadth-first: all nodes of a level are split at once. Each triangle's
centroid is binned along the three axes of its node's centroid box (a quarter as many bins as the
node has triangles, 4 to SAH_BINS), bin counts and boxes are gathered by sorting on (node, axis,
bin) and reducing, prefix and suffix sweeps give the SAH cost of every split plane, and each
node's triangles are partitioned with one stable argsort per level. Node boxes are min/max
reductions over each node's contiguous range of the final triangle order. device_nodes collapses
the binary tree into the 4-wide layout the kernels traverse.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.arrays import int_bits
from ..base.errors import UserError
from ..device.kernel_constants import BVH_MAX_DEPTH as MAX_DEPTH  # levels of the binary BVH
from ..device.kernel_constants import BVH_WIDTH
MEDIAN_DEPTH = 40       # below this depth nodes are halved, which bounds the depth
SAH_BINS = 16


@dataclass
class BVH:
    """nodes: (m, 2, 4) float32: (lo.xyz, a), (hi.xyz, b) with a, b int32 bit patterns in w:
    b < 0: leaf over triangles [a, a - b) of the BVH order; b >= 0: children a and b.
    order: (n,) int64, scene triangle index of each BVH-order triangle.
    depth: levels below the root."""
    nodes: np.ndarray
    order: np.ndarray
    depth: int

    @property
    def children(self) -> np.ndarray:
        """(m, 2) int32 (a, b) per node."""
        return self.nodes[:, :, 3].copy().view(np.int32)

    @property
    def boxes(self) -> tuple[np.ndarray, np.ndarray]:
        return self.nodes[:, 0, :3], self.nodes[:, 1, :3]


def _half_area(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    d = np.maximum(hi - lo, np.float32(0))       # empty boxes (inf, -inf) have area 0
    return d[..., 0] * (d[..., 1] + d[..., 2]) + d[..., 1] * d[..., 2]


def _sah_split(perm, start, count, centroid, tri_lo, tri_hi, bins: int, median: bool) -> np.ndarray:
    """Partition perm in place for the nodes [start, start + count) (count > 1, disjoint ranges
    in increasing order) at the best of the bins - 1 planes per axis by SAH; returns the size of
    each node's left part."""
    k = len(start)
    offsets = np.concatenate([[0], np.cumsum(count)[:-1]])
    node_of = np.repeat(np.arange(k, dtype=np.int32), count)
    local = np.arange(len(node_of)) - offsets[node_of]
    pos = start[node_of] + local
    prims = perm[pos]
    right = local >= (count // 2)[node_of]                        # fallback: halve the range
    if not median:
        c = centroid[prims]
        cmin = np.minimum.reduceat(c, offsets, axis=0)
        extent = np.maximum.reduceat(c, offsets, axis=0) - cmin
        scale = np.where(extent > 0, bins / np.where(extent > 0, extent, 1), 0).astype(np.float32)
        bin_of = np.clip(((c - cmin[node_of]) * scale[node_of]).astype(np.int32), 0, bins - 1)
        nb = k * 3 * bins
        blo = np.full((nb, 3), np.inf, np.float32)
        bhi = np.full((nb, 3), -np.inf, np.float32)
        lo, hi = tri_lo[prims], tri_hi[prims]
        counts = np.zeros(nb, np.int64)
        for axis in range(3):        # group by (node, axis, bin): min / max need no stable order
            key = (node_of * 3 + axis) * bins + bin_of[:, axis]
            by_key = np.argsort(key)
            sorted_key = key[by_key]
            first = np.flatnonzero(np.r_[True, sorted_key[1:] != sorted_key[:-1]])
            used = sorted_key[first]
            counts[used] = np.diff(np.r_[first, len(key)])
            blo[used] = np.minimum.reduceat(lo[by_key], first, axis=0)
            bhi[used] = np.maximum.reduceat(hi[by_key], first, axis=0)
        counts = counts.reshape(k, 3, bins)
        blo, bhi = blo.reshape(k, 3, bins, 3), bhi.reshape(k, 3, bins, 3)
        n_left = np.cumsum(counts, axis=2)[:, :, :-1]
        a_left = _half_area(np.minimum.accumulate(blo, axis=2)[:, :, :-1],
                            np.maximum.accumulate(bhi, axis=2)[:, :, :-1])
        a_right = _half_area(np.minimum.accumulate(blo[:, :, ::-1], axis=2)[:, :, -2::-1],
                             np.maximum.accumulate(bhi[:, :, ::-1], axis=2)[:, :, -2::-1])
        n_right = count[:, None, None] - n_left
        cost = a_left * n_left + a_right * n_right
        cost = np.where((n_left > 0) & (n_right > 0), cost, np.inf).reshape(k, -1)
        best = cost.argmin(axis=1)
        valid = np.isfinite(cost[np.arange(k), best])
        axis, plane = best // (bins - 1), best % (bins - 1)
        sah_right = bin_of[np.arange(len(prims)), axis[node_of]] > plane[node_of]
        right = np.where(valid[node_of], sah_right, right)
    order = np.argsort(node_of.astype(np.int64) * 2 + right, kind="stable")
    perm[pos] = prims[order]
    return count - np.bincount(node_of, weights=right, minlength=k).astype(np.int64)


def sah_bins(count: np.ndarray, most: int = SAH_BINS) -> np.ndarray:
    """Bins per node: a quarter of its triangles, a power of two from 4 to `most`."""
    power = np.clip(np.floor(np.log2(np.maximum(count, 1) / 4)), 2, None)
    return np.minimum(2 ** power, most).astype(np.int64)


def sah_cost(bvh: BVH) -> float:
    """The SAH cost of the binary BVH: (sum over inner nodes of their box area + sum over leaves of
    area x triangle count) / root area, i.e. expected box tests + triangle tests of a random ray
    that hits the root (unit costs)."""
    ch = bvh.children
    area = _half_area(*bvh.boxes).astype(np.float64)
    leaf = ch[:, 1] < 0
    return float((area[~leaf].sum() + (area[leaf] * -ch[leaf, 1]).sum()) / area[0])


def build_bvh(triangles: np.ndarray, leaf_size: int = 4, bins: int = SAH_BINS,
              adaptive: bool = True) -> BVH:
    """Binned-SAH BVH over (n, 3, 3) triangles; nodes of <= leaf_size triangles are leaves.
    adaptive: a node of c triangles is binned into sah_bins(c, bins) bins per axis, else into
    `bins` (the reference build sah_cost is compared with)."""
    n = len(triangles)
    tri = triangles.astype(np.float32)
    tri_lo, tri_hi = tri.min(axis=1), tri.max(axis=1)
    centroid = (tri_lo + tri_hi) / np.float32(2)
    perm = np.arange(n)

    starts, ends, a_out, b_out = [], [], [], []      # per level, in node-id order
    lvl_start, lvl_end = np.array([0]), np.array([n])
    next_id, depth = 1, 0
    while len(lvl_start):
        count = lvl_end - lvl_start
        leaf = count <= leaf_size
        inner = np.flatnonzero(~leaf)
        split = np.zeros(len(inner), np.int64)
        node_bins = sah_bins(count[inner], bins) if adaptive else np.full(len(inner), bins)
        for b in np.unique(node_bins):           # one vectorised split per bin count
            group = node_bins == b
            node = inner[group]
            split[group] = lvl_start[node] + _sah_split(perm, lvl_start[node], count[node], centroid,
                                                        tri_lo, tri_hi, int(b), median=depth >= MEDIAN_DEPTH)
        a = np.where(leaf, lvl_start, 0).astype(np.int64)
        b = np.where(leaf, -count, 0).astype(np.int64)
        a[inner] = next_id + 2 * np.arange(len(inner))
        b[inner] = a[inner] + 1
        next_id += 2 * len(inner)
        starts.append(lvl_start); ends.append(lvl_end); a_out.append(a); b_out.append(b)
        lvl_start = np.stack([lvl_start[inner], split], axis=1).ravel()
        lvl_end = np.stack([split, lvl_end[inner]], axis=1).ravel()
        if len(lvl_start):
            depth += 1
    if depth > MAX_DEPTH:
        raise UserError(f"BVH deeper than {MAX_DEPTH} levels ({n} triangles)")

    tri_lo, tri_hi = tri_lo[perm], tri_hi[perm]
    m = sum(len(s) for s in starts)
    nodes = np.zeros((m, 2, 4), dtype=np.float32)
    # the ranges of one level are disjoint and increasing: one reduceat per level
    offset = 0
    for s, e in zip(starts, ends):
        idx = np.stack([s, e], axis=1).ravel()
        if idx[-1] == n:
            idx = idx[:-1]
        nodes[offset:offset + len(s), 0, :3] = np.minimum.reduceat(tri_lo, idx, axis=0)[::2]
        nodes[offset:offset + len(s), 1, :3] = np.maximum.reduceat(tri_hi, idx, axis=0)[::2]
        offset += len(s)
    ints = nodes[:, :, 3].view(np.int32)
    ints[:, 0] = np.concatenate(a_out)
    ints[:, 1] = np.concatenate(b_out)
    nodes[:, :, 3] = ints.view(np.float32)
    return BVH(nodes=nodes, order=perm, depth=depth)


def device_triangles(triangles: np.ndarray, bvh: BVH) -> np.ndarray:
    """(n, 3, 4) float32 in BVH order: v0, e1 = v1 - v0, e2 = v2 - v0 (w = 0), as bvh.h reads them."""
    t = triangles[bvh.order].astype(np.float32)
    out = np.zeros((len(t), 3, 4), dtype=np.float32)
    out[:, 0, :3] = t[:, 0]
    out[:, 1, :3] = t[:, 1] - t[:, 0]
    out[:, 2, :3] = t[:, 2] - t[:, 0]
    return out


ENTRY_ROWS, PACKET_ROWS = 8, 10     # float4 rows of an entry and of a leaf packet


def device_nodes(bvh: BVH, triangles: np.ndarray, cutouts=None) -> np.ndarray:
    """(r, 4) float32, the traversal layout kernels/include/bvh.h reads: entries of 8 rows, then leaf
    packets of 10 rows; with cutouts (the scene's Surface in BVH order, for a scene with alpha
    cut-outs: the build variant WSPD_CL_CUTOUTS reads them) a header row first, which every row
    reference counts in, and the cut-out rows after the packets (cutout_rows).

    Entries are collapsed from the binary BVH: the root's entry starts from its two children and
    twice replaces the inner one of largest box area by its own two children; every inner node
    left in a lane gets its entry the same way. Rows, one lane per child: lo.x, lo.y,
    lo.z, hi.x, hi.y, hi.z, ref, count (ref and count int32 bit patterns): count > 0: a leaf of
    count triangles whose packets start at row ref; count == 0: the entry ref (rows 8 ref ...);
    count < 0: no child (its box is all zeros). Entry 0 is the root's.

    A leaf's triangles, 4 to a packet, in rows, one lane per triangle: v0.x, v0.y, v0.z, v1.x ..
    v2.z (float32, the scene's own vertices, so that shared vertices are bit-identical), and the
    BVH-order triangle index (int32 bit pattern; -1 and all-zero rows for an empty lane)."""
    header_rows = int(cutouts is not None)
    ch = bvh.children
    lo, hi = bvh.boxes
    inner = ch[:, 1] >= 0
    area = _half_area(lo, hi)
    entries, lanes = [np.array([0])], []
    frontier = np.array([0])
    while len(frontier):
        if not inner[frontier[0]]:                               # a leaf root
            lane = np.array([[0, -1, -1, -1]])
        else:                       # the two children, then twice: open the largest inner lane
            lane = np.full((len(frontier), 4), -1, np.int64)
            lane[:, 0], lane[:, 1] = ch[frontier, 0], ch[frontier, 1]
            used = np.full(len(frontier), 2)
            rows = np.arange(len(frontier))
            for _ in range(BVH_WIDTH - 2):
                can = (lane >= 0) & inner[np.maximum(lane, 0)]
                by_area = np.where(can, area[np.maximum(lane, 0)], -np.inf)
                pick = by_area.argmax(axis=1)
                go = np.isfinite(by_area[rows, pick])
                r, k = rows[go], pick[go]
                opened = lane[r, k]
                lane[r, k] = ch[opened, 0]
                lane[r, used[go]] = ch[opened, 1]
                used[go] += 1
        lanes.append(lane)
        frontier = lane[(lane >= 0) & inner[np.maximum(lane, 0)]]
        entries.append(frontier)
    lane = np.concatenate(lanes)                                 # (k, 4) binary node or -1
    entry_of = np.full(len(ch), -1, np.int64)
    entry_of[np.concatenate(entries)] = np.arange(len(lane))
    valid = lane >= 0
    node = np.maximum(lane, 0)
    leaf = valid & ~inner[node]
    # leaf packets: each leaf's triangles [first, first + count) in ceil(count / 4) packets
    first, count = ch[node[leaf], 0].astype(np.int64), -ch[node[leaf], 1].astype(np.int64)
    n_packets = -(-count // BVH_WIDTH)
    packet_start = np.concatenate([[0], np.cumsum(n_packets)[:-1]])
    k = len(lane)
    ref = np.where(valid, ENTRY_ROWS * entry_of[node] + header_rows, 0)
    ref[leaf] = ENTRY_ROWS * k + PACKET_ROWS * packet_start + header_rows
    entries_out = np.zeros((k, ENTRY_ROWS, 4), np.float32)
    entries_out[:, 0:3, :] = np.where(valid[:, None, :], lo[node].transpose(0, 2, 1), 0)
    entries_out[:, 3:6, :] = np.where(valid[:, None, :], hi[node].transpose(0, 2, 1), 0)
    entries_out[:, 6, :] = ref.astype(np.int32).view(np.float32)
    cnt = np.where(valid, 0, -1)
    cnt[leaf] = count
    entries_out[:, 7, :] = cnt.astype(np.int32).view(np.float32)

    packets = np.zeros((int(n_packets.sum()), PACKET_ROWS, 4), np.float32)
    index = np.full((len(packets), 4), -1, np.int32)
    within = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    slot = np.repeat(packet_start * BVH_WIDTH, count) + within      # packet * 4 + lane
    tri_index = np.repeat(first, count) + within
    tri = np.asarray(triangles, np.float32)[bvh.order[tri_index]]    # (t, 3 vertices, xyz)
    p, lane_of = slot // BVH_WIDTH, slot % BVH_WIDTH
    packets[p, 0:9, lane_of] = tri.reshape(len(tri), 9)
    index[p, lane_of] = tri_index
    packets[:, 9, :] = index.view(np.float32)
    nodes = np.concatenate([np.zeros((header_rows, 4), np.float32), entries_out.reshape(-1, 4),
                            packets.reshape(-1, 4)])
    return nodes if cutouts is None else cutout_rows(nodes, cutouts)


def cutout_rows(nodes: np.ndarray, surface) -> np.ndarray:
    """The nodes of a device_nodes layout with its header row, with kernels/include/bvh.h's
    cut-out header, records and masks: surface (scene.surface.Surface) in BVH order; each
    texture of a cut-out triangle becomes a mask of its alpha bytes."""
    n = len(surface)
    used = sorted(set(surface.texture[surface.alpha_cutoff > 0].tolist()))
    mask_of = {t: k for k, t in enumerate(used)}
    records = np.zeros((n, 2, 4), np.float32)
    records[:, 0] = surface.uv[:, :2].reshape(n, 4)
    records[:, 1, :2] = surface.uv[:, 2]
    cut = (surface.alpha_cutoff > 0) & (surface.texture >= 0)
    records[:, 1, 2] = int_bits(np.array([mask_of.get(t, 0) for t in surface.texture]))
    records[:, 1, 3] = np.where(cut, surface.alpha_cutoff, 0)
    first_record = len(nodes)
    first_mask = first_record + 2 * n
    first_bytes = first_mask + len(used)
    table, chunks, row = [], [], first_bytes
    for t in used:
        tex = surface.textures[t]
        alpha = tex.texels[..., 3].ravel()
        alpha = np.concatenate([alpha, np.zeros(-len(alpha) % 16, np.uint8)])
        table.append([row, tex.width, tex.height, tex.wrap])
        chunks.append(alpha.view(np.float32).reshape(-1, 4))
        row += len(chunks[-1])
    out = np.concatenate([nodes, records.reshape(-1, 4),
                          np.asarray(table, np.int32).reshape(-1, 4).view(np.float32),
                          *chunks])
    out[0, :2] = int_bits(np.array([first_record, first_mask]))
    return out
