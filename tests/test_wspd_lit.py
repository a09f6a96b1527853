"""wspd-lit: the lit tree's invariants, its error bound as a bound (against exact sums and a numpy
reference written from the formula), cuts that partition the VPLs, limits and degenerate sets."""
import numpy as np
import pytest

from conftest import SCENES
from scenes_util import open_floor_with_vpls, random_shading_points
from wspd_cl.base.settings import RenderSettings
from wspd_cl.base.arrays import CONE_MARGIN, LUMINANCE, padded4
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.tracing.packed_scene import upload_scene
from wspd_cl.structures.wspd_lit_tree import TOP_CUT, build_lit_tree, normal_buckets
from wspd_cl.methods import make_method
from wspd_cl.structures.wspd_lit_tree import lit_tree_arrays
from wspd_cl.methods.wspd_lit import WspdLit
from wspd_cl.pipeline.render import render
from wspd_cl.scene.loader import load_scene
from wspd_cl.tracing.vpls import VPLs, generate_vpls


def scene_vpls(dev, name, n, seed=0):
    scene = load_scene(SCENES / f"{name}.toml")
    bvh = build_bvh(scene.triangles)
    vpls, _ = generate_vpls(upload_scene(dev, scene, bvh),
                            RenderSettings(vpl_count=n, max_bounces=scene.settings.max_bounces,
                                           seed=seed))
    return scene, bvh, vpls


def vpl_set(dev, kind):
    """(scene, bvh, VPLs): the Cornell box's VPLs, or a stress scene's own, or a two-sided slab
    (pairs of VPLs at one point with opposite normals) made from the Cornell box's."""
    name = {"cornell": "cornell_box", "two-sided slab": "cornell_box",
            "lamp_city": "lamp_city"}.get(kind, f"stress/{kind}")
    scene, bvh, vpls = scene_vpls(dev, name, 3000)
    if kind == "two-sided slab":
        vpls.normal[1::2, :3] = -vpls.normal[0::2, :3]
        vpls.position[1::2] = vpls.position[0::2]
    return scene, bvh, vpls


def arrays64(vpls):
    return (a[:, :3].astype(np.float64) for a in (vpls.position, vpls.normal, vpls.intensity))


def check_lit_tree(pos, nrm, inten, tree, rtol=1e-9):
    """Every structural invariant of a LitTree over the given VPLs (rtol: of the intensity
    sums; float32 builds: see test_device_lighttree.py)."""
    n, m = len(pos), len(tree)
    assert m == 2 * n - 1 and tree.skip[0] == m
    assert np.array_equal(np.sort(tree.vpl_order), np.arange(n))
    leaf = tree.is_leaf
    assert leaf.sum() == n and (tree.skip[leaf] == np.flatnonzero(leaf) + 1).all()
    x = np.flatnonzero(~leaf)
    left, right = x + 1, tree.skip[x + 1]
    assert (tree.start[left] == tree.start[x]).all() and (tree.end[left] == tree.start[right]).all()
    assert (tree.end[right] == tree.end[x]).all() and (tree.skip[right] == tree.skip[x]).all()
    sp, sn, si = pos[tree.vpl_order], nrm[tree.vpl_order], inten[tree.vpl_order]
    for k in range(m):
        s, e = tree.start[k], tree.end[k]
        np.testing.assert_array_equal(tree.lo[k], sp[s:e].min(0))
        np.testing.assert_array_equal(tree.hi[k], sp[s:e].max(0))
        np.testing.assert_allclose(tree.intensity[k], si[s:e].sum(0), rtol=rtol, atol=1e-12)
        assert s <= tree.rep[k] < e
        if tree.cone_angle[k] < np.pi:        # the cone holds every normal, to within a quarter
            unit = sn[s:e] / np.linalg.norm(sn[s:e], axis=1, keepdims=True)   # of CONE_MARGIN
            cos = np.clip(unit @ tree.cone_axis[k], -1, 1)                     # (float32 normals)
            assert (np.arccos(cos) <= tree.cone_angle[k] + CONE_MARGIN / 4).all(), k
        one_point = (sp[s:e] == sp[s]).all() and (sn[s:e] == sn[s]).all()
        assert tree.exact[k] == one_point, k
    # a node's representative is one of its children's
    assert ((tree.rep[x] == tree.rep[left]) | (tree.rep[x] == tree.rep[right])).all()
    # normals separated first: only the join of the buckets mixes them
    present = len(np.unique(normal_buckets(nrm)))
    assert (tree.bucket < 0).sum() == present - 1
    assert (tree.bucket[leaf] == normal_buckets(sn)).all()
    # the coarse cut partitions the VPLs
    top = tree.top
    assert 1 <= len(top) <= TOP_CUT
    assert tree.start[top[0]] == 0 and tree.end[top[-1]] == n
    assert (tree.start[top[1:]] == tree.end[top[:-1]]).all()


@pytest.mark.parametrize("kind", ["cornell", "two-sided slab", "coincident_vpls", "coplanar_vpls",
                                  "colinear_vpls", "extreme_intensities"])
def test_lit_tree_invariants(dev, kind):
    _, _, vpls = vpl_set(dev, kind)
    pos, nrm, inten = arrays64(vpls)
    check_lit_tree(pos, nrm, inten, build_lit_tree(pos, inten, nrm, seed=1))


def test_lit_tree_of_one_and_two_vpls_and_representative_odds():
    pos, nrm = np.array([[0.0, 0, 0]]), np.array([[0.0, 1, 0]])
    tree = build_lit_tree(pos, np.ones((1, 3)), nrm)
    assert len(tree) == 1 and tree.exact[0] and list(tree.top) == [0]
    # two VPLs of luminance 1 and 3: the root's representative is the brighter 3 times in 4
    pos2, nrm2 = np.array([[0.0, 0, 0], [1.0, 0, 0]]), np.tile([[0.0, 1, 0]], (2, 1))
    inten2 = np.array([[1.0, 1, 1], [3.0, 3, 3]])
    picks = [build_lit_tree(pos2, inten2, nrm2, seed=s) for s in range(400)]
    bright = np.mean([t.vpl_order[t.rep[0]] == 1 for t in picks])
    assert abs(bright - 0.75) < 0.08           # 4 standard deviations of 400 draws


def lit_bound_reference(q, n, albedo, lo, hi, axis, half_angle, intensity, dmin2):
    """E_ub = (rho / pi) I_B cos_ub(receiver, box) cos_ub(emitter cone, box) / max(d_min^2,
    d_clamp^2) in luminance, written from the formula (float64): the receiver cosine from the
    box's 8 corners in q's tangent frame (and z_max / d_min), the emitter cosine from the angles
    (acos, asin) with the cone widened by CONE_MARGIN; inf where the box holds q. (The kernel
    takes the corners' interval from the centre and half-extent, the cosines of angle sums
    without inverse trigonometry.)"""
    if (q >= lo).all() and (q <= hi).all():
        return np.inf
    sign = 1.0 if n[2] >= 0 else -1.0          # the tangent frame of Duff et al. 2017, as the
    a = -1.0 / (sign + n[2])                    # kernels' (the bound depends on the frame)
    c = n[0] * n[1] * a
    t = np.array([1 + sign * n[0] * n[0] * a, sign * c, -sign * n[0]])
    b = np.array([c, sign + n[1] * n[1] * a, -n[1]])
    corners = np.array([[hi[0] if k & 1 else lo[0], hi[1] if k & 2 else lo[1],
                         hi[2] if k & 4 else lo[2]] for k in range(8)]) - q
    local = corners @ np.stack([t, b, n], axis=1)
    mn, mx = local.min(0), local.max(0)
    z = mx[2]
    if z <= 0:
        return 0.0
    near = [0.0 if mn[k] <= 0 <= mx[k] else min(abs(mn[k]), abs(mx[k])) for k in (0, 1)]
    cos_p = z / np.sqrt(near[0] ** 2 + near[1] ** 2 + z ** 2)
    gap = np.maximum(np.maximum(lo - q, q - hi), 0)
    d = np.linalg.norm(gap)
    if d > 0:
        cos_p = min(cos_p, z / d)
    cos_x = 1.0
    w = q - (lo + hi) / 2
    dist, r = np.linalg.norm(w), np.linalg.norm(hi - lo) / 2
    if half_angle < np.pi and dist > r:
        gamma = np.arccos(np.clip(axis @ w / dist, -1, 1))
        angle = gamma - min(half_angle + CONE_MARGIN, np.pi) - np.arcsin(r / dist)
        cos_x = 0.0 if angle >= np.pi / 2 else (np.cos(angle) if angle > 0 else 1.0)
    return float((albedo * intensity) @ LUMINANCE / np.pi * cos_p * cos_x / max(d * d, dmin2))


@pytest.mark.parametrize("kind", ["cornell", "two-sided slab", "lamp_city", "thin_occluder",
                                  "coplanar_vpls"])
def test_bound_is_a_bound_and_matches_the_formula(dev, kind):
    """For random (point, normal, albedo, node): the exact unoccluded contribution of the node's
    VPLs never exceeds the kernel's bound (relative float tolerance 1e-4), and the kernel's bound
    is the formula's (numpy, float64; tolerances below), infinite (the box holds the point) and 0
    (cannot reach it) in the same cases, so the acceptance decisions agree."""
    scene, _, vpls = vpl_set(dev, kind)
    pos, nrm, inten = arrays64(vpls)
    tree = build_lit_tree(pos, inten, nrm)
    rng = np.random.default_rng(7)
    k = 2000
    points, normals = random_shading_points(scene, k, rng)
    albedo = rng.random((k, 3))
    size = tree.end - tree.start
    nodes = rng.choice(np.flatnonzero(~tree.exact & (size <= 400)), k)
    nodes[:100] = 0                                      # the root, and large clusters
    nodes[100:300] = rng.choice(np.flatnonzero(size > 400), 200)
    dmin2 = (0.01 * scene.diagonal) ** 2
    out = dev.array(np.float32, k)
    kernel = dev.programs.kernel("wspd_lit.cl", "node_bounds")
    kernel(dev.queue, (k,), points=dev.upload(padded4(points)),
           normals=dev.upload(padded4(normals)), albedos=dev.upload(padded4(albedo)),
           node_ids=dev.upload(nodes.astype(np.int32)), n=k,
           lit_nodes=dev.upload(lit_tree_arrays(tree)["lit_nodes"]), dmin2=dmin2, out=out)
    bound = dev.read(out).astype(np.float64)
    sp, sn, si = pos[tree.vpl_order], nrm[tree.vpl_order], inten[tree.vpl_order]
    tight = zero = 0
    refs = []
    for i in range(k):
        x = nodes[i]
        s, e = tree.start[x], tree.end[x]
        w = sp[s:e] - points[i]
        d2 = (w * w).sum(1)
        d = np.sqrt(d2)
        cos_p = np.maximum(w @ normals[i] / d, 0)
        cos_x = np.maximum(-(w * sn[s:e]).sum(1) / d, 0)
        exact = ((si[s:e] * albedo[i]) @ LUMINANCE * cos_p * cos_x / np.maximum(d2, dmin2)).sum() / np.pi
        assert exact <= bound[i] * (1 + 1e-4) + 1e-30, (i, exact, bound[i])
        ref = lit_bound_reference(points[i], normals[i], albedo[i], tree.lo[x], tree.hi[x],
                                  tree.cone_axis[x], tree.cone_angle[x], tree.intensity[x], dmin2)
        refs.append(ref)
        tight += np.isfinite(bound[i]) and exact > 0.1 * bound[i]
        zero += bound[i] == 0
    assert tight > 0.02 * k and zero > 0.02 * k     # not vacuous: close to the truth, and zeros
    refs = np.array(refs)
    assert (np.isinf(refs) == np.isinf(bound)).all() and ((refs == 0) == (bound == 0)).mean() > 0.999
    finite = np.isfinite(refs) & (refs > 0)
    rel = np.abs(bound[finite] - refs[finite]) / refs[finite]
    # float32 against float64: measured medians 1e-5 - 4e-5, p99 3e-4 - 4e-3; the kernel is at
    # most 0.9 % tighter than the formula (PoCL, lamp_city; and still above the exact sums, as
    # asserted above) and looser in a few far cases on lamp_city, by up to 0.3 (refining there
    # is the safe side)
    assert np.median(rel) < 1e-4 and np.percentile(rel, 99) < 1e-2
    assert (bound[finite] >= refs[finite] * (1 - 2e-2)).all()
    thresholds = refs[finite] * np.exp(rng.uniform(-1, 1, finite.sum()))   # decisions agree
    assert ((bound[finite] <= thresholds) == (refs[finite] <= thresholds)).mean() > 0.99


def _render(dev, scene, bvh, vpls, method, res=(24, 24), clamp=0.01):
    return render(scene, dev, method,
                  RenderSettings(vpl_count=len(vpls), max_bounces=2, clamp=clamp, seed=0,
                                 resolution=res),
                  vpls=vpls, bvh=bvh)


@pytest.mark.parametrize("kind", ["cornell", "two-sided slab"])
def test_cuts_partition_drop_only_the_unreachable_and_never_hold_the_point(dev, kind):
    scene, bvh, vpls = vpl_set(dev, kind)
    method = WspdLit(error=0.02, record_cuts=3000)
    r = _render(dev, scene, bvh, vpls, method, (20, 20))
    tree, d = r.structure.tree, r.diagnostics
    from wspd_cl.tracing.gbuffer import primary_gbuffer
    g = primary_gbuffer(upload_scene(dev, scene, bvh), RenderSettings(resolution=(20, 20)))
    pos, nrm, inten = arrays64(vpls)
    sp, sn = pos[tree.vpl_order], nrm[tree.vpl_order]
    checked = dropped = 0
    for i in np.flatnonzero(g.hit):
        cut = d["cut_nodes"][i][:d["cut_entries"][i]]
        assert d["cut_entries"][i] <= 3000
        nodes = np.where(cut >= 0, cut, -cut - 1)
        s, e = np.sort(tree.start[nodes]), np.sort(tree.end[nodes])
        assert s[0] == 0 and e[-1] == len(vpls) and (s[1:] == e[:-1]).all()
        assert (cut >= 0).sum() == r.clusters.ravel()[i]
        q, n = g.pos[i, :3].astype(np.float64), g.normal[i, :3].astype(np.float64)
        acc = nodes[(cut >= 0) & ~tree.exact[nodes]]
        inside = ((tree.lo[acc] <= q) & (q <= tree.hi[acc])).all(axis=1)
        assert not inside.any()
        for x in nodes[cut < 0]:              # a dropped node cannot light the point
            w = sp[tree.start[x]:tree.end[x]] - q
            facing = (w @ n > 1e-6 * np.linalg.norm(w, axis=1)) & \
                     (-(w * sn[tree.start[x]:tree.end[x]]).sum(1) > 1e-6 * np.linalg.norm(w, axis=1))
            assert not facing.any()
            dropped += 1
        checked += 1
    assert checked > 0.8 * g.hit.size and dropped > 0


def test_error_is_bounded_without_occluders(dev):
    """With visibility 1 everywhere, a pixel's error is at most the sum of its cut's bounds."""
    scene, vpls = open_floor_with_vpls()
    n = len(vpls)
    bvh = build_bvh(scene.triangles)
    ref = _render(dev, scene, bvh, vpls, make_method("brute"), (32, 32))
    r = _render(dev, scene, bvh, vpls, make_method("wspd-lit", error=0.02), (32, 32))
    lum_ref, lum = (ref.image @ LUMINANCE).ravel(), (r.image @ LUMINANCE).ravel()
    bound = r.diagnostics["pixel_bounds"].astype(np.float64)
    assert (lum_ref > 0).mean() > 0.9
    assert (np.abs(lum - lum_ref) <= bound * (1 + 1e-4) + 1e-6 * lum_ref).all()
    assert (bound > 0).mean() > 0.9 and r.stats["clusters_per_pixel"]["mean"] < n / 4
    rel = np.abs(lum - lum_ref)[lum_ref > 0] / lum_ref[lum_ref > 0]
    assert np.median(rel) < 0.02
    est = r.diagnostics["estimate"][lum_ref > 0] / lum_ref[lum_ref > 0]
    assert 0.5 < np.median(est) < 2                   # the estimate is of the pixel's value


def test_zero_error_is_brute_force(dev):
    scene, bvh, vpls = scene_vpls(dev, "cornell_box", 500)
    ref = _render(dev, scene, bvh, vpls, make_method("brute"))
    r = _render(dev, scene, bvh, vpls, make_method("wspd-lit", error=0.0))
    np.testing.assert_allclose(r.image, ref.image, rtol=1e-4, atol=1e-6 * ref.image.max())
    assert (r.clusters <= ref.clusters).all()         # every VPL that can light the point, once


@pytest.mark.parametrize("case", ["one vpl", "coincident", "opposite normals at one point"])
def test_degenerate_vpl_sets_are_exact(dev, case):
    scene, bvh, vpls = scene_vpls(dev, "cornell_box", 200)
    if case == "one vpl":
        vpls = VPLs(vpls.position[:1], vpls.normal[:1], vpls.intensity[:1], 1, 0, 0)
    elif case == "coincident":       # 200 VPLs at one point with one normal
        vpls.position[:, :3] = vpls.position[0, :3]
        vpls.normal[:, :3] = vpls.normal[0, :3]
    else:                            # at one point, half facing down, half up
        vpls.position[:, :3] = [278.0, 300.0, 279.0]
        vpls.normal[:, :3] = [0.0, -1.0, 0.0]
        vpls.normal[1::2, :3] = [0.0, 1.0, 0.0]
    ref = _render(dev, scene, bvh, vpls, make_method("brute"), (16, 16))
    r = _render(dev, scene, bvh, vpls, make_method("wspd-lit"), (16, 16))
    np.testing.assert_allclose(r.image, ref.image, rtol=1e-4, atol=1e-6 * ref.image.max())
    assert r.stats["clusters_per_pixel"]["max"] <= (1 if case != "opposite normals at one point" else 2)
    assert ref.image.max() > 0


def test_a_given_estimate_replaces_the_coarse_cut(dev):
    """given_estimate (e.g. brute force's) is every pixel's estimate: a larger one accepts
    coarser clusters, and the kernel reports the estimate it used."""
    scene, bvh, vpls = scene_vpls(dev, "cornell_box", 2000)
    ref = _render(dev, scene, bvh, vpls, make_method("brute"), (16, 16))
    lum = (ref.image @ LUMINANCE).ravel().astype(np.float32)
    exact = _render(dev, scene, bvh, vpls, WspdLit(given_estimate=lum), (16, 16))
    np.testing.assert_array_equal(exact.diagnostics["estimate"], lum)
    double = _render(dev, scene, bvh, vpls, WspdLit(given_estimate=2 * lum), (16, 16))
    assert (double.clusters <= exact.clusters).all() and double.clusters.sum() < exact.clusters.sum()
    coarse = _render(dev, scene, bvh, vpls, WspdLit(), (16, 16))
    hit = lum > 0
    ratio = coarse.diagnostics["estimate"][hit] / lum[hit]
    assert 0.7 < np.median(ratio) < 1.3         # the coarse cut estimates the pixel
