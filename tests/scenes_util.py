"""Small scenes built in code for kernel tests (quad and box are the stress scenes' own)."""
import sys
from pathlib import Path

import numpy as np

from wspd_cl.scene.loader import Camera, RenderSettings, Scene

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scenes" / "stress"))
from make_stress import box, quad  # noqa: E402,F401  (the generator of scenes/stress)


def make_scene(parts, camera, name="test", resolution=(32, 32)):
    """parts: list of (triangles (k, 3, 3), albedo (3,), emission (3,))."""
    tris = np.concatenate([p[0] for p in parts]).astype(np.float32)
    albedo = np.concatenate([np.tile(p[1], (len(p[0]), 1)) for p in parts]).astype(np.float32)
    emis = np.concatenate([np.tile(p[2], (len(p[0]), 1)) for p in parts]).astype(np.float32)
    return Scene(name, tris, albedo, emis, camera, RenderSettings(resolution=resolution))


def occluder_scene():
    """A floor lit by a small downward light and a wall lamp, with a floating box casting a shadow and a wall."""
    floor = quad([0, 0, 0], [2, 0, 0], [0, 0, 2], flip=True)      # normal +y
    light = quad([0.3, 2.0, 0.2], [0.25, 0, 0], [0, 0, 0.25])      # normal -y
    blocker = box([-0.5, 0.6, -0.4], [0.3, 0.9, 0.4])
    wall = quad([-1.5, 1, 0], [0, 0, 2], [0, 1, 0])                # normal -x (two-sided)
    lamp = quad([-1.45, 1.2, 0.8], [0, 0.2, 0], [0, 0, 0.2])       # normal +x, faces the camera
    return make_scene([(floor, (0.7, 0.7, 0.7), (0, 0, 0)),
                       (light, (0.5, 0.5, 0.5), (10, 9, 8)),
                       (lamp, (0.5, 0.5, 0.5), (3, 3, 3)),
                       (blocker, (0.3, 0.6, 0.2), (0, 0, 0)),
                       (wall, (0.8, 0.2, 0.2), (0, 0, 0))],
                      Camera((0.5, 3.5, 3.5), (0, 0.3, 0), fov=50.0))


def closed_box_scene(albedo=0.5):
    """A closed cube (inward normals, uniform albedo) with an emitter quad below its ceiling."""
    room = box([-1, -1, -1], [1, 1, 1], inward=True)
    light = quad([0, 0.95, 0], [0.3, 0, 0], [0, 0, 0.3])           # normal -y
    return make_scene([(room, (albedo,) * 3, (0, 0, 0)), (light, (albedo,) * 3, (5, 5, 5))],
                      Camera((0, 0, 0.9), (0, 0, 0)))


def open_floor_with_vpls(n=3000, seed=2):
    """A floor (normal +y) seen from above with nothing to occlude it, and n VPLs above it facing
    mostly down, of intensities spread over three decades: (scene, VPLs) for the error-bound
    tests (with visibility 1 everywhere, a pixel's error is at most its cut's bounds)."""
    from wspd_cl.tracing.vpls import VPLs
    rng = np.random.default_rng(seed)
    floor = quad([0, 0, 0], [1, 0, 0], [0, 0, 1], flip=True)                  # normal +y
    lamp = quad([0, -1, 0], [0.01, 0, 0], [0, 0, 0.01])                       # below, unseen
    scene = make_scene([(floor, (0.7, 0.6, 0.5), (0, 0, 0)), (lamp, (0, 0, 0), (1, 1, 1))],
                       Camera((0, 1.5, 0.01), (0, 0, 0)), resolution=(32, 32))
    pos = np.c_[rng.uniform(-1.5, 1.5, n), rng.uniform(0.05, 1.0, n), rng.uniform(-1.5, 1.5, n)]
    nrm = rng.normal(size=(n, 3)) + [0, -1.0, 0]
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    return scene, VPLs.from_arrays(pos, rng.random((n, 3)) ** 3 + 0.01, nrm)


def random_shading_points(scene, k, rng):
    """k random points inside the scene's bounding box with random unit normals: (k, 3) each,
    for testing bounds at arbitrary receivers."""
    lo, hi = scene.bounds
    points = lo + rng.random((k, 3)) * (hi - lo)
    normals = rng.normal(size=(k, 3))
    return points, normals / np.linalg.norm(normals, axis=1, keepdims=True)
