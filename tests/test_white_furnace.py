"""The white furnace (issue 39): a closed room whose every surface has one albedo rho and emits
Le toward the inside. The radiance everywhere is then known in closed form for each bounce
count: the camera sees Le, light reflected k times adds rho^k Le, and B light-path bounces give
Le (1 - rho^(B + 2)) / (1 - rho) (the gather point adds one reflection to the VPLs' B + 1
levels). A renderer that gains energy anywhere (a light path leaving below the geometric surface
and hitting the surface it left: issue 39, item 10) reads above it; one that loses it, below.

The room is a low-poly sphere (an icosphere of 80 faces), rendered by brute force over every VPL
with no clamp. With flat faces the closed form holds exactly (a point of a closed convex
polyhedron sees emitting faces over its whole hemisphere) and the image must match it within the
VPLs' noise. With smooth (radial) shading normals a cosine taken about the shading normal over
the geometric hemisphere sums to less than pi: energy is lost, never gained. (The gain of item
10's light paths, 0.07 % of the image here, is smaller than that loss, 0.24 %: this furnace bounds
the total; tests/test_file_formats.py's tilted floor catches item 10 itself.)"""
import numpy as np
import pytest

from wspd_cl.base.settings import RenderSettings
from wspd_cl.methods import make_method
from wspd_cl.pipeline.render import render
from wspd_cl.scene.loader import Camera, Scene
from wspd_cl.scene.surface import Surface

RHO, LE = 0.6, 1.0


def furnace(smooth: bool) -> Scene:
    """The icosphere of radius 1 about the origin, faces wound inward, every face of albedo RHO
    and emission LE; smooth: corner normals pointing to the centre."""
    import trimesh
    sphere = trimesh.creation.icosphere(subdivisions=1)
    tris = sphere.vertices[sphere.faces[:, ::-1]].astype(np.float32)     # inward winding
    n = len(tris)
    scene = Scene("furnace", tris, np.full((n, 3), RHO, np.float32), np.full((n, 3), LE, np.float32),
                  Camera((0.1, 0.05, 0.0), (1.0, 0.3, 0.2), fov=100.0),
                  RenderSettings(resolution=(16, 16)))
    if smooth:
        surface = Surface.plain(n)
        surface.normals[:] = -tris / np.linalg.norm(tris, axis=2, keepdims=True)
        scene.surface = surface
    return scene


def closed_form(bounces: int) -> float:
    return LE * (1 - RHO ** (bounces + 2)) / (1 - RHO)


@pytest.mark.parametrize("smooth", [False, True], ids=["flat", "smooth"])
def test_the_white_furnace_gains_no_energy(dev, smooth):
    """Brute force, 2 bounces, 3 seeds of 20,000 VPLs. Flat: no clamp, the closed form within
    1e-3 and the seeds' noise. Smooth: a clamp of 1e-3 (without one a VPL beside a gather point
    whose shading normals face each other makes a firefly of 10x the image in one pixel), at
    most the closed form and at least 97 % of it (measured: 99.76 %)."""
    bounces, clamp = 2, (1e-3 if smooth else 0.0)
    scene = furnace(smooth)
    if smooth:                                # the normals lean from the faces' by up to ...
        tris = scene.triangles.astype(np.float64)
        ng = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
        ng /= np.linalg.norm(ng, axis=1, keepdims=True)
        lean = np.degrees(np.arccos(np.einsum("ikj,ij->ik", scene.surface.normals, ng)))
        assert lean.max() > 10                # ... more than 10 degrees at the corners
    images = [render(scene, dev, make_method("brute"),
                     RenderSettings(vpl_count=20000, max_bounces=bounces, clamp=clamp, seed=seed,
                                    resolution=(16, 16))).image for seed in range(3)]
    means = np.array([im.mean() for im in images])
    mean, sem = means.mean(), means.std(ddof=1) / np.sqrt(len(means))
    want = closed_form(bounces)
    assert np.isfinite(images).all()
    assert mean <= want * (1 + 1e-3) + 4 * sem, (mean, want, sem)     # no energy gained
    if smooth:
        assert mean >= 0.97 * want, (mean, want)      # what shading normals lose is small
    else:
        assert abs(mean - want) <= want * 1e-3 + 4 * sem, (mean, want, sem)
