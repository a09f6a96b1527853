"""VPL generation kernel: VPLs on surfaces, normals, energy, determinism."""
import numpy as np
import pytest

from conftest import SCENES
from reference import point_triangle_distance
from scenes_util import closed_box_scene
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.base.settings import RenderSettings
from wspd_cl.tracing.packed_scene import upload_scene
from wspd_cl.scene.loader import load_scene
from wspd_cl.tracing.vpls import VPLs, generate_vpls


def _generate(dev, scene, count, bounces=2, seed=0):
    dscene = upload_scene(dev, scene, build_bvh(scene.triangles))
    return generate_vpls(dscene,
                         RenderSettings(vpl_count=count, max_bounces=bounces, seed=seed))[0]


@pytest.fixture(scope="module")
def cornell():
    return load_scene(SCENES / "cornell_box.toml")


def test_vpls_lie_on_surfaces_with_matching_normals(dev, cornell):
    vpls = _generate(dev, cornell, 3000)
    assert len(vpls) == 3000
    d = point_triangle_distance(vpls.position[:, :3], cornell.triangles)
    assert (d.min(axis=1) <= 1e-4 * cornell.diagonal).all()
    tri = cornell.triangles.astype(np.float64)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    cos = vpls.normal[:, :3] @ n.T                               # (vpls, triangles)
    near = d <= 1e-4 * cornell.diagonal
    # the normal is that of a triangle the VPL lies on (either side, surfaces are two-sided)
    assert (near & (np.abs(cos) > 0.9999)).any(axis=1).all()
    # direct VPLs lie on an emitter and face along its winding normal
    direct = vpls.position[:, 3] == 0
    on_emitter_front = near & (cos > 0.9999) & cornell.emitter_mask[None, :]
    assert on_emitter_front[direct].any(axis=1).all()
    assert (vpls.intensity[:, :3] >= 0).all() and np.isfinite(vpls.intensity).all()
    bounce = vpls.position[:, 3]
    assert set(np.unique(bounce)) <= {0.0, 1.0, 2.0} and (bounce > 0).any()


@pytest.mark.parametrize("scene_file", ["cornell_box.toml", "sphere_hall.toml"])
def test_direct_vpls_carry_the_emitted_power(dev, scene_file):
    scene = load_scene(SCENES / scene_file)
    vpls = _generate(dev, scene, 8000)
    direct = vpls.position[:, 3] == 0
    assert direct.sum() == vpls.n_paths
    power = np.pi * vpls.intensity[direct, :3].astype(np.float64).sum(axis=0)
    np.testing.assert_allclose(power, scene.emitted_power(), rtol=0.01)


def test_energy_per_bounce_in_a_closed_box(dev):
    """Every path stays inside a closed box of albedo rho: bounce k carries rho^k of the power."""
    rho = 0.5
    scene = closed_box_scene(rho)
    vpls = _generate(dev, scene, 6000, bounces=3)
    bounce = vpls.position[:, 3]
    full = vpls.n_paths
    for k in range(4):
        sel = bounce == k
        assert sel.sum() >= full - 2          # the last path may be cut short by the VPL budget
        power = np.pi * vpls.intensity[sel, :3].astype(np.float64).sum(axis=0)
        np.testing.assert_allclose(power, scene.emitted_power() * rho**k * sel.sum() / full,
                                   rtol=1e-3)


def test_same_seed_same_vpls(dev, cornell):
    a, b = _generate(dev, cornell, 2000, seed=5), _generate(dev, cornell, 2000, seed=5)
    c = _generate(dev, cornell, 2000, seed=6)
    for key in ("position", "normal", "intensity"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    assert not np.array_equal(a.position, c.position)
    # paths do not depend on how many are drawn: a smaller set is a prefix of a larger one
    big = _generate(dev, cornell, 5000, seed=5)
    np.testing.assert_array_equal(big.position[:1000], a.position[:1000])


def test_vpl_file_round_trip(dev, cornell, tmp_path):
    vpls = _generate(dev, cornell, 500)
    vpls.save(tmp_path / "v.npz")
    back = VPLs.load(tmp_path / "v.npz")
    for key in ("position", "normal", "intensity"):
        np.testing.assert_array_equal(getattr(vpls, key), getattr(back, key))
    assert (back.n_paths, back.seed, back.max_bounces) == (vpls.n_paths, 0, 2)
