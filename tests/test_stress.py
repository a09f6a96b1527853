"""The stress cases of scenes/stress (make_stress.py) for every method: finite output, black where
no light can arrive, the limits eps -> 0 and error -> 0 equal brute force, valid structures on
the cases' VPL sets, a million triangles and a million VPLs; degenerate VPL sets; scale
invariance."""
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import SCENES
from wspd_cl.base.settings import RenderSettings
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.device.opencl import Device, select_device
from wspd_cl.methods import METHOD_NAMES, make_method
from wspd_cl.images.metrics import relative_rmse
from wspd_cl.structures.octree import build_octree
from wspd_cl.pipeline.render import render
from wspd_cl.scene.loader import load_scene
from wspd_cl.tracing.vpls import VPLs


STRESS = SCENES / "stress"
SMALL = sorted(p.stem for p in STRESS.glob("*.toml") if not p.stem.startswith("million"))
BLACK = {"camera_inside", "sealed_light", "light_facing_void"}   # no light reaches the camera


def load_case(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")        # degenerate_triangles warns of what it drops
        return load_scene(STRESS / f"{name}.toml")


@pytest.fixture(scope="module")
def cases():
    return {name: load_case(name) for name in SMALL}


def test_the_stress_scenes_are_generated_and_complete():
    """The 17 cases of make_stress.py are committed; the zero-area triangles are dropped."""
    assert len(SMALL) == 16 and {"million_triangles", "million_vpls"} <= {p.stem for p in STRESS.glob("*.toml")}
    with pytest.warns(UserWarning, match="dropped 200 zero-area"):
        load_scene(STRESS / "degenerate_triangles.toml")


@pytest.mark.parametrize("case", SMALL)
@pytest.mark.parametrize("method", METHOD_NAMES)
def test_methods_stay_finite(dev, cases, case, method):
    scene = cases[case]
    r = render(scene, dev, make_method(method),
               RenderSettings(vpl_count=300, max_bounces=scene.settings.max_bounces, clamp=0.01,
                              seed=0, resolution=(20, 20)))
    assert np.isfinite(r.image).all() and (r.image >= 0).all()
    if case in BLACK:
        assert r.image.max() == 0          # nothing leaks through walls, nothing lit is seen
    else:
        assert r.image.max() > 0


@pytest.mark.parametrize("case", SMALL)
def test_limits_reproduce_brute_force(dev, cases, case):
    """eps -> 0 (every cluster a leaf), error -> 0 and a cut of every VPL (every cut the leaves)
    give brute force."""
    scene = cases[case]
    n = min(300, scene.settings.vpl_count)
    kw = dict(settings=RenderSettings(vpl_count=n, max_bounces=scene.settings.max_bounces,
                                      clamp=0.01, seed=0, resolution=(16, 16)),
              bvh=build_bvh(scene.triangles))
    ref = render(scene, dev, make_method("brute"), **kw)
    kw["vpls"] = ref.vpls
    for method in (make_method("wspd", eps=1e-9), make_method("octree-cut", eps=1e-9),
                   make_method("lightcuts", error=0.0, max_cut=n),
                   make_method("slc", cut_size=n),
                   make_method("wspd-lit", error=0.0)):
        img = render(scene, dev, method, **kw).image
        assert relative_rmse(img, ref.image) <= 1e-4, method.name


@pytest.mark.parametrize("case", SMALL)
def test_structures_are_valid_on_the_stress_vpl_sets(ctx_factory, cases, case):
    """Octree partition and WSPD separation / coverage on each case's own VPL set."""
    from test_octree import check_octree
    from test_wspd import check_wspd
    from wspd_cl.tracing.packed_scene import upload_scene
    from wspd_cl.tracing.vpls import generate_vpls
    scene, dev = cases[case], Device(ctx_factory())
    dscene = upload_scene(dev, scene, build_bvh(scene.triangles))
    vpls, _ = generate_vpls(dscene,
                            RenderSettings(vpl_count=min(300, scene.settings.vpl_count),
                                           max_bounces=scene.settings.max_bounces, seed=0))
    pos, inten = (a[:, :3].astype(np.float64) for a in (vpls.position, vpls.intensity))
    check_octree(pos, inten, build_octree(pos, inten))
    check_wspd(pos, 0.5, exhaustive_sets=False)


def test_a_million_triangles():
    scene = load_scene(STRESS / "million_triangles.toml")
    assert len(scene.triangles) > 1_000_000
    dev, bvh = Device.open(select_device(None)), build_bvh(scene.triangles)
    for method in METHOD_NAMES:
        r = render(scene, dev, make_method(method),
                   RenderSettings(vpl_count=300, max_bounces=2, clamp=0.01, seed=0,
                                  resolution=(8, 8)),
                   bvh=bvh)
        assert np.isfinite(r.image).all() and (r.image >= 0).all() and r.image.max() > 0, method


def test_a_million_vpls_fit():
    """1M VPLs render with every method (within the memory checks), close to brute force."""
    scene = load_scene(STRESS / "million_vpls.toml")
    dev = Device.open(select_device(None))
    kw = dict(settings=RenderSettings(vpl_count=scene.settings.vpl_count, max_bounces=2, clamp=0.01,
                                      seed=0, resolution=(4, 4)))
    ref = render(scene, dev, make_method("brute"), **kw)
    assert len(ref.vpls) == 1_000_000
    kw["vpls"] = ref.vpls
    for method in METHOD_NAMES[1:]:
        img = render(scene, dev, make_method(method), **kw).image
        assert np.isfinite(img).all() and relative_rmse(img, ref.image) < 0.25, method


@pytest.mark.parametrize("method", METHOD_NAMES)
@pytest.mark.parametrize("vpl_set", ["coincident", "coplanar", "colinear", "one"])
def test_degenerate_vpl_sets_stay_finite(dev, method, vpl_set):
    scene = load_scene(SCENES / "cornell_box.toml")
    rng = np.random.default_rng(3)
    n = {"one": 1}.get(vpl_set, 400)
    pos = np.tile([[278.0, 400.0, 279.0]], (n, 1))
    if vpl_set == "coplanar":
        pos[:, [0, 2]] = rng.uniform(100, 450, (n, 2))
    if vpl_set == "colinear":
        pos[:, 0] = rng.uniform(100, 450, n)
    nrm = np.tile([[0, -1.0, 0]], (n, 1))
    vpls = VPLs.from_arrays(pos, rng.random((n, 3)) * 1e4 + 1, nrm)
    kw = dict(settings=RenderSettings(vpl_count=n, max_bounces=0, clamp=0.01, seed=0,
                                      resolution=(16, 16)),
              vpls=vpls)
    ref = render(scene, dev, make_method("brute"), **kw)
    r = render(scene, dev, make_method(method), **kw)
    assert np.isfinite(r.image).all() and r.image.max() > 0
    if vpl_set in ("coincident", "one"):      # one position: every method is exact
        if method == "wspd-tiles":            # ... but for its sampled visibility (16x16 pixels
            # are 4 tiles: a shadow corner inside one can slip between the samples)
            assert relative_rmse(r.image, ref.image) <= 0.05
            r = render(scene, dev, make_method(method, shared_visibility=False), **kw)
        np.testing.assert_allclose(r.image, ref.image, rtol=1e-4, atol=1e-6 * ref.image.max())


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_images_do_not_depend_on_the_scale(dev, method):
    """The Cornell box scaled to a diagonal of ~1e-3 and of ~1e4 units (scenes/stress), camera
    with it, renders the same radiance: the emitted power grows with the area as irradiance falls
    with the distance squared, and the clamp and ray offsets scale with the scene."""
    images = []
    for case in ("tiny_scale", "huge_scale"):
        scene = load_scene(STRESS / f"{case}.toml")
        images.append(render(scene, dev, make_method(method),
                             RenderSettings(vpl_count=400, max_bounces=1, clamp=0.01, seed=0,
                                            resolution=(24, 24)),
                             bvh=build_bvh(scene.triangles)).image)
    assert relative_rmse(images[1], images[0]) <= 1e-3


def test_the_stress_bench_finishes_in_bounded_time(tmp_path):
    """Every small case with every method, in a separate process with a time limit: a hang
    fails here instead of stalling (the limit is ~30x what it takes on 2 cores)."""
    import subprocess
    import sys
    cases = [str(STRESS / f"{c}.toml") for c in SMALL]
    r = subprocess.run([sys.executable, "-m", "wspd_cl", "bench", "--stress", *cases, "--no-cache",
                        "-o", str(tmp_path / "r.md")], capture_output=True, text=True, timeout=400)
    assert r.returncode == 0, r.stderr[-2000:]
    rows = (tmp_path / "r" / "stability.csv").read_text().splitlines()
    assert len(rows) == 1 + len(SMALL) * len(METHOD_NAMES)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), boxes=st.integers(0, 4), bounces=st.integers(0, 2))
def test_random_small_scenes_keep_the_invariants(seed, boxes, bounces):
    """A room with random boxes and a random light: every method finite and non-negative, and
    the limits eps -> 0 and error -> 0 equal brute force on the same VPLs."""
    from scenes_util import make_scene
    from make_stress import box, down_light, room
    rng = np.random.default_rng(seed)
    parts = [down_light(rng.uniform([-0.8, 1.2, -0.8], [0.8, 1.95, 0.8]),
                        rng.uniform(1e-3, 0.3, 2), rng.uniform(0.1, 50, 3))]
    for _ in range(boxes):
        lo = rng.uniform([-0.9, 0.0, -0.9], [0.7, 1.0, 0.7])
        parts.append((box(lo, lo + rng.uniform(0.01, 0.5, 3)), rng.uniform(0, 1, 3), (0, 0, 0)))
    from wspd_cl.scene.loader import Camera
    scene = make_scene(room(*parts), Camera((0, 1, -0.95), tuple(rng.uniform([-0.5, 0, 0], [0.5, 1, 1]))))
    dev = _default_device()
    kw = dict(settings=RenderSettings(vpl_count=120, max_bounces=bounces, clamp=0.01,
                                      seed=int(seed % 1000), resolution=(8, 8)),
              bvh=build_bvh(scene.triangles))
    ref = render(scene, dev, make_method("brute"), **kw)
    kw["vpls"] = ref.vpls
    for method in METHOD_NAMES[1:]:
        img = render(scene, dev, make_method(method), **kw).image
        assert np.isfinite(img).all() and (img >= 0).all()
    for method in (make_method("wspd", eps=1e-9), make_method("octree-cut", eps=1e-9),
                   make_method("lightcuts", error=0.0, max_cut=120)):
        assert relative_rmse(render(scene, dev, method, **kw).image, ref.image) <= 1e-4, method.name


_DEVICE = []


def _default_device():
    if not _DEVICE:
        _DEVICE.append(Device.open(select_device(None)))
    return _DEVICE[0]
