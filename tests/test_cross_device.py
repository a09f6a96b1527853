"""The same scene and VPL set on two OpenCL devices gives the same image, for every method."""
import numpy as np
import pytest

from conftest import SCENES, device_choice, devices_under_test
from wspd_cl.base.settings import RenderSettings
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.device.opencl import Device
from wspd_cl.tracing.packed_scene import upload_scene
from wspd_cl.methods import METHOD_NAMES, make_method
from wspd_cl.tracing.gbuffer import primary_gbuffer
from wspd_cl.pipeline.render import render
from wspd_cl.scene.loader import load_scene
from wspd_cl.tracing.vpls import generate_vpls

DEVICES = devices_under_test()


@pytest.fixture(scope="module")
def two_devices():
    if len(DEVICES) < 2:
        names = ", ".join(d.label for d in DEVICES) or "none"
        passed = "".join(f"; passed over {i.label}: {why}" for i, why in device_choice()[1])
        pytest.skip(f"needs two usable OpenCL devices of different runtimes, found: {names}"
                    f"{passed} (Intel's CPU runtime, a dependency on x86-64 Linux, is one)")
    return [Device.open(d) for d in DEVICES[:2]]


def camera_hits(dev, scene, bvh, res):
    """(pixels, 4) float32 G-buffer positions (w = 1 on a hit) of the camera rays on dev."""
    return primary_gbuffer(upload_scene(dev, scene, bvh),
                           RenderSettings(resolution=tuple(res))).pos


@pytest.mark.parametrize("scene_name", ["cornell_box", "sphere_hall", "lamp_city"])
@pytest.mark.parametrize("method", METHOD_NAMES)
def test_methods_agree_across_devices(two_devices, method, scene_name):
    """Within 1e-3 relative RMSE, over every pixel whose camera ray hits the same point on both
    devices; a silhouette pixel whose ray hits another triangle after the devices' different
    rounding is excluded, and such pixels must be rare (<= 1 %)."""
    scene = load_scene(SCENES / f"{scene_name}.toml")
    bvh = build_bvh(scene.triangles)
    a, b = two_devices
    vpls, _ = generate_vpls(upload_scene(a, scene, bvh),
                            RenderSettings(vpl_count=1500, max_bounces=2, seed=0))
    vpls_b, _ = generate_vpls(upload_scene(b, scene, bvh),
                              RenderSettings(vpl_count=1500, max_bounces=2, seed=0))
    # the same seed draws the same light paths on both devices (up to float rounding)
    np.testing.assert_allclose(vpls_b.position, vpls.position, atol=1e-4 * scene.diagonal)
    res = (40, 40)
    images = [render(scene, dev, make_method(method),
                     RenderSettings(vpl_count=1500, max_bounces=2, clamp=0.01, seed=0,
                                    resolution=res),
                     vpls=vpls, bvh=bvh).image.reshape(-1, 3)
              for dev in (a, b)]
    hits = [camera_hits(dev, scene, bvh, res) for dev in (a, b)]
    same = np.abs(hits[0] - hits[1]).max(axis=1) <= 1e-5 * scene.diagonal
    assert same.mean() >= 0.99, (a.name, b.name, int((~same).sum()))
    rmse = np.linalg.norm(images[1][same] - images[0][same]) / np.linalg.norm(images[0][same])
    # wspd-tiles decides visibility for whole pixel nodes: the devices' rounding can flip one
    # decision and with it a cluster for dozens of pixels (measured on lamp_city: 7.6e-3 with the
    # watertight traversal, 2.0e-3 before); without shared visibility it is held to the others'
    # tolerance
    tolerance = 1e-2 if method == "wspd-tiles" else 1e-3
    assert rmse <= tolerance, (a.name, b.name, rmse)
    if method == "wspd-tiles":
        images = [render(scene, dev, make_method(method, shared_visibility=False),
                         RenderSettings(vpl_count=1500, max_bounces=2, clamp=0.01, seed=0,
                                        resolution=res),
                         vpls=vpls, bvh=bvh).image.reshape(-1, 3) for dev in (a, b)]
        rmse = np.linalg.norm(images[1][same] - images[0][same]) / np.linalg.norm(images[0][same])
        assert rmse <= 1e-3, (a.name, b.name, rmse)


@pytest.mark.parametrize("method, spp", [("brute", 1), ("wspd", 1), ("lightcuts", 1),
                                         ("wspd-tiles", 1), ("lightcuts", 4), ("wspd-tiles", 4)])
def test_rendering_on_all_devices_at_once_equals_one_device(two_devices, method, spp):
    scene = load_scene(SCENES / "cornell_box.toml")
    bvh = build_bvh(scene.triangles)
    a = two_devices[0]
    vpls, _ = generate_vpls(upload_scene(a, scene, bvh),
                            RenderSettings(vpl_count=800, max_bounces=2, seed=0))
    kw = dict(settings=RenderSettings(vpl_count=800, max_bounces=2, clamp=0.01, seed=0,
                                      resolution=(48, 40), spp=spp),
              vpls=vpls, bvh=bvh)
    one = render(scene, a, make_method(method), **kw)
    both = render(scene, two_devices, make_method(method), **kw)
    rmse = np.linalg.norm(both.image - one.image) / np.linalg.norm(one.image)
    assert rmse <= 1e-3
    assert sum(d["pixels"] for d in both.stats["devices"]) == 48 * 40 * spp   # gather points
    assert len(both.stats["devices"]) == 2
