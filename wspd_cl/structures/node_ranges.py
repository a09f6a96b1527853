"""Trees stored as node ranges over sorted slots (each node owns the slots [start, end) of its
subtree, in preorder; the octree, the lit tree, the pixel trees): reductions over the ranges,
depths from parent pointers and each node's cone of normals, in numpy."""
from __future__ import annotations

import numpy as np


def reduce_ranges(op, values: np.ndarray, start: np.ndarray, end: np.ndarray,
                  depth: np.ndarray) -> np.ndarray:
    """op.reduceat of values over the slot ranges [start, end) of the nodes; the ranges of one
    depth are disjoint, so one reduceat per depth."""
    out = np.empty((len(start),) + values.shape[1:], dtype=values.dtype)
    order = np.lexsort((start, depth))
    bounds = np.flatnonzero(np.r_[True, np.diff(depth[order]) != 0, True])
    n = len(values)
    for a, b in zip(bounds[:-1], bounds[1:]):
        nodes = order[a:b]
        idx = np.stack([start[nodes], end[nodes]], axis=1).ravel()
        if idx[-1] == n:
            idx = idx[:-1]
        out[nodes] = op.reduceat(values, idx, axis=0)[::2]
    return out


def depths_from_parents(parent: np.ndarray) -> np.ndarray:
    """Depth of each node from parent pointers (preorder: a parent precedes its children)."""
    depth = np.zeros(len(parent), dtype=np.int64)
    current = parent.copy()
    alive = current >= 0
    while alive.any():
        depth[alive] += 1
        current[alive] = parent[current[alive]]
        alive = current >= 0
    return depth


def normal_cones(slot_normals, start, end, depth) -> tuple[np.ndarray, np.ndarray]:
    """Per node, the normalised mean of its normals (0 where they cancel) and the largest angle
    to it in radians (pi: no bound): (m, 3) axes, (m,) half-angles."""
    nsum = np.vstack([np.zeros((1, 3)), np.cumsum(slot_normals, axis=0)])
    axis = nsum[end] - nsum[start]
    norm = np.linalg.norm(axis, axis=1, keepdims=True)
    axis = np.where(norm > 1e-12, axis / np.maximum(norm, 1e-300), 0.0)
    cos_min = cone_min_cosines(slot_normals, axis, start, end, depth)
    return axis, np.where(cos_min <= -1.0, np.pi, np.arccos(cos_min))


def cone_min_cosines(slot_normals, axis, start, end, depth) -> np.ndarray:
    """Per node, min over its VPLs of dot(axis, normal): one pass over the slots per depth."""
    m = len(start)
    out = np.ones(m)
    order = np.lexsort((start, depth))
    bounds = np.flatnonzero(np.r_[True, np.diff(depth[order]) != 0, True])
    for a, b in zip(bounds[:-1], bounds[1:]):
        nodes = order[a:b]
        owner = np.repeat(nodes, end[nodes] - start[nodes])
        slots = concat_ranges(start[nodes], end[nodes])
        dots = (slot_normals[slots] * axis[owner]).sum(axis=1)
        off = np.r_[0, np.cumsum(end[nodes] - start[nodes])[:-1]]
        out[nodes] = np.minimum.reduceat(dots, off)
    out[np.linalg.norm(axis, axis=1) == 0] = -1.0
    return np.clip(out, -1.0, 1.0)


def concat_ranges(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Concatenation of arange(start[i], end[i]) for all i (all non-empty)."""
    lengths = end - start
    offsets = np.r_[0, np.cumsum(lengths)[:-1]]
    return np.repeat(start - offsets, lengths) + np.arange(lengths.sum())
