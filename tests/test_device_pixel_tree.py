"""wspd-tiles' pixel trees built on the device (kernels/pixel_tree.cl) against the numpy
reference (pixel_tree.build_pixel_tree): every array the shading kernel reads, for whole images
and ranges of tiles, on the bundled scenes and on G-buffers made to hit the corner cases (six
normal buckets in a tile, exact ties of coordinates and of normal components, coincident
positions, an image that sees nothing); and the renders with either tree, bit for bit."""
import numpy as np
import pytest

from test_wspd_lit import scene_vpls
from wspd_cl.base.settings import RenderSettings
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.structures.pixel_tree_kernels import (TREE_ARRAYS, depth_bound, enqueue_pixel_trees,
                                       launch_tiles, tree_rows)
from wspd_cl.tracing.packed_scene import upload_scene
from wspd_cl.base.errors import UserError
from wspd_cl.tracing.gbuffer import GBuffer, primary_gbuffer
from wspd_cl.device.kernel_constants import MAX_TILE, VSTACK
from wspd_cl.structures.wspd_lit_tree import normal_buckets
from wspd_cl.methods.wspd_tiles import WspdTiles
from wspd_cl.structures.pixel_tree import build_pixel_tree, pixel_tree_arrays, tile_count
from wspd_cl.pipeline.render import render
from wspd_cl.scene.loader import load_scene
from conftest import SCENES

TILES = (1, 3, 8, MAX_TILE)
# The cones are float64 in the reference and double-float on the device: equal once rounded to
# float32, but where a value lies within ~1e-13 of a rounding boundary (one ulp at 1 allowed).
CONE_ATOL = 2.0 ** -23


def device_tree(dev, g: GBuffer, tile: int, first: int, count: int) -> dict[str, np.ndarray]:
    """The arrays of tiles [first, first + count) built by the kernel, read back (TREE_ARRAYS by
    name, each its tree_rows rows)."""
    table = launch_tiles(g.hit, g.width, g.height, tile, first, count)
    rows = tree_rows(table)
    arrays = {k: dev.upload(table) if kind == "tile" else dev.array(dtype, rows[kind], row)
              for k, (kind, dtype, row) in TREE_ARRAYS.items()}
    enqueue_pixel_trees(dev, g.upload(dev), g.width, g.height, tile, first, count,
                        arrays).wait()
    return {k: dev.read(a) for k, a in arrays.items()}


def reference_tree(g: GBuffer, tile: int, first: int, count: int):
    """(the numpy PixelTree, its kernel arrays with the G-buffer in slot order)."""
    pt = build_pixel_tree(g.pos, g.normal, g.albedo, g.width, g.height, tile,
                          tiles=(first, count))
    o = pt.order
    return pt, {**pixel_tree_arrays(pt), "s_pos": g.pos[o], "s_normal": g.normal[o],
                "s_albedo": g.albedo[o]}


def assert_same_tree(dev, g: GBuffer, tile: int, first: int, count: int):
    """The device's tree of the tiles is the reference's: every array bit for bit but the normal
    cones (float32-equal up to CONE_ATOL); its depth is within the bound the host sizes by."""
    pt, want = reference_tree(g, tile, first, count)
    got = device_tree(dev, g, tile, first, count)
    assert got.keys() == want.keys()
    where = (g.width, g.height, tile, first, count)
    for name, w in want.items():
        h = got[name]
        assert h.shape == w.shape and h.dtype == w.dtype, (name, where)
        if name == "pix_nodes":      # boxes, albedo and the int bits exact; the cones close
            np.testing.assert_array_equal(h[:, [0, 1, 3]].view(np.int32),
                                          w[:, [0, 1, 3]].view(np.int32), err_msg=str(where))
            np.testing.assert_allclose(h[:, 2], w[:, 2], rtol=0, atol=CONE_ATOL,
                                       err_msg=str(where))
        else:
            np.testing.assert_array_equal(h, w, err_msg=f"{name} {where}")
    assert pt.depth.max(initial=0) <= depth_bound(tile) and depth_bound(tile) + 1 < VSTACK
    return pt


@pytest.mark.parametrize("name", ["cornell_box", "sphere_hall", "lamp_city"])
def test_the_device_builds_the_reference_tree_of_the_bundled_scenes(dev, name):
    """Whole images (tiles cut by the image's edges) and a range of tiles in the middle."""
    scene = load_scene(SCENES / f"{name}.toml")
    bvh = build_bvh(scene.triangles)
    w, h = 61, 47
    g = primary_gbuffer(upload_scene(dev, scene, bvh), RenderSettings(resolution=(w, h)))
    for tile in TILES:
        k = tile_count(w, h, tile)
        for first, count in ((0, k), (k // 3, max(1, k // 4)), (k - 1, 1)):
            assert_same_tree(dev, g, tile, first, count)


def made_gbuffer(width, height, seed=0, *, coincident=False, miss=0.1) -> GBuffer:
    """A G-buffer of random shading points: normals of every bucket (with exact ties of their
    largest components), positions on a coarse grid (many exactly equal coordinates: ties in
    the sorts), or all at one point; a fraction miss of the pixels see nothing."""
    rng = np.random.default_rng(seed)
    n = width * height
    nrm = rng.normal(size=(n, 3))
    tie = rng.random(n) < 0.2                        # |x| = |y|: the first axis is dominant
    nrm[tie, 1] = np.copysign(nrm[tie, 0], nrm[tie, 1])
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    pos = np.zeros((n, 3)) if coincident else rng.integers(0, 4, (n, 3)) * 0.25
    hit = rng.random(n) >= miss
    f4 = lambda a, w=0.0: np.c_[a, np.broadcast_to(w, n)].astype(np.float32)   # noqa: E731
    return GBuffer(f4(pos, hit), f4(nrm), f4(rng.random((n, 3))),
                   np.zeros((n, 4), np.float32), width, height, 0.0)


@pytest.mark.parametrize("coincident", [False, True])
def test_six_normal_buckets_ties_and_coincident_positions(dev, coincident):
    w, h = 37, 21
    g = made_gbuffer(w, h, coincident=coincident)
    buckets = normal_buckets(g.normal[:, :3])
    for tile in TILES:
        k = tile_count(w, h, tile)
        pt = assert_same_tree(dev, g, tile, 0, k)
        if tile >= 8:                               # a tile holding all six buckets
            tiles_with = [len(np.unique(buckets[pt.order[s:s + m]]))
                          for s, m in zip(pt.tile_start[:-1], pt.tile_hits)]
            assert max(tiles_with) == 6
        assert_same_tree(dev, g, tile, k // 2, max(1, k // 3))


def test_an_image_that_sees_nothing_has_no_nodes(dev):
    g = made_gbuffer(29, 19, miss=1.0)
    for tile in TILES:
        pt = assert_same_tree(dev, g, tile, 0, tile_count(29, 19, tile))
        assert len(pt) == 0


@pytest.mark.parametrize("name", ["cornell_box", "lamp_city"])
def test_renders_with_either_pixel_tree_are_bit_identical(dev, name):
    """The same image, rays, clusters, estimates and pairs with the device's pixel trees as with
    the host's, over several launches (offsets, scratch arrays grown and reused), and the same
    tree statistics."""
    scene, bvh, vpls = scene_vpls(dev, name, 1500)
    for tile in (3, 8):
        r = {}
        for where in ("numpy", "device"):
            method = WspdTiles(tile=tile, pixel_tree=where, record_pairs=4096)
            r[where] = render(scene, dev, method,
                              RenderSettings(vpl_count=len(vpls), max_bounces=2, clamp=0.01, seed=0,
                                             resolution=(40, 30)),
                              vpls=vpls, bvh=bvh, ray_budget=1 << 15)
        a, b = r["numpy"], r["device"]
        assert sum(d["batches"] for d in b.stats["devices"]) > 1
        for field in ("image", "rays", "clusters"):
            np.testing.assert_array_equal(getattr(b, field), getattr(a, field), err_msg=field)
        for key in ("estimate", "pairs", "pair_count"):
            np.testing.assert_array_equal(b.diagnostics[key], a.diagnostics[key], err_msg=key)
        for key in ("pixel_tree_nodes", "tiles", "trees_bytes"):
            assert b.stats[key] == a.stats[key], key
        assert b.stats["pixel_tree_build_s"] > 0


def test_pixel_tree_must_name_a_build():
    with pytest.raises(UserError, match="--tree-build must be one of device, numpy"):
        WspdTiles(pixel_tree="gpu")
