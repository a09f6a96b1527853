"""wspd-tiles: the pixel tree's invariants, the pair bound as a bound for every pixel of a node,
final pairs that partition the VPLs for every pixel, limits (error 0 is brute force), shared
visibility on a shadow edge, and several devices sharing the tiles."""
import numpy as np
import pytest

from kernel_tour import tile_estimates
from scenes_util import box, make_scene, open_floor_with_vpls, quad
from test_wspd_lit import _render, arrays64, scene_vpls
from wspd_cl.base.settings import RenderSettings
from wspd_cl.base.arrays import CONE_MARGIN, LUMINANCE
from wspd_cl.tracing.packed_scene import upload_scene
from wspd_cl.tracing.gbuffer import primary_gbuffer
from wspd_cl.structures.wspd_lit_tree import lit_tree_arrays, normal_buckets
from wspd_cl.structures.light_trees_on_device import lit_tree_of
from wspd_cl.methods import make_method
from wspd_cl.methods.wspd_tiles import WspdTiles
from wspd_cl.structures.pixel_tree import (build_pixel_tree, pixel_tree_arrays, tile_groups,
                                tile_node_counts)
from wspd_cl.pipeline.render import render
from wspd_cl.scene.loader import Camera
from wspd_cl.tracing.vpls import VPLs


def gbuffer(dev, scene, bvh, res):
    return primary_gbuffer(upload_scene(dev, scene, bvh), RenderSettings(resolution=tuple(res)))


@pytest.mark.parametrize("tile", [1, 5, 8, 16])
def test_pixel_tree_invariants(dev, tile):
    scene, bvh, _ = scene_vpls(dev, "cornell_box", 10)
    w, h = 37, 29                                  # tiles cut by the image's edges
    g = gbuffer(dev, scene, bvh, (w, h))
    t = build_pixel_tree(g.pos, g.normal, g.albedo, w, h, tile)
    n = w * h
    assert np.array_equal(np.sort(t.order), np.arange(n))
    tiles_x = -(-w // tile)
    for k in range(t.n_tiles):                     # a tile's pixels: hits first, then misses
        px = t.order[t.tile_start[k]:t.tile_start[k + 1]]
        assert ((px // w // tile) * tiles_x + (px % w) // tile == k).all()
        hits = g.hit[px]
        assert hits.sum() == t.tile_hits[k] and hits[:t.tile_hits[k]].all()
        if t.tile_hits[k]:
            r = t.tile_root[k]
            assert t.start[r] == t.tile_start[k] and t.end[r] == t.tile_start[k] + t.tile_hits[k]
            assert t.skip[r] == r + 2 * t.tile_hits[k] - 1
    leaf = t.is_leaf
    assert leaf.sum() == g.hit.sum() and (t.skip[leaf] == np.flatnonzero(leaf) + 1).all()
    x = np.flatnonzero(~leaf)
    left, right = x + 1, t.skip[x + 1]
    assert (t.start[left] == t.start[x]).all() and (t.end[left] == t.start[right]).all()
    assert (t.end[right] == t.end[x]).all() and (t.skip[right] == t.skip[x]).all()
    p, nrm, alb = (a[t.order, :3].astype(np.float64) for a in (g.pos, g.normal, g.albedo))
    bucket = normal_buckets(nrm)
    for k in range(len(t)):
        s, e = t.start[k], t.end[k]
        np.testing.assert_array_equal(t.lo[k], p[s:e].min(0))
        np.testing.assert_array_equal(t.hi[k], p[s:e].max(0))
        np.testing.assert_array_equal(t.albedo[k], alb[s:e].max(0))
        unit = nrm[s:e] / np.linalg.norm(nrm[s:e], axis=1, keepdims=True)
        cos = np.clip(unit @ t.cone_axis[k], -1, 1)
        assert (np.arccos(cos) <= t.cone_angle[k] + CONE_MARGIN / 4).all(), k
        if k in x and len(np.unique(bucket[s:e])) > 1:       # buckets split first
            assert bucket[t.start[k + 1]:t.end[k + 1]].max() < bucket[t.start[t.skip[k + 1]]]


@pytest.mark.parametrize("tile", [1, 5, 8])
def test_the_pixel_trees_of_a_range_of_tiles_are_the_whole_images(dev, tile):
    """A launch builds the trees of its tiles only: each is the whole image's tree of that tile,
    bit for bit, its nodes and slots renumbered from the range's first tile; the tiles as pixel
    groups hold the same pixels."""
    scene, bvh, _ = scene_vpls(dev, "cornell_box", 10)
    w, h = 37, 29
    g = gbuffer(dev, scene, bvh, (w, h))
    whole = build_pixel_tree(g.pos, g.normal, g.albedo, w, h, tile)
    order, bounds = tile_groups(w, h, tile)
    node_base = np.r_[0, np.cumsum(tile_node_counts(g.hit, w, h, tile))]
    k = whole.n_tiles
    sky = np.flatnonzero(np.bincount(np.arange(w * h) // w // tile * -(-w // tile)
                                     + np.arange(w * h) % w // tile, weights=g.hit,
                                     minlength=k) == 0)
    ranges = [(0, k), (0, 1), (3, 7), (k - 2, 2)] + [(int(t), 1) for t in sky[:1]]
    for first, count in ranges:
        part = build_pixel_tree(g.pos, g.normal, g.albedo, w, h, tile, tiles=(first, count))
        s0, s1 = whole.tile_start[first], whole.tile_start[first + count]
        n0, n1 = node_base[first], node_base[first + count]
        np.testing.assert_array_equal(part.order, whole.order[s0:s1])
        np.testing.assert_array_equal(np.sort(part.order), np.sort(order[bounds[first]:bounds[first + count]]))
        np.testing.assert_array_equal(part.tile_start, whole.tile_start[first:first + count + 1] - s0)
        np.testing.assert_array_equal(part.tile_root, np.where(whole.tile_root[first:first + count] >= 0,
                                                               whole.tile_root[first:first + count] - n0, -1))
        for name in ("start", "end", "skip", "corners"):
            np.testing.assert_array_equal(getattr(part, name), getattr(whole, name)[n0:n1] - (
                n0 if name == "skip" else s0))
        for name in ("depth", "lo", "hi", "albedo", "cone_axis", "cone_angle"):
            np.testing.assert_array_equal(getattr(part, name), getattr(whole, name)[n0:n1])
    missed = g.pos.copy()                          # an image that sees nothing: no nodes at all
    missed[:, 3] = 0
    none = build_pixel_tree(missed, g.normal, g.albedo, w, h, tile, tiles=(0, k))
    assert len(none) == 0 and (none.tile_root == -1).all() and len(none.order) == w * h


def exact_unoccluded(q, n, albedo, vpl_pos, vpl_nrm, vpl_int, dmin2):
    """(k,) luminance of the unoccluded sum of the given VPLs at k receivers (numpy, float64)."""
    w = vpl_pos[None, :, :] - q[:, None, :]
    d2 = (w ** 2).sum(-1)
    d = np.sqrt(d2)
    cos_p = np.maximum((w * n[:, None, :]).sum(-1) / d, 0)
    cos_x = np.maximum(-(w * vpl_nrm[None]).sum(-1) / d, 0)
    g = cos_p * cos_x / np.maximum(d2, dmin2) / np.pi
    return (albedo * (g @ vpl_int)) @ LUMINANCE


def lit_and_pixel_trees(dev, kind):
    """(scene, bvh, vpls, G-buffer, method built on them) for the bound and partition tests."""
    if kind == "open floor":
        scene, vpls = open_floor_with_vpls(2000)
        from wspd_cl.structures.bvh import build_bvh
        bvh = build_bvh(scene.triangles)
    else:
        scene, bvh, vpls = scene_vpls(dev, kind, 3000)
    return scene, bvh, vpls


@pytest.mark.parametrize("kind", ["cornell_box", "lamp_city", "open floor"])
def test_pair_bound_holds_for_every_pixel_of_the_node(dev, kind):
    scene, bvh, vpls = lit_and_pixel_trees(dev, kind)
    res = (24, 24)
    g = gbuffer(dev, scene, bvh, res)
    pt = build_pixel_tree(g.pos, g.normal, g.albedo, *res, WspdTiles().tile)
    lt = WspdTiles().build(vpls, dev).tree
    rng = np.random.default_rng(3)
    k = 3000
    pairs = np.c_[rng.integers(0, len(pt), k), rng.integers(0, len(lt), k)].astype(np.int32)
    dmin2 = (0.01 * float(np.linalg.norm(scene.bounds[1] - scene.bounds[0]))) ** 2
    out = np.empty(k, np.float32)
    kernel = dev.programs.kernel("wspd_tiles.cl", "tile_pair_bounds")
    pix = dev.upload(pixel_tree_arrays(pt)["pix_nodes"])
    lit = dev.upload(lit_tree_arrays(lt)["lit_nodes"])
    buf = dev.array(np.float32, k)
    kernel(dev.queue, (k,), pairs=dev.upload(pairs), n=k, pix_nodes=pix, lit_nodes=lit,
           dmin2=dmin2, out=buf).wait()
    out = dev.read(buf).astype(np.float64)
    pos, nrm, inten = arrays64(vpls)
    sp, sn, si = (a[lt.vpl_order] for a in (pos, nrm, inten))
    q, qn, qa = (a[pt.order, :3].astype(np.float64) for a in (g.pos, g.normal, g.albedo))
    zero = finite = 0
    for (p, x), bound in zip(pairs, out):
        s, e = pt.start[p], pt.end[p]
        exact = exact_unoccluded(q[s:e], qn[s:e], qa[s:e], sp[lt.start[x]:lt.end[x]],
                                 sn[lt.start[x]:lt.end[x]], si[lt.start[x]:lt.end[x]], dmin2)
        assert (exact <= bound * (1 + 1e-4) + 1e-30).all(), (p, x, exact.max(), bound)
        zero += bound == 0
        finite += np.isfinite(bound)
    assert zero > 0.05 * k and finite > 0.5 * k        # both kinds of decision are exercised


def test_the_gather_points_of_a_pixel_share_its_u(dev):
    """At spp > 1, U (pass 1's unoccluded estimate) is evaluated once per pixel: a pixel's first
    gather point in slot order evaluates it, and its others whose normal is within a cosine of
    0.95 of that one's take its value; the rest evaluate their own. The kernel's U per slot
    against that rule applied in numpy to its per-gather-point U (cols = rows = 1), on two
    tiles of the Cornell box's gather points at spp 4 (8 x 16 each) in a shuffled slot order."""
    scene, bvh, vpls = scene_vpls(dev, "cornell_box", 3000)
    w, h, spp, cols, rows = 8, 8, 4, 2, 2              # tiles of at most 16 x 16 points
    g = primary_gbuffer(upload_scene(dev, scene, bvh),
                        RenderSettings(resolution=(w, h), spp=spp, seed=0))
    gw = g.width
    assert (gw, g.height) == (w * cols, h * rows)
    hit = np.flatnonzero(g.hit)
    rng = np.random.default_rng(5)
    gx = hit % gw                                        # two tiles: left and right half
    tiles_px = [rng.permutation(hit[gx < gw // 2]), rng.permutation(hit[gx >= gw // 2])]
    order = np.concatenate(tiles_px).astype(np.int32)
    first = np.cumsum([0] + [len(t) for t in tiles_px])[:-1]
    tiles = np.array([[0, f, len(t), len(t)] for f, t in zip(first, tiles_px)], np.int32)
    _, arrays, _ = lit_tree_of(vpls, 0, None)
    dmin2 = (0.01 * float(np.linalg.norm(scene.bounds[1] - scene.bounds[0]))) ** 2
    own, shared = (tile_estimates(dev, arrays, g, order, tiles, c, r, dmin2)
                   for c, r in ((1, 1), (cols, rows)))
    normal = g.normal[order, :3].astype(np.float64)
    expect = own.copy()
    reused = apart = 0
    for f, t in zip(first, tiles_px):
        owner = {}
        for i in range(f, f + len(t)):
            key = (order[i] % gw // cols, order[i] // gw // rows)
            o = owner.setdefault(key, i)
            if o != i and normal[i] @ normal[o] >= 0.95 - 1e-6:
                expect[i] = own[o]
                reused += 1
            apart += o != i and normal[i] @ normal[o] < 0.95 - 1e-6
    assert (shared == expect).all(), np.flatnonzero(shared != expect)
    assert reused > 0.5 * len(order) and apart > 0 and (own > 0).mean() > 0.5
    assert not (own == expect).all()                      # the rule changes some values


@pytest.mark.parametrize("kind,corrections", [("cornell_box", 0), ("open floor", 0),
                                              ("cornell_box", 8)])
def test_final_pairs_partition_the_vpls_for_every_pixel(dev, kind, corrections):
    """With corrections (enough for every tile to settle), also Lightcuts' rule: every accepted
    pair's bound is within 1.25 x error x the final value of every pixel of its node."""
    scene, bvh, vpls = lit_and_pixel_trees(dev, kind)
    res = (24, 24)
    method = WspdTiles(error=0.02, record_pairs=20000, corrections=corrections)
    r = render(scene, dev, method,
               RenderSettings(vpl_count=len(vpls), max_bounces=2, clamp=0.01, seed=0,
                              resolution=res),
               vpls=vpls, bvh=bvh, ray_budget=5000)      # several launches
    g = gbuffer(dev, scene, bvh, res)
    pt = build_pixel_tree(g.pos, g.normal, g.albedo, *res, method.tile)   # the whole image's
    lt, d = r.structure.tree, r.diagnostics
    assert (d["pair_count"] <= 20000).all() and d["pair_count"].sum() > 0
    estimate = d["estimate"].astype(np.float64)
    value = ((r.image.astype(np.float64) - g.emission[:, :3].reshape(r.image.shape))
             @ LUMINANCE).ravel()                    # the light the VPLs gave each pixel
    pos, nrm, inten = arrays64(vpls)
    sp, sn, si = (a[lt.vpl_order] for a in (pos, nrm, inten))
    q, qn, qa = (a[:, :3].astype(np.float64) for a in (g.pos, g.normal, g.albedo))
    dmin2 = (0.01 * float(np.linalg.norm(scene.bounds[1] - scene.bounds[0]))) ** 2
    covered = {i: [] for i in np.flatnonzero(g.hit)}
    received = np.zeros(len(q), np.int64)
    loose = 0
    for tile in range(pt.n_tiles):
        for p, x, accepted, bits in d["pairs"][tile][:d["pair_count"][tile]]:
            px = pt.order[pt.start[p]:pt.end[p]]
            for i in px:
                covered[i].append(x)
            received[px] += accepted
            if accepted and not lt.exact[x]:          # the bound holds, and is within tau(P)
                bound = np.float32(np.int32(bits).view(np.float32))
                exact = exact_unoccluded(q[px], qn[px], qa[px], sp[lt.start[x]:lt.end[x]],
                                         sn[lt.start[x]:lt.end[x]], si[lt.start[x]:lt.end[x]],
                                         dmin2)
                assert (exact <= bound * (1 + 1e-4)).all()
                lit = estimate[px] > 0                # pixels lit by nothing do not count
                assert not lit.any() or bound <= 0.02 * estimate[px][lit].min() * (1 + 1e-5)
                lit = value[px] > 1e-6 * value.max()
                if corrections and lit.any():
                    loose += bound > 1.25 * 0.02 * value[px][lit].min() * (1 + 1e-4)
                inside = ((lt.lo[x] <= q[px]) & (q[px] <= lt.hi[x])).all(axis=1)
                assert not inside.any()               # no pixel with lights whose box holds it
            elif not accepted:                        # dropped: no pixel can receive its light
                assert bits == 0
    for i, nodes in covered.items():
        nodes = np.array(nodes)
        s, e = np.sort(lt.start[nodes]), np.sort(lt.end[nodes])
        assert s[0] == 0 and e[-1] == len(vpls) and (s[1:] == e[:-1]).all(), i
    assert np.array_equal(received, r.clusters.ravel())
    assert loose == 0


@pytest.mark.parametrize("tile", [4, 8, 16])
def test_zero_error_without_shared_visibility_is_brute_force(dev, tile):
    scene, bvh, vpls = scene_vpls(dev, "cornell_box", 500)
    ref = _render(dev, scene, bvh, vpls, make_method("brute"))
    r = _render(dev, scene, bvh, vpls, make_method("wspd-tiles", error=0.0, tile=tile,
                                                   shared_visibility=False))
    np.testing.assert_allclose(r.image, ref.image, rtol=1e-4, atol=1e-6 * ref.image.max())
    assert (r.clusters <= ref.clusters).all()          # every VPL at most once (exact nodes)
    assert (r.rays >= ref.rays).all()                 # each that can light it traced (+ pass 1)


def floor_under_vpls(occluders, x_range, z_range, n_vpls=12, seed=1):
    """A floor seen from above (48x48), lit by n_vpls VPLs facing down at heights 1.2-1.6 over
    x_range x z_range, with grey occluders (triangle arrays) between: (scene, VPLs)."""
    rng = np.random.default_rng(seed)
    floor = quad([0, 0, 0], [1, 0, 0], [0, 0, 1], flip=True)               # normal +y
    lamp = quad([0, -1, 0], [0.01, 0, 0], [0, 0, 0.01])                   # below, unseen
    scene = make_scene([(floor, (0.7, 0.7, 0.7), (0, 0, 0)), (lamp, (0, 0, 0), (1, 1, 1)),
                        *[(o, (0.5, 0.5, 0.5), (0, 0, 0)) for o in occluders]],
                       Camera((0, 2.2, 0.01), (0, 0, 0), fov=40.0), resolution=(48, 48))
    pos = np.c_[rng.uniform(*x_range, n_vpls), rng.uniform(1.2, 1.6, n_vpls),
                rng.uniform(*z_range, n_vpls)]
    nrm = np.tile([0.0, -1.0, 0.0], (n_vpls, 1))
    return scene, VPLs.from_arrays(pos, np.full((n_vpls, 3), 0.2), nrm)


def half_shadowed_floor():
    """The floor under an opaque panel that casts shadow edges across the image (slanted
    against the tiles)."""
    panel = quad([0.4, 0.6, 0.0], [0.4, 0.0, 0.0], [0.3, 0.0, 1.2])       # slanted edges
    return floor_under_vpls([panel], (-0.2, 0.6), (-0.8, 0.8))


def test_shared_visibility_traces_per_pixel_rays_on_shadow_edges(dev):
    """Every light is a leaf (exact), so the only approximation left is the shared visibility:
    on the half-shadowed floor it must reproduce the pixels, the edges included, but for at most
    one in a thousand where one light's shadow edge slips between a node's sampled pixels (one
    light of the 12 misjudged: under a quarter of the pixel), and trace fewer rays than one per
    pixel and light."""
    from wspd_cl.structures.bvh import build_bvh
    scene, vpls = half_shadowed_floor()
    bvh = build_bvh(scene.triangles)
    res = (48, 48)
    ref = _render(dev, scene, bvh, vpls, make_method("brute"), res)
    lum_ref = (ref.image @ LUMINANCE).ravel()
    for tile in (8, 16):
        r = _render(dev, scene, bvh, vpls, make_method("wspd-tiles", tile=tile), res)
        lum = (r.image @ LUMINANCE).ravel()
        g = gbuffer(dev, scene, bvh, res)
        edge = np.zeros(res, bool)                    # pixels next to a change of shadow
        lit = ref.image @ LUMINANCE
        jump = np.abs(np.diff(lit, axis=0)) > 0.05 * lit.max()
        edge[1:] |= jump
        edge[:-1] |= jump
        jump = np.abs(np.diff(lit, axis=1)) > 0.05 * lit.max()
        edge[:, 1:] |= jump
        edge[:, :-1] |= jump
        assert 50 < edge.sum() < 0.5 * edge.size            # edges cross the tiles
        err = np.abs(lum - lum_ref)
        bad = err > 1e-4 * lum_ref + 1e-6 * lum_ref.max()
        assert bad.sum() <= 1e-3 * bad.size and (err[bad] < 0.25 * lum_ref[bad]).all(), (tile, bad.sum())
        assert r.stats["shadow_rays"] < 0.75 * ref.stats["shadow_rays"]
        assert g.hit.all()


def test_a_check_at_every_pixel_is_per_pixel_visibility(dev):
    """check_spacing 1 draws every gather point of a node before it shares a decision, so each
    pixel's visibility is its own ray: the image and the rays are those of
    --no-shared-visibility, bit for bit (the same pairs, each pixel's ray traced once)."""
    scene, bvh, vpls = scene_vpls(dev, "cornell_box", 1500)
    own = _render(dev, scene, bvh, vpls, make_method("wspd-tiles", shared_visibility=False))
    every = _render(dev, scene, bvh, vpls, make_method("wspd-tiles", check_spacing=1))
    np.testing.assert_array_equal(every.image, own.image)
    np.testing.assert_array_equal(every.rays, own.rays)


def rod_shadowed_floor():
    """The floor under 7 rods 0.03 wide across it, 0.8 over it: stripes of shadow about 2
    pixels wide, inside the pixel nodes (no extreme pixel of a node need fall in one)."""
    rods = [box([-1.0, 0.8, z], [1.0, 0.83, z + 0.03]) for z in np.linspace(-0.6, 0.6, 7) + 0.013]
    return floor_under_vpls(rods, (-0.5, 0.5), (-0.5, 0.5), seed=3)


def test_the_check_inside_a_node_finds_thin_shadows(dev):
    """Every light is a leaf, so visibility is the only approximation. Thin stripes of shadow
    fall between a node's extreme pixels: with them alone (check_spacing 0, the default) many
    pixels count as lit in a stripe; a ray drawn inside each node per 4 of its pixels finds most
    stripes (a ray in the stripe makes the node's decision mixed), at fewer rays than one per
    pixel and light (measured on PoCL: 295 pixels misjudged without the check, 82 with it, at
    0.89x brute force's rays)."""
    from wspd_cl.structures.bvh import build_bvh
    scene, vpls = rod_shadowed_floor()
    bvh = build_bvh(scene.triangles)
    res = (48, 48)
    ref = _render(dev, scene, bvh, vpls, make_method("brute"), res)
    lum_ref = (ref.image @ LUMINANCE).ravel()

    def misjudged(spacing):
        r = _render(dev, scene, bvh, vpls, make_method("wspd-tiles", check_spacing=spacing), res)
        err = np.abs((r.image @ LUMINANCE).ravel() - lum_ref)
        return (err > 1e-4 * lum_ref + 1e-6 * lum_ref.max()).sum(), r.stats["shadow_rays"]

    corners_only, _ = misjudged(0)
    checked, rays = misjudged(4)
    assert corners_only > 0.05 * lum_ref.size                 # the stripes are missed
    assert checked < 0.4 * corners_only, (checked, corners_only)
    assert rays < ref.stats["shadow_rays"]


def test_the_pole_rows_thin_shadows_cost_rays_not_accuracy_at_the_defaults(dev):
    """The stress case pole_row (two rows of 16 poles 0.01 wide under a small light): at 512 x
    512 the poles of the generated family_05 made wspd-tiles' default error 1.27x (rel. RMSE)
    and 1.47x (p99) Lightcuts', all of it from shadows that fall between a pixel node's sampled
    pixels (a missed shadow only adds light; without shared visibility 0.92x and 0.91x). At
    the defaults (--check-spacing 8), over representatives' seeds 0-2 on one VPL set (64 x 64,
    2,000 VPLs), the image is within 0.7 % of brute force's on average and its mean rel. RMSE
    within 1.15x Lightcuts' (measured: +0.52 % and 1.10x on PoCL, +0.51 % and 1.11x on
    Intel's runtime; with --check-spacing 0 +0.86 % and 1.28x, with 4 +0.25 % and 1.01x)."""
    scene, bvh, vpls = scene_vpls(dev, "stress/pole_row", 2000)
    settings = RenderSettings(vpl_count=2000, max_bounces=scene.settings.max_bounces,
                              clamp=scene.settings.clamp, seed=0, resolution=(64, 64))
    lum = {}
    for name, method in [("brute", make_method("brute")), ("lightcuts", make_method("lightcuts")),
                         *((seed, make_method("wspd-tiles", seed=seed)) for seed in range(3))]:
        lum[name] = (render(scene, dev, method, settings, vpls=vpls, bvh=bvh).image.astype(
            np.float64) @ LUMINANCE).ravel()
    ref = lum["brute"]
    rmse = {k: np.sqrt(np.mean((v - ref) ** 2)) / ref.mean() for k, v in lum.items()}
    offset = np.mean([lum[seed].mean() / ref.mean() - 1 for seed in range(3)])
    ratio = np.mean([rmse[seed] for seed in range(3)]) / rmse["lightcuts"]
    assert abs(offset) <= 0.007 and ratio <= 1.15, (offset, ratio)


@pytest.mark.parametrize("shared", [True, False])
def test_several_devices_share_the_tiles(dev, shared):
    scene, bvh, vpls = scene_vpls(dev, "cornell_box", 800)
    method = make_method("wspd-tiles", shared_visibility=shared)
    one = _render(dev, scene, bvh, vpls, method, (40, 24))
    from wspd_cl.device.opencl import Device
    other = Device(dev.context)
    both = render_on(scene, bvh, vpls, [dev, other], make_method("wspd-tiles",
                                                                 shared_visibility=shared))
    assert sum(d["batches"] for d in both.stats["devices"]) > 4     # tiles in many batches
    np.testing.assert_array_equal(both.image, one.image)
    np.testing.assert_array_equal(both.rays, one.rays)


def render_on(scene, bvh, vpls, devices, method):
    from wspd_cl.pipeline.render import render
    return render(scene, devices, method,
                  RenderSettings(vpl_count=len(vpls), max_bounces=2, clamp=0.01, seed=0,
                                 resolution=(40, 24)),
                  vpls=vpls, bvh=bvh, ray_budget=1 << 14)


def test_a_pair_record_past_its_budget_reports_its_overflow_and_changes_nothing(dev):
    """The pairs are shaded as the traversal accepts them (no pair list is stored; the stack is
    sized from the two trees' depths), so only the diagnostic record has a budget: past it the
    image, rays and clusters are those of an ample record, and the count says the record is
    partial."""
    scene, bvh, vpls = scene_vpls(dev, "cornell_box", 1500)
    small, ample = WspdTiles(record_pairs=16), WspdTiles(record_pairs=50000)
    a = _render(dev, scene, bvh, vpls, small, (24, 24))
    b = _render(dev, scene, bvh, vpls, ample, (24, 24))
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.rays, b.rays)
    np.testing.assert_array_equal(a.clusters, b.clusters)
    count = b.diagnostics["pair_count"]
    assert (count <= 50000).all() and (count > 16).any()
    np.testing.assert_array_equal(a.diagnostics["pair_count"], count)
    np.testing.assert_array_equal(a.diagnostics["pairs"], b.diagnostics["pairs"][:, :16])


def test_no_tile_falls_to_brute_force_where_the_top_cut_sends_no_light(dev):
    """A seed-dependent blow-up: on the Cornell box at 100k VPLs, the 32 representatives of the
    lit tree's top cut light none of the short block's front face for some representatives'
    seeds, so the
    estimate pass's thresholds there were 0 (an exact cut: brute force over the VPLs on whole
    tiles); and where one ray per coarse cluster judges a penumbra occluded, a floored estimate
    held the image pass to tight thresholds. Over 4 representatives' seeds on one VPL set, one
    of which leaves a whole lit tile with no light from the top cut (checked here, in numpy), no
    tile may trace more than 10x the image's median rays per pixel, nor more than a quarter of
    the rays brute force traces there. The trees are the numpy builds': the case was found
    with their representatives (the device builds draw others; at 128x128 the heaviest tiles
    there trace 6.7-10.3x the median on 8 seeds of the device's trees, docs/wspd-tiles.md)."""
    scene, bvh, vpls = scene_vpls(dev, "cornell_box", 100000, seed=1)
    res = (64, 64)
    g = gbuffer(dev, scene, bvh, res)
    hit = g.hit.ravel() > 0
    dmin2 = (0.01 * float(np.linalg.norm(scene.bounds[1] - scene.bounds[0]))) ** 2
    pos, nrm, inten = arrays64(vpls)
    q, qn, qa = (a[:, :3].astype(np.float64) for a in (g.pos, g.normal, g.albedo))
    pt = build_pixel_tree(g.pos, g.normal, g.albedo, *res, WspdTiles().tile)
    missed = 0
    for seed in range(4):
        r = _render(dev, scene, bvh, vpls, WspdTiles(seed=seed, tree_build="numpy"), res)
        lt = r.structure.tree
        rays, lit = r.rays.ravel().astype(np.float64), (r.image.reshape(-1, 3) > 0).any(1)
        reps = lt.vpl_order[lt.rep[lt.top]]           # the top cut's unoccluded sum U
        u = exact_unoccluded(q[hit], qn[hit], qa[hit], pos[reps], nrm[reps], lt.intensity[lt.top],
                             dmin2)
        top_u = np.zeros(len(q))
        top_u[hit] = u
        median = np.median(rays[hit])
        for k in range(pt.n_tiles):
            px = pt.order[pt.tile_start[k]:pt.tile_start[k] + pt.tile_hits[k]]
            if not len(px):
                continue
            dark_top = (top_u[px] == 0).all() and lit[px].all()
            missed += dark_top
            tile_rays = rays[px].mean()
            assert tile_rays <= 10 * median, (seed, k, tile_rays, median)
            if dark_top:                  # brute force's rays: the VPLs in front of the pixel
                ahead = qn[px] @ pos.T > (qn[px] * q[px]).sum(1)[:, None]   # that it faces
                facing = q[px] @ nrm.T > (nrm * pos).sum(1)[None]
                brute = (ahead & facing).sum(1).mean()
                assert tile_rays <= 0.25 * brute, (seed, k, tile_rays, brute)
    assert missed > 0              # the dark-tile case arises on this VPL set
