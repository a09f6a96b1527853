"""The agglomerative light tree built by OpenCL kernels on the render device (kernels/ploc.cl).

The same parallel locally-ordered clustering as lightcuts_tree.build_light_tree (the numpy
reference), in float32 on the device: the leaves sorted by (group, Morton code at MORTON_BITS
per axis) with pyopencl's radix sort, then rounds of nearest neighbours in a window of PLOC_WINDOW clusters on
either side, mutual pairs merged at once (Morton neighbours pairwise where mutual pairs are too
few), the active list compacted by a scan, and the leaf ranges (and preorder indices) set
top-down, one launch per round. The host reads one number per round (the pairs merged). Representatives are drawn on
the device from the seed (Philox, keyed by node id): the same seed gives the same tree on every
device, up to float rounding of the costs. The finished tree is read back as a LightTree (the
methods' packers and diagnostics read it)."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pyopencl as cl
import pyopencl.array as cla

from ..base.arrays import padded4
from ..device.opencl import Device, event_seconds
from ..device.scans import device_scans, zeroed
from ..device.kernel_constants import PLOC_WINDOW
from .lightcuts_tree import LightTree
from .wspd_lit_tree import TOP_CUT, LitTree, build_lit_tree, coarse_cut, lit_tree_arrays

MORTON_BITS = 16               # per axis (at most 20: 3 group bits above the code)
# device bytes per VPL of a build, at most (2 nodes per VPL): per node the agglomeration's
# arrays (4 float4, a float2, an int2, 6 ints) and the lit tree's (7 float4, 7 ints); per VPL
# the costs (PLOC_WINDOW floats), sort keys and ids, the VPL uploads (3 float4) and 10 int lists
DEVICE_BYTES_PER_VPL = (2 * (4 * 16 + 8 + 8 + 6 * 4) + 2 * (7 * 16 + 7 * 4)
                        + PLOC_WINDOW * 4 + 12 + 3 * 16 + 10 * 4)


@dataclass(frozen=True)
class DeviceBuildTimes:
    """Seconds of a device build: wall (the whole call, host loop included), kernels (summed
    kernel event times), read_back (the finished tree copied to the host); rounds: merge
    rounds."""
    wall: float
    kernels: float
    read_back: float
    rounds: int

    def stats(self) -> dict:
        """The structure statistics of a device build (see methods.base.Structure)."""
        return {"structure_build_s": self.wall, "structure_build": "device",
                "structure_build_kernel_s": self.kernels,
                "structure_read_back_s": self.read_back, "tree_merge_rounds": self.rounds}


def prepare_tree_build(device: Device) -> None:
    """Build the programs and pyopencl's scan and sort kernels a device build uses (once per
    device; pyopencl's take about a second on a CPU device even from its cache)."""
    for filename in ("ploc.cl", "lit_build.cl"):
        device.programs.program(filename)
    device_scans(device)


def padded(count: int) -> tuple[int]:
    """A launch's global size: count rounded up to a multiple of 64 (the kernels skip the work-
    items past count), so that CPU devices get work-groups of many items whatever the count."""
    return (-(-count // 64) * 64,)


@dataclass
class _Agglomeration:
    """A finished agglomeration on the device: node arrays by name (ploc.cl), node_start,
    node_pre, node_depth and leaf_order (pyopencl arrays), the merge rounds (first node id,
    count), the uploaded VPL normals (n, 4), the events so far and the wall-clock start."""
    device: Device
    n: int
    node: dict
    start: cla.Array
    pre: cla.Array
    depth: cla.Array
    leaf_order: cla.Array
    batches: list
    vpl_normal: object
    events: list
    t_start: float

    def times(self, read_back: float) -> DeviceBuildTimes:
        self.device.queue.finish()
        return DeviceBuildTimes(time.perf_counter() - self.t_start, event_seconds(self.events),
                                read_back, len(self.batches))


def _agglomerate(device: Device, positions, intensity, normals, seed: int,
                 buckets: bool) -> _Agglomeration:
    """The agglomeration of build_light_tree_on_device, left on the device."""
    t_start = time.perf_counter()
    pos, inten, nrm = (np.ascontiguousarray(padded4(np.asarray(a)[:, :3])) for a in
                       (positions, intensity, normals))
    n = len(pos)
    if n == 0:
        raise ValueError("a light tree needs at least one VPL")
    m = 2 * n - 1
    q, ctx = device.queue, device.context
    kern = lambda name: device.programs.kernel("ploc.cl", name)   # noqa: E731
    scans = device_scans(device)
    device.check_fits(DEVICE_BYTES_PER_VPL * n, m * 16, f"the light tree of {n} VPLs")
    node = {"node_lo": device.array(np.float32, m, (4,)), "node_hi": device.array(np.float32, m, (4,)),
            "node_cone": device.array(np.float32, m, (4,)),
            "node_half": device.array(np.float32, m, (2,)),
            "node_power": device.array(np.float32, m, (4,)),
            "node_child": device.array(np.int32, m, (2,)), "node_rep": device.array(np.int32, m),
            "node_group": device.array(np.int32, m), "node_size": device.array(np.int32, m)}
    events = []

    p64 = pos[:, :3].astype(np.float64)
    lo = p64.min(axis=0)
    extent = float((p64.max(axis=0) - lo).max())
    scale = (1 << MORTON_BITS) / extent if extent > 0 else 0.0
    c2 = float(((p64.max(axis=0) - lo) ** 2).sum())
    keys = cla.empty(q, n, np.uint64)
    ids = cla.empty(q, n, np.int32)
    vpl_normal = device.upload(nrm)
    events.append(kern("ploc_leaves")(
        q, padded(n), n=n, vpl_pos=device.upload(pos), vpl_normal=vpl_normal,
        vpl_intensity=device.upload(inten), box_lo=np.r_[lo, 0.0].astype(np.float32),
        scale=scale, bits=MORTON_BITS, use_buckets=int(buckets), **node, keys=keys.data, ids=ids.data))
    (_, active), ev = scans["sort"](keys, ids, key_bits=3 * MORTON_BITS + 3 * buckets, queue=q)
    events.append(ev)
    active = active.data

    other = cl.Buffer(ctx, cl.mem_flags.READ_WRITE, size=max(4 * n, 16))
    cost = device.array(np.float32, n * PLOC_WINDOW)
    best = device.array(np.int32, n)
    best_cost = device.array(np.float32, n)
    flag, slot, gone, run_start = (cla.empty(q, n, np.int32) for _ in range(4))
    total = cla.empty(q, 1, np.int32)
    groups = cla.Array(q, m, np.int32, data=node["node_group"].buffer)
    metric = {k: node[k] for k in ("node_lo", "node_hi", "node_cone", "node_half", "node_power",
                                   "node_group")}
    batches = []                                  # (first node id, count) of each round
    k, next_id = n, n

    def pairs() -> int:
        events.append(scans["slots"](flag[:k], slot[:k], total, queue=q))
        return int(total.get(queue=q)[0])

    while k > 1:
        events.append(kern("ploc_costs")(q, padded(k), k=k, active=active, **metric, c2=c2,
                                         cost=cost))
        events.append(kern("ploc_nearest")(q, padded(k), k=k, window=min(PLOC_WINDOW, k - 1),
                                           cost=cost, best=best, best_cost=best_cost))
        events.append(kern("ploc_mutual")(q, padded(k), k=k, best=best, best_cost=best_cost,
                                          flag=flag.data))
        count = pairs()
        if count < max(1, k // 64):
            # chains of nearest neighbours leave few mutual pairs: Morton neighbours pairwise
            # within each group's run, across groups once every group is one cluster
            events.append(scans["run_start"](cla.Array(q, k, np.int32, data=active), groups,
                                             run_start[:k], queue=q))
            for across in (0, 1):
                events.append(kern("ploc_run_pairs")(
                    q, padded(k), k=k, across_groups=across, active=active,
                    node_group=node["node_group"], run_start=run_start.data, best=best,
                    flag=flag.data))
                count = pairs()
                if count:
                    break
        events.append(zeroed(q, gone))
        events.append(kern("ploc_merge")(q, padded(k), k=k, first_id=next_id, seed=seed,
                                         active=active, best=best, flag=flag.data,
                                         slot=slot.data, **node, gone=gone.data))
        events.append(scans["compact"](gone[:k], cla.Array(q, k, np.int32, data=active),
                                       cla.Array(q, k, np.int32, data=other), queue=q))
        batches.append((next_id, count))
        next_id += count
        k -= count
        active, other = other, active

    start, pre, depth = (cla.empty(q, m, np.int32) for _ in range(3))
    events += [zeroed(q, a) for a in (start, pre, depth)]
    for first, count in reversed(batches):
        events.append(kern("ploc_top_down")(q, padded(count), first=first, count=count,
                                            node_child=node["node_child"],
                                            node_size=node["node_size"], node_start=start.data,
                                            node_pre=pre.data, node_depth=depth.data))
    leaf_order = cla.empty(q, n, np.int32)
    events.append(kern("ploc_leaf_order")(q, padded(n), n=n, node_start=start.data,
                                          leaf_order=leaf_order.data))
    return _Agglomeration(device, n, node, start, pre, depth, leaf_order, batches, vpl_normal,
                          events, t_start)


def build_light_tree_on_device(device: Device, positions, intensity, normals, seed: int = 0,
                               buckets: bool = False) -> tuple[LightTree, DeviceBuildTimes]:
    """The light tree of n VPLs ((n, 3) or (n, 4) float32 positions, RGB intensities and unit
    normals) built on device: lightcuts_tree.build_light_tree's algorithm and tree layout. buckets:
    group the VPLs by wspd_lit_tree.normal_buckets (merged across buckets only once each bucket is
    one cluster), as build_light_tree's groups."""
    g = _agglomerate(device, positions, intensity, normals, seed, buckets)
    g.device.queue.finish()
    t0 = time.perf_counter()
    lo4, hi4, cone, power = (device.read(g.node[k]) for k in
                             ("node_lo", "node_hi", "node_cone", "node_power"))
    child, rep, size = (device.read(g.node[k]) for k in ("node_child", "node_rep", "node_size"))
    start = g.start.get(queue=device.queue).astype(np.int64)
    order = g.leaf_order.get(queue=device.queue)
    read_back = time.perf_counter() - t0
    tree = LightTree(left=child[:, 0].astype(np.int64), right=child[:, 1].astype(np.int64),
                     lo=lo4[:, :3].astype(np.float64), hi=hi4[:, :3].astype(np.float64),
                     cone_axis=cone[:, :3].astype(np.float64),
                     cone_angle=cone[:, 3].astype(np.float64),
                     intensity=power[:, :3].astype(np.float64),
                     luminance=power[:, 3].astype(np.float64), rep=rep.astype(np.int64),
                     start=start, end=start + size, leaf_order=order.astype(np.int64))
    return tree, g.times(read_back)


def build_lit_tree_on_device(device: Device, positions, intensity, normals, seed: int = 0,
                             top_cut: int = TOP_CUT) -> tuple[LitTree, DeviceBuildTimes]:
    """The LitTree of n VPLs (as build_light_tree_on_device takes them) built on device:
    wspd_lit_tree.build_lit_tree's tree (the agglomeration grouped by normal bucket, its nodes in
    preorder, the normals' cones from the VPLs), its representatives those the agglomeration
    drew (each a child's, in proportion to luminance, as build_lit_tree's); the coarse cut is
    chosen on the host (wspd_lit_tree.coarse_cut, a heap of top_cut nodes)."""
    g = _agglomerate(device, positions, intensity, normals, seed, buckets=True)
    n, q, node = g.n, device.queue, g.node
    m = 2 * n - 1
    kern = lambda name: device.programs.kernel("lit_build.cl", name)   # noqa: E731
    sums = {k: device.array(np.float32, m, (4,)) for k in ("node_nsum", "node_nlo", "node_nhi")}
    g.events.append(kern("lit_leaf_normals")(q, padded(n), n=n, vpl_normal=g.vpl_normal, **sums))
    for first, count in g.batches:
        g.events.append(kern("lit_normals")(q, padded(count), first=first, count=count,
                                            node_child=node["node_child"], **sums))
    out = {**{k: device.array(np.float32, m, (4,)) for k in ("lo", "hi", "power", "cone")},
           **{k: device.array(np.int32, m) for k in ("start", "end", "skip", "depth", "rep",
                                                      "exact", "bucket")}}
    g.events.append(kern("lit_nodes")(
        q, padded(m), m=m, **{k: node[k] for k in ("node_lo", "node_hi", "node_power",
                                                  "node_rep", "node_group", "node_size")},
        node_start=g.start.data, node_pre=g.pre.data, node_depth=g.depth.data, **sums,
        leaf_order=g.leaf_order.data, vpl_normal=g.vpl_normal, **out))
    q.finish()
    t0 = time.perf_counter()
    h = {k: device.read(v) for k, v in out.items()}
    order = g.leaf_order.get(queue=q).astype(np.int64)
    read_back = time.perf_counter() - t0
    ints = {k: h[k].astype(np.int64) for k in ("start", "end", "skip", "depth", "rep", "bucket")}
    tree = LitTree(vpl_order=order, **ints, lo=h["lo"][:, :3].astype(np.float64),
                   hi=h["hi"][:, :3].astype(np.float64),
                   intensity=h["power"][:, :3].astype(np.float64),
                   luminance=h["power"][:, 3].astype(np.float64),
                   cone_axis=h["cone"][:, :3].astype(np.float64),
                   cone_angle=h["cone"][:, 3].astype(np.float64), exact=h["exact"].astype(bool),
                   top=np.zeros(0, np.int64))
    tree.top = coarse_cut(tree, top_cut)
    return tree, g.times(read_back)


def lit_tree_of(vpls, seed: int, device=None) -> tuple[LitTree, dict[str, np.ndarray], dict]:
    """The lit tree of a VPL set (vpl.VPLs), its kernel arrays (lit_tree_arrays, and the VPLs'
    positions and normals in slot order: vpl_pos, vpl_normal) and its build statistics
    (structure_build_s, its wall-clock seconds, packing included; structure_build, where). Built
    on device (build_lit_tree_on_device) where one is given, else by numpy."""
    t0 = time.perf_counter()
    if device is None:
        tree = build_lit_tree(vpls.position[:, :3], vpls.intensity[:, :3], vpls.normal[:, :3],
                              seed=seed)
        stats = {"structure_build": "numpy"}
    else:
        tree, times = build_lit_tree_on_device(device, vpls.position, vpls.intensity,
                                               vpls.normal, seed=seed)
        stats = times.stats()
    o = tree.vpl_order
    arrays = {**lit_tree_arrays(tree), "vpl_pos": vpls.position[o], "vpl_normal": vpls.normal[o]}
    return tree, arrays, {**stats, "structure_build_s": time.perf_counter() - t0}
