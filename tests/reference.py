"""Independent numpy (float64) references for the kernels: ray casting and VPL shading."""
import numpy as np


def ray_triangle_t(origins, dirs, triangles):
    """(R, T) hit distances of R rays against T triangles (inf on a miss), Moller-Trumbore in
    float64. origins, dirs: (R, 3); triangles: (T, 3, 3)."""
    o = np.asarray(origins, np.float64)[:, None, :]
    d = np.asarray(dirs, np.float64)[:, None, :]
    tri = np.asarray(triangles, np.float64)
    v0, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    p = np.cross(d, e2[None])
    det = np.einsum("rtk,tk->rt", p, e1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = o - v0[None]
        u = np.einsum("rtk,rtk->rt", s, p) * inv
        q = np.cross(s, e1[None])
        v = np.einsum("rtk,rtk->rt", np.broadcast_to(d, q.shape), q) * inv
        t = np.einsum("tk,rtk->rt", e2, q) * inv
    ok = (det != 0) & (u >= 0) & (u <= 1) & (v >= 0) & (u + v <= 1) & (t > 0)
    return np.where(ok, t, np.inf)


def closest_hits(origins, dirs, triangles, chunk=512):
    """(hit triangle or -1, t) per ray."""
    hits, ts = [], []
    for i in range(0, len(origins), chunk):
        t = ray_triangle_t(origins[i:i + chunk], dirs[i:i + chunk], triangles)
        k = np.argmin(t, axis=1)
        tk = t[np.arange(len(k)), k]
        hits.append(np.where(np.isfinite(tk), k, -1))
        ts.append(tk)
    return np.concatenate(hits), np.concatenate(ts)


def segment_occluded(origins, targets, triangles, eps, chunk=512):
    """True where a triangle crosses origin -> target for t in (eps, |target - origin| - eps)."""
    w = np.asarray(targets, np.float64) - origins
    length = np.linalg.norm(w, axis=1)
    d = w / np.maximum(length, 1e-300)[:, None]
    out = []
    for i in range(0, len(origins), chunk):
        t = ray_triangle_t(origins[i:i + chunk], d[i:i + chunk], triangles)
        L = length[i:i + chunk, None]
        out.append(((t > eps) & (t < L - eps)).any(axis=1))
    return np.concatenate(out)


def shade_brute(pos, normal, albedo, emission, hit, vpl_pos, vpl_normal, vpl_intensity,
                triangles, dmin2, eps, occlusion=True):
    """(P, 3) radiance: emission + sum over VPLs of V * rho/pi * I * cos_p * cos_x / max(d^2, dmin2),
    visibility tested between the points lifted by eps along their normals (V = 1 without
    occlusion)."""
    out = np.asarray(emission, np.float64).copy()
    for i in np.flatnonzero(hit):
        w = vpl_pos - pos[i]
        d2 = (w * w).sum(axis=1)
        d = np.sqrt(d2)
        cos_p = (w @ normal[i]) / d
        cos_x = -(w * vpl_normal).sum(axis=1) / d
        lit = (cos_p > 0) & (cos_x > 0)
        if not lit.any():
            continue
        o = pos[i] + eps * normal[i]
        tgt = vpl_pos[lit] + eps * vpl_normal[lit]
        seg = tgt - o
        L = np.linalg.norm(seg, axis=1)
        t = ray_triangle_t(np.broadcast_to(o, seg.shape), seg / L[:, None], triangles)
        vis = ~((t > 0) & (t < (L - eps)[:, None])).any(axis=1) | (not occlusion)
        g = (cos_p[lit] * cos_x[lit] / np.maximum(d2[lit], dmin2))[:, None]
        out[i] += (albedo[i] / np.pi * vpl_intensity[lit] * g * vis[:, None]).sum(axis=0)
    return out


def point_triangle_distance(points, triangles):
    """(P, T) distances from points (P, 3) to triangles (T, 3, 3), float64."""
    p = np.asarray(points, np.float64)[:, None, :]
    tri = np.asarray(triangles, np.float64)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    h = np.einsum("ptk,tk->pt", p - a, n)
    proj = p - h[..., None] * n
    inside = np.ones(h.shape, bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ptk,tk->pt", np.cross(v - u, proj - u), n) >= 0

    def seg(u, v):
        d = v - u
        s = np.clip(np.einsum("ptk,tk->pt", p - u, d) / (d * d).sum(1), 0, 1)
        return np.linalg.norm(p - (u + s[..., None] * d), axis=2)

    edge = np.minimum(np.minimum(seg(a, b), seg(b, c)), seg(c, a))
    return np.where(inside, np.abs(h), edge)


def octree_query(arrays, q, eps, cut=False):
    """The cluster nodes of the WSPD query (or the octree cut) for one point q, in plain Python
    over the kernels' arrays (wspd_cl.structures.octree_arrays.octree_arrays), float32 like the kernels."""
    ball, link = arrays["ball"], arrays["link"]
    poff, partners = arrays["partner_offsets"], arrays["partners"]
    q = np.asarray(q, np.float32)
    eps = np.float32(eps)

    def dist(a, b):
        return np.float32(np.sqrt(np.sum((a - b) ** 2, dtype=np.float32)))

    def leaf(x):
        return link[x, 1] == x + 1

    out = []

    def refine(root):
        x, end = root, link[root, 1]
        while x < end:
            c, r = ball[x, :3], ball[x, 3]
            if leaf(x) or np.float32(2) * r < eps * (dist(q, c) - r):
                out.append(x)
                x = link[x, 1]
            else:
                x += 1

    if cut:
        refine(0)
        return out
    x = 0
    while not leaf(x):                   # nearest child ball
        best, key = None, None
        c = x + 1
        while c < link[x, 1]:
            dc = dist(q, ball[c, :3])
            k = (max(dc - ball[c, 3], np.float32(0)), dc)
            if key is None or k < key:
                best, key = c, k
            c = link[c, 1]
        x = best
    out.append(x)
    a = x
    while a >= 0:                        # every partner tested against {q}, refined if need be
        for b in partners[poff[a]:poff[a + 1]]:
            refine(int(b))
        a = link[a, 0]
    return out
