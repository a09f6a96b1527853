"""BVH structure invariants, and BVH traversal on the device against numpy brute force."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from reference import closest_hits, ray_triangle_t, segment_occluded
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.tracing.packed_scene import upload_scene
from wspd_cl.tracing.ray_queries import RayQueries
from wspd_cl.scene.loader import Camera, Scene, load_scene
from conftest import SCENES


def check_bvh(triangles, bvh):
    ch = bvh.children
    lo, hi = bvh.boxes
    n, m = len(triangles), len(bvh.nodes)
    leaves = np.flatnonzero(ch[:, 1] < 0)
    inner = np.flatnonzero(ch[:, 1] >= 0)
    # every triangle in exactly one leaf
    covered = np.zeros(n, dtype=int)
    for leaf in leaves:
        first, count = ch[leaf, 0], -ch[leaf, 1]
        covered[first:first + count] += 1
        tri = triangles[bvh.order[first:first + count]].reshape(-1, 3)
        assert (tri >= lo[leaf] - 1e-6).all() and (tri <= hi[leaf] + 1e-6).all()
    assert (covered == 1).all()
    assert sorted(bvh.order.tolist()) == list(range(n))
    # every node but the root is the child of exactly one node; children inside parents
    kids = ch[inner].ravel()
    assert sorted(kids.tolist()) == list(range(1, m))
    for side in (0, 1):
        c = ch[inner, side]
        assert (lo[c] >= lo[inner]).all() and (hi[c] <= hi[inner]).all()


@pytest.mark.parametrize("kind", ["random", "duplicates", "single", "coplanar"])
def test_bvh_invariants(kind):
    rng = np.random.default_rng(1)
    if kind == "random":
        tri = rng.random((3000, 1, 3)) * 10 + rng.random((3000, 3, 3))
    elif kind == "duplicates":
        tri = np.repeat(rng.random((1, 3, 3)), 500, axis=0)
    elif kind == "single":
        tri = rng.random((1, 3, 3))
    else:
        tri = rng.random((800, 3, 3))
        tri[:, :, 2] = 0.5
    tri = tri.astype(np.float32)
    bvh = build_bvh(tri)
    check_bvh(tri, bvh)
    assert bvh.depth < 60


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 300), st.integers(0, 2**31 - 1), st.floats(1e-3, 1e3))
def test_bvh_invariants_property(n, seed, scale):
    rng = np.random.default_rng(seed)
    tri = (rng.random((n, 3, 3)) * scale).astype(np.float32)
    check_bvh(tri, build_bvh(tri))


def _soup_scene(n=400, seed=3):
    rng = np.random.default_rng(seed)
    centres = rng.random((n, 1, 3)) * 10
    tri = (centres + rng.normal(size=(n, 3, 3)) * 1.5).astype(np.float32)
    emission = np.zeros((n, 3), np.float32)
    emission[0] = 1
    return Scene("soup", tri, np.full((n, 3), 0.5, np.float32), emission,
                 Camera((5, 5, -20), (5, 5, 5)))


@pytest.fixture(params=["soup", "cornell"])
def scene(request):
    return _soup_scene() if request.param == "soup" else load_scene(SCENES / "cornell_box.toml")


def _random_rays(scene, n, rng):
    lo, hi = scene.bounds
    span = hi - lo
    origins = lo - 0.1 * span + rng.random((n, 3)) * 1.2 * span
    dirs = rng.normal(size=(n, 3))
    return origins, dirs / np.linalg.norm(dirs, axis=1, keepdims=True)


def test_closest_hit_matches_numpy(dev, scene):
    rng = np.random.default_rng(7)
    bvh = build_bvh(scene.triangles)
    rq = RayQueries(upload_scene(dev, scene, bvh))
    origins, dirs = _random_rays(scene, 4000, rng)
    hit, t = rq.closest(origins, dirs)
    ref_hit, ref_t = closest_hits(origins, dirs, scene.triangles)
    assert ((hit >= 0) == (ref_hit >= 0)).mean() > 0.999   # grazing edge hits may differ
    both = (hit >= 0) & (ref_hit >= 0)
    assert both.sum() > 1000
    np.testing.assert_allclose(t[both], ref_t[both], rtol=1e-4, atol=1e-5 * scene.diagonal)
    # the same triangle, barring ties (two triangles at the same distance)
    differ = both & (hit != ref_hit)
    if differ.any():
        t_other = ray_triangle_t(origins[differ], dirs[differ], scene.triangles)
        t_kernel_tri = t_other[np.arange(differ.sum()), hit[differ]]
        np.testing.assert_allclose(t_kernel_tri, ref_t[differ], rtol=1e-4)


def test_any_hit_agrees_with_closest_hit(dev, scene):
    rng = np.random.default_rng(11)
    bvh = build_bvh(scene.triangles)
    rq = RayQueries(upload_scene(dev, scene, bvh))
    origins, dirs = _random_rays(scene, 4000, rng)
    length = rng.random(4000) * scene.diagonal
    targets = origins + dirs * length[:, None]
    eps = 1e-6 * scene.diagonal
    occ = rq.occluded(origins, targets, eps)
    _, t = rq.closest(origins, dirs)
    ref = segment_occluded(origins, targets, scene.triangles, eps)
    clear = np.abs(t - length) > 1e-4 * scene.diagonal     # not within float error of an end
    assert occ.any() and (~occ).any()
    np.testing.assert_array_equal(occ[clear], (t < length)[clear])
    assert (occ == ref).mean() > 0.999


def test_rays_agree_with_embree(dev):
    """The peer: Embree (embreex, the `peer` extra) on the same rays and triangles, for each ray
    set; the random set is the renderer set shuffled, so its occluded fraction is the same."""
    from wspd_cl.bench.rays import ray_throughput
    scene = load_scene(SCENES / "sphere_hall.toml")
    r = ray_throughput(scene, [dev], n_rays=20000, vpl_count=500, repeats=1, embree=True)
    rows = {row["rays"]: row for row in r["rows"]}
    assert set(rows) == {"renderer", "random", "camera"}
    assert all(row["agreement"] >= 0.999 and row["n_rays"] > 19000 for row in rows.values())
    assert 0.2 < rows["renderer"]["occluded_fraction"] < 0.9
    assert rows["random"]["occluded_fraction"] == rows["renderer"]["occluded_fraction"]
    assert rows["camera"]["hit_fraction"] > 0.9


def test_shadow_segments_are_the_renderers():
    """Pixel after pixel, each pixel to the VPLs in their order, only pairs facing each other."""
    from wspd_cl.bench.rays import shadow_segments
    rng = np.random.default_rng(3)
    pos, vpl = rng.normal(size=(50, 3)), rng.normal(size=(40, 3))
    nrm, vnrm = rng.normal(size=(50, 3)), rng.normal(size=(40, 3))
    faces = [(p, v) for p in range(50) for v in range(40)
             if (vpl[v] - pos[p]) @ nrm[p] > 0 and (vpl[v] - pos[p]) @ vnrm[v] < 0]
    o, t, first = shadow_segments(pos, nrm, vpl, vnrm, 0.0, 5000)  # more than there are: all
    np.testing.assert_array_equal(o, np.array([pos[p] for p, _ in faces], np.float32))
    np.testing.assert_array_equal(t, np.array([vpl[v] for _, v in faces], np.float32))
    o, t, first = shadow_segments(pos, nrm, vpl, vnrm, 0.0, 300)   # evenly spaced pixels
    pixel = [int(np.flatnonzero((pos.astype(np.float32) == x).all(1))[0]) for x in o]
    assert len(o) == 300 and np.all(np.diff(pixel) >= 0) and len(set(pixel)) > 6
    assert first[0] == 0 and first[-1] == 300 and len(first) == len(set(pixel)) + 1
    assert all(len({pixel[i] for i in range(a, b)}) == 1 for a, b in zip(first[:-1], first[1:]))
    assert {(p, int(np.flatnonzero((vpl.astype(np.float32) == y).all(1))[0]))
            for p, y in zip(pixel, t)} <= set(faces)


def _sphere_scene(subdivisions, centre):
    import trimesh
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=3.0)
    v = (m.vertices + centre).astype(np.float32)
    tri = v[m.faces]
    n = len(tri)
    emission = np.zeros((n, 3), np.float32)
    emission[0] = 1
    scene = Scene("sphere", tri, np.full((n, 3), 0.5, np.float32), emission, Camera((0, 0, 0), (0, 0, 1)))
    return scene, v, m.edges_unique


@pytest.mark.parametrize("origin", [(0.3, -0.2, 0.1), (1.0, 0.5, -0.7), (0.0, 0.0, 0.0)])
def test_no_ray_leaks_through_shared_edges_and_vertices(dev, origin):
    """From inside a closed tessellated sphere, rays aimed exactly at its vertices, at its edges'
    midpoints and at points along its edges all hit it (closest hit, at the target's distance)
    and are occluded (any hit); the first origin is the centre, on the planes of many boxes."""
    scene, v, edges = _sphere_scene(3, np.float32([0.3, -0.2, 0.1]))
    a, b = v[edges[:, 0]], v[edges[:, 1]]
    targets = np.concatenate([v, (a + b) / 2, a + (b - a) * np.float32(0.3)]).astype(np.float32)
    bvh = build_bvh(scene.triangles)
    rq = RayQueries(upload_scene(dev, scene, bvh))
    o = np.broadcast_to(np.float32(origin), targets.shape)
    dist = np.linalg.norm(targets - o, axis=1)
    hit, t = rq.closest(o, (targets - o) / dist[:, None])
    assert (hit >= 0).all(), f"{(hit < 0).sum()} of {len(hit)} rays leak"
    np.testing.assert_allclose(t, dist, rtol=1e-3)      # flat facets: slightly inside the sphere
    assert rq.occluded(o, o + 2 * (targets - o), 1e-6).all()


def test_deep_bvh_fits_the_traversal_stack(dev):
    """Triangles of halving size nested at one corner make the SAH build as deep as it goes (the
    halving fallback bounds it); the stack the kernels are built with covers the collapsed
    layout's worst case, and traversal still agrees with numpy."""
    from wspd_cl.structures.bvh import BVH_WIDTH, ENTRY_ROWS, MAX_DEPTH, device_nodes
    from wspd_cl.device.kernel_constants import BVH_STACK_SIZE
    k = np.arange(300)
    size = (0.85 ** k)[:, None, None]
    base = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float64)
    tri = (size * base + (0.85 ** k)[:, None, None] * 0.2).astype(np.float32)
    scene = Scene("deep", tri, np.full((len(tri), 3), 0.5, np.float32),
                  np.eye(1, len(tri), dtype=np.float32).T.repeat(3, 1), Camera((0, 0, -5), (0, 0, 0)))
    bvh = build_bvh(tri)
    assert bvh.depth >= 30 and bvh.depth <= MAX_DEPTH
    rows = device_nodes(bvh, tri)
    levels, frontier = 0, [0]
    while frontier:                                   # entry levels of the collapsed layout
        levels += 1
        nxt = []
        for r in frontier:
            ref, cnt = rows[r + 6].view(np.int32), rows[r + 7].view(np.int32)
            nxt += [int(x) for x, c in zip(ref, cnt) if c == 0]
        frontier = nxt
    assert 1 + (BVH_WIDTH - 1) * levels <= BVH_STACK_SIZE and rows[6].view(np.int32)[0] % ENTRY_ROWS == 0
    rng = np.random.default_rng(5)
    origins = rng.random((3000, 3)) * 0.4 - 0.1
    origins[:, 2] = -1
    dirs = np.tile([0.0, 0.0, 1.0], (3000, 1)) + rng.normal(size=(3000, 3)) * 0.05
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    rq = RayQueries(upload_scene(dev, scene, bvh))
    hit, t = rq.closest(origins, dirs)
    ref_hit, ref_t = closest_hits(origins, dirs, tri)
    assert ((hit >= 0) == (ref_hit >= 0)).mean() > 0.999 and (hit >= 0).sum() > 100


def test_sah_cost_and_bins():
    """sah_cost is area-weighted node tests per root area (a single leaf costs its triangle count);
    the adaptive build stays within 10 % of a 64-bin build on the hall and a random soup."""
    from wspd_cl.structures.bvh import sah_bins, sah_cost
    rng = np.random.default_rng(2)
    tri = (rng.random((3, 3, 3))).astype(np.float32)
    assert sah_cost(build_bvh(tri)) == pytest.approx(3.0)
    assert sah_bins(np.array([5, 16, 32, 64, 100, 10**6])).tolist() == [4, 4, 8, 16, 16, 16]
    for t in (_soup_scene(20000).triangles, load_scene(SCENES / "sphere_hall.toml").triangles):
        ours, ref = sah_cost(build_bvh(t)), sah_cost(build_bvh(t, bins=64, adaptive=False))
        assert ref * 0.9 < ours < ref * 1.1


@pytest.mark.parametrize("name", ["cornell_box", "sphere_hall"])
def test_device_layout_holds_every_triangle_once_inside_its_boxes(name):
    """The 4-wide layout: every BVH-order triangle in exactly one packet lane, with the scene's
    own vertices; every inner lane refers to an entry whose children's boxes lie inside its box;
    every leaf box holds its packets' triangles; empty lanes have count -1."""
    from wspd_cl.structures.bvh import ENTRY_ROWS, PACKET_ROWS, device_nodes
    tri = load_scene(SCENES / f"{name}.toml").triangles
    bvh = build_bvh(tri)
    rows = device_nodes(bvh, tri)
    seen = np.zeros(len(tri), int)
    todo, entries = [0], 0
    while todo:
        k = todo.pop()
        entries += 1
        lo, hi = rows[k:k + 3].T, rows[k + 3:k + 6].T            # (4, 3) per lane
        ref, cnt = rows[k + 6].view(np.int32), rows[k + 7].view(np.int32)
        for lane in range(4):
            if cnt[lane] < 0:
                continue
            if cnt[lane] == 0:                                   # an inner lane
                c = int(ref[lane])
                assert c % ENTRY_ROWS == 0 and c < ENTRY_ROWS * len(bvh.nodes)
                child_lo, child_hi = rows[c:c + 3].T, rows[c + 3:c + 6].T
                used = rows[c + 7].view(np.int32) >= 0
                assert (child_lo[used] >= lo[lane]).all() and (child_hi[used] <= hi[lane]).all()
                todo.append(c)
                continue
            for q in range(int(ref[lane]), int(ref[lane]) + -(-int(cnt[lane]) // 4) * PACKET_ROWS,
                           PACKET_ROWS):
                index = rows[q + 9].view(np.int32)
                for j in np.flatnonzero(index >= 0):
                    t = index[j]
                    seen[t] += 1
                    verts = rows[q:q + 9, j].reshape(3, 3)
                    np.testing.assert_array_equal(verts, tri[bvh.order[t]])
                    assert (verts >= lo[lane]).all() and (verts <= hi[lane]).all()
    assert (seen == 1).all() and entries > 0


def test_cpu_work_groups_divide_the_launch(dev):
    """On a CPU device a launch runs in work-groups of the largest divisor of its size up to
    CPU_WORK_GROUP (no padding, so kernels need no extra bounds); 2-D launches are left alone."""
    from wspd_cl.device.opencl import CPU_WORK_GROUP, work_group_size
    device = dev.context.devices[0]
    for n in (1, 6, 7, 421, 16384):
        got = work_group_size(device, (n,))
        assert got is not None and n % got[0] == 0 and got[0] <= CPU_WORK_GROUP
        assert got[0] == max(k for k in range(1, CPU_WORK_GROUP + 1) if n % k == 0)
    assert work_group_size(device, (8, 8)) is None
