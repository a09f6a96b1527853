"""The octree and its WSPD as the kernels read them (kernels/include/wspd_query.h), and the query that lists
a point's clusters on a device."""
from __future__ import annotations

import numpy as np

from ..base.arrays import float4, int_bits
from ..device.opencl import Device
from ..base.errors import UserError
from .octree import Octree
from .wspd_pairs import WSPD


def octree_arrays(tree: Octree, wspd: WSPD | None) -> dict[str, np.ndarray]:
    """The kernels' node arrays: ball (m, 4) float32 (centre, radius), link (m, 4) int32 (parent,
    skip, first slot, end slot), power (m, 4) float32 (RGB intensity, representative slot as int32
    bits), cone (m, 4) float32 (unit normal-cone axis, cosine of its half-angle; -1: more than a
    half-space), partner_offsets (m + 1,) int32, partners (k,) int32 (empty without a WSPD)."""
    m = len(tree)
    slot_of = np.empty(len(tree.vpl_order), dtype=np.int64)
    slot_of[tree.vpl_order] = np.arange(len(tree.vpl_order))
    ball = float4(tree.center, tree.radius)
    link = np.stack([tree.parent, tree.skip, tree.start, tree.end], axis=1).astype(np.int32)
    power = float4(tree.intensity, int_bits(slot_of[tree.rep]))
    cone = float4(tree.cone_axis, tree.cone_cos)
    if wspd is None:
        offsets, partners = np.zeros(m + 1, np.int32), np.zeros(0, np.int32)
    elif len(wspd.partners) >= 2**31:
        raise UserError(f"the WSPD has {len(wspd.pairs)} pairs: more than int32 offsets hold")
    else:
        offsets, partners = wspd.partner_offsets.astype(np.int32), wspd.partners.astype(np.int32)
    return {"ball": ball, "link": link, "power": power, "cone": cone, "partner_offsets": offsets,
            "partners": partners}


QUERY_ARRAYS = ("ball", "link", "power", "partner_offsets", "partners")  # kernels/include/wspd_query.h


def octree_structure_arrays(tree: Octree, wspd: WSPD | None, vpls) -> dict[str, np.ndarray]:
    """What kernels/wspd.cl reads, by argument name: octree_arrays' QUERY_ARRAYS (not the cones:
    no kernel of a method reads them yet) and the VPLs in slot order (vpl_pos, vpl_normal,
    vpl_intensity: (n, 4) float32)."""
    o = tree.vpl_order
    arrays = octree_arrays(tree, wspd)
    return {**{k: arrays[k] for k in QUERY_ARRAYS}, "vpl_pos": vpls.position[o],
            "vpl_normal": vpls.normal[o], "vpl_intensity": vpls.intensity[o]}


def list_clusters(device: Device, buffers: dict, points: np.ndarray, eps: float, cut: bool,
                  capacity: int = 4096) -> list[np.ndarray]:
    """The cluster nodes of the query for each of (n, 3) points (kernels/wspd_list.cl), on the
    octree uploaded as buffers (device arrays by name, holding QUERY_ARRAYS: e.g. the
    octree_structure_arrays of an OctreeClusters structure on the device)."""
    n = len(points)
    pts = np.zeros((n, 4), np.float32)
    pts[:, :3] = points
    kernel = device.programs.kernel("wspd_list.cl", "list_clusters")
    while True:
        lists, counts = device.array(np.int32, n, (capacity,)), device.array(np.int32, n)
        kernel(device.queue, (n,), points=device.upload(pts), n=n, cut=int(cut), sep_eps=eps,
               **{k: buffers[k] for k in QUERY_ARRAYS}, capacity=capacity, lists=lists, counts=counts)
        c = device.read(counts)
        if c.max(initial=0) <= capacity:
            break
        capacity = int(c.max())
    flat = device.read(lists)
    return [flat[i, :c[i]] for i in range(n)]
