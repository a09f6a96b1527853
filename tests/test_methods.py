"""The consistency tests every registered method runs (a new method passes these before anything
else): the registry and its errors, the kernel-binding contract, and on a scene with occluders
finite non-negative images, exact counts, batch independence, the diagnostics' shapes, and agreement with brute force at the method's defaults."""
import numpy as np
import pytest

from scenes_util import occluder_scene
from wspd_cl.base.settings import RenderSettings
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.device.opencl import NamedKernel, kernel_signatures
from wspd_cl.tracing.packed_scene import upload_scene
from wspd_cl.base.errors import UserError
from wspd_cl.methods import METHOD_NAMES, METHODS, ShadingMethod, make_method, method_spec
from wspd_cl.images.metrics import relative_rmse
from wspd_cl.pipeline.render import render
from wspd_cl.tracing.vpls import VPLs, generate_vpls

def test_registry_names_every_method_once():
    assert METHOD_NAMES == tuple(METHODS) and len(set(METHOD_NAMES)) == len(METHOD_NAMES)
    for name, spec in METHODS.items():
        method = make_method(name)
        assert isinstance(method, ShadingMethod) and method.name == name
        assert (spec.knob is None) == (spec.knob_default is None)
        if spec.knob:
            assert spec.knob in spec.param_names
            assert getattr(method, spec.knob) == spec.knob_default


def test_unknown_methods_and_parameters_are_user_errors():
    with pytest.raises(UserError, match="unknown method 'wspd-x' .*brute, lightcuts"):
        method_spec("wspd-x")
    with pytest.raises(UserError, match="unknown method"):
        make_method("")
    with pytest.raises(UserError, match="--eps applies to --method wspd or octree-cut, not brute"):
        make_method("brute", eps=0.5)
    with pytest.raises(UserError, match="--max-cut applies to --method lightcuts, not wspd"):
        make_method("wspd", max_cut=10)
    assert make_method("brute", eps=None).name == "brute"      # None: not given


def test_kernel_signatures_parse_every_argument():
    src = """/* a comment with __kernel void fake(int x) */
    __kernel void k(int offset, __global const float4 *g_pos, float4 origin,
                    __global CutEntry *heaps, unsigned int seed) // trailing
    { }"""
    args = kernel_signatures(src)["k"]
    assert [(a.name, a.type, a.pointer) for a in args] == [
        ("offset", "int", False), ("g_pos", "float4", True), ("origin", "float4", False),
        ("heaps", "CutEntry", True), ("seed", "uint", False)]
    assert list(kernel_signatures(src)) == ["k"]


def test_named_kernels_refuse_missing_unknown_and_mistyped_arguments(dev):
    kernel = dev.programs.kernel("trace.cl", "occluded_segments")
    assert kernel.arg_names == ("origins", "targets", "eps", "n", "nodes", "occluded")
    buf = dev.array(np.float32, 4)
    args = dict(origins=buf, targets=buf, eps=1e-3, n=0, nodes=buf, occluded=buf)
    kernel(dev.queue, (1,), **args).wait()          # n = 0: every work-item returns
    with pytest.raises(TypeError, match=r"missing arguments \['occluded'\]"):
        kernel(dev.queue, (1,), **{k: v for k, v in args.items() if k != "occluded"})
    with pytest.raises(TypeError, match=r"unknown arguments \['occlude'\]"):
        kernel(dev.queue, (1,), **args, occlude=buf)
    with pytest.raises(TypeError, match="'nodes' is a buffer"):
        kernel(dev.queue, (1,), **{**args, "nodes": 3})
    # a signature that does not match the built kernel is refused when it is bound
    wrong = kernel_signatures("__kernel void occluded_segments(int a)")["occluded_segments"]
    with pytest.raises(RuntimeError, match="the source parses as"):
        NamedKernel(kernel.kernel, "trace.cl", wrong)


@pytest.fixture(scope="module")
def occluders():
    """The occluder scene and its BVH."""
    scene = occluder_scene()
    return scene, build_bvh(scene.triangles)


def _vpls(dev, occluders):
    """The occluder scene's VPL set on dev (600 VPLs), shared by the methods a test compares."""
    scene, bvh = occluders
    return generate_vpls(upload_scene(dev, scene, bvh),
                         RenderSettings(vpl_count=600, max_bounces=2, seed=1))[0]


def _render(dev, occluders, vpls, method, spp=1, **kw):
    scene, bvh = occluders
    return render(scene, dev, method,
                  RenderSettings(vpl_count=len(vpls), max_bounces=2, clamp=0.01, seed=1,
                                 resolution=(24, 20), spp=spp),
                  vpls=vpls, bvh=bvh, **kw)


@pytest.mark.parametrize("spp", [1, 6])
@pytest.mark.parametrize("name", METHOD_NAMES)
def test_every_method_is_consistent(dev, occluders, name, spp):
    """At spp 6 (3 x 2 strata: tiles of gather points cut pixels unevenly) as at spp 1."""
    vpls = _vpls(dev, occluders)
    brute = _render(dev, occluders, vpls, make_method("brute"), spp=spp)
    r = _render(dev, occluders, vpls, make_method(name), spp=spp)
    n = r.image.shape[0] * r.image.shape[1] * spp          # diagnostics: per gather point
    assert r.image.shape == (20, 24, 3) and r.rays.shape == r.clusters.shape == (20, 24)
    assert np.isfinite(r.image).all() and (r.image >= 0).all()
    assert r.stats["shadow_rays"] == int(r.rays.sum()) and r.stats["method"] == name
    assert (r.stats["structure_build_s"] > 0) == (name != "brute")   # what the bench counts as build
    hit = brute.clusters > 0                        # brute force evaluates every VPL where it hits
    lit = brute.rays > 0                            # ... and traces a ray where one faces the pixel
    assert 0 < hit.mean() < 1 and (r.clusters[lit] >= 1).all() and (r.clusters[~hit] == 0).all()
    assert (r.rays[~hit] == 0).all()
    assert (r.image[~hit] == 0).all()               # no surface seen: nothing to shade
    assert relative_rmse(r.image, brute.image) <= METHODS[name].rmse_at_defaults
    # batches: the smallest ones (many launches, offsets) give the same image bit for bit
    small = _render(dev, occluders, vpls, make_method(name), ray_budget=1, spp=spp)
    assert small.stats["devices"][0]["batches"] > 1
    np.testing.assert_array_equal(small.image, r.image)
    np.testing.assert_array_equal(small.rays, r.rays)
    np.testing.assert_array_equal(small.clusters, r.clusters)
    assert set(small.diagnostics) == set(r.diagnostics)       # read back launch by launch
    for key, value in r.diagnostics.items():        # per-gather-point records
        assert isinstance(key, str) and len(value) == n
        np.testing.assert_array_equal(small.diagnostics[key], value, err_msg=key)
    with pytest.raises(ValueError, match="a structure of"):    # reused for another VPL set
        _render(dev, occluders, VPLs.from_arrays(vpls.position[:10, :3], vpls.intensity[:10, :3],
                                                 vpls.normal[:10, :3]), make_method(name),
                structure=r.structure)


def test_lightcuts_diagnostics_cover_every_pixel(dev, occluders):
    from wspd_cl.methods.lightcuts import Lightcuts
    method = Lightcuts(record_cuts=8)
    r = _render(dev, occluders, _vpls(dev, occluders), method)
    d = r.diagnostics
    assert set(d) == {"pixel_bounds", "cut_nodes"} and d["cut_nodes"].shape == (480, 8)
    hit = r.clusters.ravel() > 0
    assert (d["pixel_bounds"][~hit] == 0).all() and (d["pixel_bounds"][hit] >= 0).all()
    first = d["cut_nodes"][hit, 0]
    assert ((first >= 0) & (first < len(r.structure.tree))).all()
    k = np.arange(8)                                  # -1 past each pixel's cut, and on misses
    past = k[None, :] >= r.clusters.ravel()[:, None]
    assert past.any() and (d["cut_nodes"][past] == -1).all() and (d["cut_nodes"][~past] >= 0).all()


@pytest.mark.parametrize("filename, name", [("lightcuts.cl", "CUT_ENTRY_BYTES"),
                                            ("wspd_lit.cl", "LIT_ENTRY_BYTES"),
                                            ("wspd_tiles.cl", "VSTACK")])
def test_kernels_take_shared_constants_from_the_host_and_check_record_sizes(dev, filename, name):
    """A constant of kernel_constants.py reaches the kernels as -D; without it a kernel does not
    build, and a record whose size the host states differently does not either."""
    import warnings

    import pyopencl as cl
    from wspd_cl.device.opencl import KERNEL_DIR
    from wspd_cl.device.kernel_constants import SHARED
    options = [o for o in dev.programs.options if not o.startswith(f"-D{name}=")]
    source = (KERNEL_DIR / filename).read_text()

    def build(extra):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cl.Program(dev.context, source).build(options=options + extra)

    build([f"-D{name}={SHARED[name]}"])
    with pytest.raises(cl.RuntimeError):
        build([])
    if name.endswith("_BYTES"):
        with pytest.raises(cl.RuntimeError):
            build([f"-D{name}={SHARED[name] // 2}"])
