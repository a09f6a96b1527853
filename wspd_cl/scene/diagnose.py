"""Why a render is black: the causes that a scene's geometry shows, checked in numpy.

Light reaches the camera only from an emitter's front side (emitters are one-sided, emitting on
the side of their winding normal (v1 - v0) x (v2 - v0)) and only through space that no closed,
opaque surface divides. `black_image_causes` checks the scene for what rules that out:

- the camera looks away from every triangle;
- no emitter has any geometry on its emitting side (all face away from the scene, or it is flat);
- a closed mesh separates the camera from every emitter (the camera inside a closed mesh that
  holds no emitter, or every emitter sealed inside one that the camera is outside of).

Each check is exact for what it tests (half-spaces, ray parity against closed meshes) and costs
at most a few seconds on a million triangles; occlusion by open geometry is not looked at.
"""
from __future__ import annotations

import numpy as np

from .loader import Scene

EMITTER_SAMPLE = 1024        # emitters tested against closed meshes (evenly spaced among them)
CHUNK = 1 << 22              # products per vectorised block (memory: ~32 MB of float64)
# directions of the parity rays: irrational-ish, so that they meet no axis-aligned edge
_RAY_DIRECTIONS = np.array([[0.5717, 0.6742, 0.4673], [-0.3461, 0.8522, -0.3921],
                            [0.2113, -0.5412, 0.8138]])
_RAY_DIRECTIONS /= np.linalg.norm(_RAY_DIRECTIONS, axis=1, keepdims=True)


def black_image_causes(scene: Scene) -> list[str]:
    """The causes of a black image that scene's geometry shows, one line each (lower case, no
    final period, naming positions in scene units), in the order of the module's list; [] when
    it shows none (then look at the emitters' power, the exposure, or occlusion by open
    geometry)."""
    tris = scene.triangles.astype(np.float64)
    tol = 1e-6 * max(scene.diagonal, 1e-30)
    checks = (_camera_looks_away, _emitters_face_nothing, _closed_mesh_separates)
    return [cause for check in checks if (cause := check(scene, tris, tol))]


def _fmt(p) -> str:
    """A point as '(x, y, z)', 4 significant digits."""
    return "(" + ", ".join(f"{x:.4g}" for x in p) + ")"


def _camera_looks_away(scene: Scene, tris: np.ndarray, tol: float) -> str | None:
    """Whether no vertex lies more than tol in front of the camera's plane (then no triangle
    does)."""
    pos = np.asarray(scene.camera.position, dtype=np.float64)
    forward = np.asarray(scene.camera.look_at, dtype=np.float64) - pos
    forward /= np.linalg.norm(forward)
    if ((tris.reshape(-1, 3) - pos) @ forward).max() > tol:
        return None
    return (f"the camera at {_fmt(pos)} looks away from the scene: no triangle lies in front of "
            f"it (look_at {_fmt(scene.camera.look_at)})")


def _unit_normals(tris: np.ndarray) -> np.ndarray:
    """(n, 3) unit winding normals (v1 - v0) x (v2 - v0) of (n, 3, 3) triangles of non-zero area."""
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def _emitters_face_nothing(scene: Scene, tris: np.ndarray, tol: float) -> str | None:
    """Whether no emitter has a vertex of the scene more than tol in front of its plane (the
    open half-space it emits into); an early return at the first one that has."""
    emitters = tris[scene.emitter_mask]
    normals = _unit_normals(emitters)
    offsets = (emitters[:, 0] * normals).sum(axis=1)
    points = tris.reshape(-1, 3)
    behind = False
    step = max(1, CHUNK // len(points))
    for i in range(0, len(emitters), step):
        height = points @ normals[i:i + step].T - offsets[i:i + step]      # (points, chunk)
        if (height.max(axis=0) > tol).any():
            return None
        behind = behind or bool((height.min(axis=0) < -tol).any())
    if behind:
        return (f"every emitter ({len(emitters)} triangles) faces away from the scene: nothing "
                f"lies on the side it emits to, that of (v1 - v0) x (v2 - v0), while geometry "
                f"lies behind it (reversed winding?)")
    return (f"no emitter faces any geometry: the {len(emitters)} emitter triangles have nothing "
            f"on either side (the scene is flat)")


# --------------------------------------------------------------------------- closed meshes

def _weld(tris: np.ndarray, tol: float) -> np.ndarray:
    """(n, 3) int vertex ids of the triangles, equal for corners within about tol of each other
    (coordinates rounded to a grid of tol, at most ~1e6 steps per axis as tol is 1e-6 of the
    diagonal, so that a corner's three steps make one int64 key); triangles with a repeated id
    get -1 throughout."""
    grid = np.round(tris.reshape(-1, 3) / tol).astype(np.int64)
    grid -= grid.min(axis=0)
    size = grid.max(axis=0) + 1
    keys = (grid[:, 0] * size[1] + grid[:, 1]) * size[2] + grid[:, 2]
    ids = np.unique(keys, return_inverse=True)[1].reshape(-1, 3)
    degenerate = (ids[:, 0] == ids[:, 1]) | (ids[:, 1] == ids[:, 2]) | (ids[:, 0] == ids[:, 2])
    ids[degenerate] = -1
    return ids


def _components(ids: np.ndarray) -> np.ndarray:
    """(n,) label of each triangle's connected component (triangles sharing a vertex id are
    connected; label = the smallest vertex id in it): union-find by hooking roots to the smaller
    root of each edge and pointer jumping, O(log n) vectorised rounds in practice."""
    parent = np.arange(ids.max() + 1)
    a, b = np.concatenate([ids[:, 0], ids[:, 0]]), np.concatenate([ids[:, 1], ids[:, 2]])
    while True:
        ra, rb = parent[a], parent[b]
        differ = ra != rb
        if not differ.any():
            return parent[ids[:, 0]]
        np.minimum.at(parent, np.maximum(ra, rb)[differ], np.minimum(ra, rb)[differ])
        while not np.array_equal(grand := parent[parent], parent):
            parent = grand


def _closed_labels(ids: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """The labels of the closed components: every edge of theirs is shared by an even number of
    their triangles (so that a ray's crossings tell inside from outside)."""
    edges = np.sort(np.concatenate([ids[:, [0, 1]], ids[:, [1, 2]], ids[:, [2, 0]]]), axis=1)
    keys = edges[:, 0] * (ids.max() + 1) + edges[:, 1]
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    open_labels = np.tile(labels, 3)[(counts % 2 == 1)[inverse]]
    return np.setdiff1d(np.nonzero(np.bincount(labels) >= 4)[0], open_labels)


def _inside(tris: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(p,) bool: whether each point lies inside the closed surface tris (k, 3, 3): an odd number
    of crossings of a ray from it, by majority over three directions. Per ray, only triangles
    whose projection along it has a bounding box around the point are intersected exactly
    (Moller-Trumbore); they are found among the boxes sorted by their low end in one projected
    coordinate, within the widest box's width below the point (a few per point on fine meshes)."""
    votes = np.zeros(len(points), dtype=np.int64)
    for d in _RAY_DIRECTIONS:
        across = np.linalg.svd(d[None])[2][1:]           # (2, 3): an orthonormal basis of d's plane
        flat = tris @ across.T                            # (k, 3, 2)
        order = np.argsort(flat[:, :, 0].min(axis=1))
        sorted_tris, flat = tris[order], flat[order]
        lo, hi = flat.min(axis=1), flat.max(axis=1)
        width = float((hi[:, 0] - lo[:, 0]).max())
        for i, (point, spot) in enumerate(zip(points, points @ across.T)):
            first, last = np.searchsorted(lo[:, 0], [spot[0] - width, spot[0]], side="right")
            box_lo, box_hi = lo[first:last], hi[first:last]
            near = first + np.flatnonzero((box_hi[:, 0] >= spot[0]) & (box_lo[:, 1] <= spot[1])
                                          & (box_hi[:, 1] >= spot[1]))
            v0 = sorted_tris[near, 0]
            e1, e2 = sorted_tris[near, 1] - v0, sorted_tris[near, 2] - v0
            pvec = np.cross(d, e2)
            det = (e1 * pvec).sum(axis=1)
            inv = np.divide(1.0, det, out=np.zeros_like(det), where=det != 0)
            s = point - v0
            q = np.cross(s, e1)
            u, v, t = (s * pvec).sum(axis=1) * inv, (q @ d) * inv, (q * e2).sum(axis=1) * inv
            votes[i] += int(((det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)).sum()) % 2
    return votes >= 2


def _closed_mesh_separates(scene: Scene, tris: np.ndarray, tol: float) -> str | None:
    """Whether for every emitter some closed mesh holds exactly one of it and the camera; each
    emitter is tested at a point tol in front of its centroid, where its light starts (with more
    than EMITTER_SAMPLE emitters, an even sample of them stands for all)."""
    ids = _weld(tris, tol)
    keep = ids[:, 0] >= 0
    ids, solid = ids[keep], tris[keep]
    if len(ids) == 0:
        return None
    labels = _components(ids)
    emitters = tris[scene.emitter_mask]
    sample = np.linspace(0, len(emitters) - 1, min(len(emitters), EMITTER_SAMPLE)).astype(int)
    emitters = emitters[sample]
    camera = np.asarray(scene.camera.position, dtype=np.float64)
    points = np.vstack([camera, emitters.mean(axis=1) + tol * _unit_normals(emitters)])
    order = np.argsort(labels, kind="stable")              # the components as runs of triangles
    runs = np.flatnonzero(np.r_[True, labels[order][1:] != labels[order][:-1], True])
    corners = solid[order]
    lows = np.minimum.reduceat(corners.min(axis=1), runs[:-1])
    highs = np.maximum.reduceat(corners.max(axis=1), runs[:-1])
    closed = np.isin(labels[order][runs[:-1]], _closed_labels(ids, labels))
    separated = np.zeros(len(points) - 1, dtype=bool)
    camera_box = sealing = None
    for k in np.flatnonzero(closed):
        lo, hi = lows[k], highs[k]
        near = np.flatnonzero(((points >= lo) & (points <= hi)).all(axis=1))
        if len(near) == 0:
            continue
        mesh = corners[runs[k]:runs[k + 1]]
        inside = np.zeros(len(points), dtype=bool)
        inside[near] = _inside(mesh, points[near])
        cut = inside[1:] != inside[0]
        separated |= cut
        where = f"{len(mesh)} triangles within {_fmt(lo)} .. {_fmt(hi)}"
        if inside[0] and not inside[1:].any():
            camera_box = camera_box or where
        elif cut.any() and not inside[0]:
            sealing = sealing or where
        if separated.all():
            break
    if not separated.all():
        return None
    if camera_box:
        return (f"the camera at {_fmt(camera)} is inside a closed mesh that holds no emitter "
                f"({camera_box})")
    if sealing:
        return (f"every emitter is sealed inside a closed mesh that the camera is outside of "
                f"({sealing})")
    return "closed meshes separate the camera from every emitter"
