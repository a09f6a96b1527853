"""The path-traced truth: a scene converted to Mitsuba 3 and rendered with its `path` integrator,
so that pixels align with ours. Each pixel's samples go through its centre (pixel filter
"centre", the rays our camera shoots at --spp 1) or each through a uniformly random point of its
square footprint (pixel filter "box": the footprint's mean, what --spp > 1 estimates).

The conversion (docs/design.md, section 9, says why each choice is made): the same triangles,
one mesh per material (a PLY written by trimesh, face normals from the winding); each surface a
`twosided` `diffuse` BSDF with the same albedo (ours are two-sided Lambertian); each emitter a
one-sided `area` emitter with the same radiance on the side of the winding normal, keeping its
BSDF; a `perspective` sensor with the same pose and vertical fov; `path` with max_depth = B + 2
for B diffuse bounces and no Russian roulette. Mitsuba is an optional extra
(`pip install 'wspd-cl[truth]'`).

A scene with a `Surface` (wspd_cl/scene/surface.py) is converted with it; a scene without one is
converted exactly as above. One mesh per (albedo, emission, texture, kind, tint, ior, cutoff) and
per flat / smooth (a PLY written here: positions; per-corner shading normals with face_normals
false for smooth triangles, each triangle's normals turned to its winding side as our kernels
turn them, since Mitsuba emits, and enters glass, on the shading normal's side; texture
coordinates for textured ones). Textured diffuse: its `bitmap` is the texture decoded to linear
rgb times the albedo (the factor), written as a float EXR and read `raw` with `bilinear`
filtering and the texture's wrap mode, because our kernels interpolate decoded (linear) texels
and Mitsuba's bitmap has no factor. Mitsuba's bitmap puts v = 0 at the image's top row (row 0)
and its PLY loader keeps u, v as written, while our v = 0 is the bottom row: the image is
written upside down so that the coordinates go through unchanged. Mirror: a `twosided`
`conductor` of material `none` (reflects 100 %) with specular_reflectance = tint, so it
reflects tint about the shading normal on both sides, as ours. Glass: a `dielectric` (not two-
sided: it has an inside) with int_ior = ior, ext_ior = 1, specular_transmittance = tint. Mitsuba
scales radiance by (eta_i / eta_t)^2 on each refraction (the solid angle's compression) and our
kernels do not; the factors cancel along a path that enters and leaves glass (a closed glass
object seen and lit from outside) but not where a path ends behind one interface only (a
diffuse surface inside glass, a lone glass sheet's one side). Alpha cut-outs: a `mask` around
the diffuse BSDF whose opacity is 1 where our bilinear alpha reaches the cutoff, 0 elsewhere,
sampled 4 x 4 per texel and looked up nearest.

Path depth with mirrors, glass or cut-outs: our camera rays follow up to MAX_SPECULAR_DEPTH = 8
specular bounces before their first diffuse hit, light paths pass mirrors, glass and cut-out holes
without counting them as bounces, and B bounces are B diffuse ones; `path`'s one max_depth cannot
count the two kinds apart, so such scenes are rendered with the diffuse-depth path tracer of
wspd_cl/truth/integrator.py instead (at most B + 1 diffuse vertices, next-event estimation at
each, emitters seen through delta bounces). Caustics (light reaching a diffuse surface through
glass or off a mirror, seen from there directly) are in that truth but not in a VPL renderer's
direct light.

The fastest variant available is used: `llvm_ad_rgb` (vectorised, every core) needs the
system's LLVM (Debian's libllvm19); it is probed once per process in a subprocess, because an
unusable LLVM aborts the process rather than raising. Otherwise `scalar_rgb`, much slower.
"""
from __future__ import annotations

import functools
import hashlib
import itertools
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..device import kernel_constants
from ..base.errors import UserError
from ..scene.loader import Scene
from ..scene.surface import DIFFUSE, GLASS, MIRROR, WRAP_NAMES

# the specular bounces our kernels follow at most (kernels/include/surface.h)
MAX_SPECULAR_DEPTH = kernel_constants.MAX_SPECULAR_DEPTH

FAST_VARIANT, SLOW_VARIANT = "llvm_ad_rgb", "scalar_rgb"
LLVM_LIBRARIES = ("libLLVM.so.19.1", "libLLVM-19.so", "libLLVM-18.so", "libLLVM-17.so",
                  "libLLVM-16.so", "libLLVM-15.so")
LIBRARY_DIRS = ("/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib64", "/usr/lib")
SAMPLES_PER_LAUNCH = 1 << 22     # pixel samples traced together by the vectorised variant
PIXEL_FILTERS = ("centre", "box")   # where a pixel's samples cross the image plane


def require_mitsuba():
    """The mitsuba module, or a one-line error naming the extra to install."""
    try:
        import mitsuba
    except ImportError:
        raise UserError("the path-traced truth needs Mitsuba 3: pip install 'wspd-cl[truth]'") from None
    return mitsuba


_PROBE = """
import mitsuba as mi
mi.set_variant("llvm_ad_rgb")
scene = mi.load_dict({"type": "scene", "integrator": {"type": "path"}, "s": {"type": "sphere"},
                      "e": {"type": "constant"},
                      "c": {"type": "perspective", "film": {"type": "hdrfilm", "width": 8, "height": 8}}})
img = mi.render(scene, spp=1)
print(float(mi.TensorXf(img).numpy().mean()))
"""


def _llvm_library() -> str | None:
    """A system LLVM that Dr.Jit can use ($DRJIT_LIBLLVM_PATH first), or None."""
    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return os.environ["DRJIT_LIBLLVM_PATH"]
    for folder in LIBRARY_DIRS:
        for name in LLVM_LIBRARIES:
            if (Path(folder) / name).is_file():
                return str(Path(folder) / name)
    return None


@functools.lru_cache(maxsize=1)
def choose_variant() -> tuple[str, str]:
    """(variant, why): `llvm_ad_rgb` when a probe render in a subprocess succeeds, else
    `scalar_rgb` with the reason. Sets DRJIT_LIBLLVM_PATH for this process when it found the
    library itself (Dr.Jit's own search may pick an older LLVM it cannot use)."""
    require_mitsuba()
    forced = os.environ.get("WSPD_CL_MITSUBA_VARIANT")
    if forced:
        if forced not in (FAST_VARIANT, SLOW_VARIANT):
            raise UserError(f"WSPD_CL_MITSUBA_VARIANT={forced}: use {FAST_VARIANT} or {SLOW_VARIANT}")
        return forced, "set by WSPD_CL_MITSUBA_VARIANT"
    library = _llvm_library()
    if library is None:
        return SLOW_VARIANT, ("no LLVM 15-19 library found for Mitsuba's llvm_ad_rgb variant "
                              "(Debian: apt-get install libllvm19)")
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=library)
    try:
        probe = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                               text=True, timeout=300)
        ok = probe.returncode == 0
        detail = (probe.stderr.strip().splitlines() or [f"exit status {probe.returncode}"])[-1]
    except subprocess.TimeoutExpired:
        ok, detail = False, "the probe render timed out"
    if not ok:
        return SLOW_VARIANT, f"Mitsuba's llvm_ad_rgb variant fails with {library} ({detail})"
    os.environ["DRJIT_LIBLLVM_PATH"] = library
    return FAST_VARIANT, f"LLVM from {library}"


# --------------------------------------------------------------------------- conversion

def material_groups(scene: Scene) -> list[np.ndarray]:
    """Triangle indices of each distinct (albedo, emission) pair, in order of first use; for a
    scene with a surface, of each distinct (albedo, emission, texture, kind, tint, ior, smooth)
    (texture only for diffuse triangles; smooth: whether it has shading normals)."""
    keys = np.concatenate([scene.albedo, scene.emission], axis=1)
    if scene.surface is not None:
        keys = np.concatenate([keys.astype(np.float64), _surface_keys(scene.surface)], axis=1)
    _, first, inverse, counts = np.unique(keys, axis=0, return_index=True, return_inverse=True,
                                          return_counts=True)
    groups = np.split(np.argsort(inverse.ravel(), kind="stable"), np.cumsum(counts)[:-1])
    return [groups[g] for g in np.argsort(first)]


def _surface_keys(surface) -> np.ndarray:
    """(n, 9) float64: per triangle (texture, kind, tint (3), ior, smooth, alpha cutoff,
    single-sided)."""
    texture = np.where(surface.kind == DIFFUSE, surface.texture, -1)
    smooth = surface.normals.any(axis=(1, 2))
    cutoff = np.where(texture >= 0, surface.alpha_cutoff, 0)
    return np.column_stack([texture, surface.kind, surface.tint, surface.ior,
                            smooth, cutoff, surface.single_sided]).astype(np.float64)


def write_ply(path: Path, vertices: np.ndarray, normals: np.ndarray | None = None,
              uv: np.ndarray | None = None) -> None:
    """A binary PLY of len(vertices) / 3 separate triangles (corners 3i, 3i + 1, 3i + 2):
    float32 positions x y z, and where given normals nx ny nz and texture coordinates u v
    per corner ((m, 3) and (m, 2))."""
    columns = [("x", vertices[:, 0]), ("y", vertices[:, 1]), ("z", vertices[:, 2])]
    if normals is not None:
        columns += [("nx", normals[:, 0]), ("ny", normals[:, 1]), ("nz", normals[:, 2])]
    if uv is not None:
        columns += [("u", uv[:, 0]), ("v", uv[:, 1])]
    table = np.empty(len(vertices), dtype=[(name, "<f4") for name, _ in columns])
    for name, values in columns:
        table[name] = values
    faces = np.empty(len(vertices) // 3, dtype=[("count", "u1"), ("corners", "<i4", (3,))])
    faces["count"] = 3
    faces["corners"] = np.arange(len(vertices)).reshape(-1, 3)
    header = ("ply\nformat binary_little_endian 1.0\n"
              f"element vertex {len(vertices)}\n"
              + "".join(f"property float {name}\n" for name, _ in columns)
              + f"element face {len(faces)}\nproperty list uchar int vertex_indices\n"
              "end_header\n")
    Path(path).write_bytes(header.encode("ascii") + table.tobytes() + faces.tobytes())


def facing_normals(triangles: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(k, 3, 3) float32: each triangle's corner normals, negated where their sum (the shading
    normal at the centroid) points away from the winding normal (our kernels turn the
    interpolated normal to the winding side; Mitsuba emits and enters glass on its side)."""
    t = triangles.astype(np.float64)
    winding = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    away = np.einsum("ij,ij->i", normals.sum(axis=1).astype(np.float64), winding) < 0
    return np.where(away[:, None, None], -normals, normals).astype(np.float32)


def needs_diffuse_depth_tracer(scene: Scene) -> bool:
    """Whether any triangle of scene is a mirror or glass, has a cut-out (Mitsuba counts a
    ray's crossing of a `mask`'s hole as a bounce; ours pass through holes without one) or is
    single-sided (camera paths pass through its back; `path` cannot)."""
    return scene.surface is not None and bool((scene.surface.kind != DIFFUSE).any()
                                              or scene.surface.has_cutouts
                                              or scene.surface.single_sided.any())


def integrator_dict(scene: Scene, max_bounces: int) -> dict:
    """Mitsuba's integrator for max_bounces diffuse bounces: `path` with max_depth = B + 2 and
    no Russian roulette; for a scene with mirrors, glass, cut-outs or single-sided triangles
    (needs_diffuse_depth_tracer), the diffuse-depth path
    tracer of wspd_cl/truth/integrator.py (B + 1 diffuse vertices, MAX_SPECULAR_DEPTH delta
    bounces in a row), since `path`'s one depth cannot count the two apart."""
    if needs_diffuse_depth_tracer(scene):
        from .integrator import NAME        # registered by MitsubaTruth (register())
        return {"type": NAME, "max_diffuse": max_bounces + 1,
                "max_specular": MAX_SPECULAR_DEPTH}
    depth = max_bounces + 2
    return {"type": "path", "max_depth": depth, "rr_depth": depth + 1, "hide_emitters": False}


def _surface_shape(scene: Scene, g: int, tris: np.ndarray, folder: Path) -> dict:
    """The Mitsuba shape of material group g (triangles tris) of a scene with a surface."""
    from ..images.files import write_image

    surface = scene.surface
    t0 = tris[0]
    kind, texture = int(surface.kind[t0]), int(surface.texture[t0])
    smooth = bool(surface.normals[t0].any())
    textured = kind == DIFFUSE and texture >= 0
    vertices = scene.triangles[tris].reshape(-1, 3)
    normals = (facing_normals(scene.triangles[tris], surface.normals[tris]).reshape(-1, 3)
               if smooth else None)
    uv = surface.uv[tris].reshape(-1, 2) if textured else None
    path = folder / f"material_{g}.ply"
    write_ply(path, vertices, normals, uv)
    albedo, tint = scene.albedo[t0], surface.tint[t0]
    if kind == MIRROR:
        bsdf = {"type": "twosided",
                "bsdf": {"type": "conductor", "material": "none",
                         "specular_reflectance": {"type": "rgb", "value": tint.tolist()}}}
    elif kind == GLASS:
        bsdf = {"type": "dielectric", "int_ior": float(surface.ior[t0]), "ext_ior": 1.0,
                "specular_transmittance": {"type": "rgb", "value": tint.tolist()}}
    else:
        reflectance = {"type": "rgb", "value": albedo.tolist()}
        if textured:
            tex = surface.textures[texture]
            image_path = folder / f"material_{g}_texture.exr"
            # upside down: Mitsuba's v = 0 is row 0 (the top), ours the bottom row
            write_image(image_path, tex.linear_rgb()[::-1] * albedo)
            reflectance = {"type": "bitmap", "filename": str(image_path), "raw": True,
                           "filter_type": "bilinear", "wrap_mode": mitsuba_wrap(tex)}
        bsdf = {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": reflectance}}
        if textured and surface.alpha_cutoff[t0] > 0:
            bsdf = {"type": "mask", "bsdf": bsdf,
                    "opacity": _cutout_opacity(surface.textures[texture],
                                               float(surface.alpha_cutoff[t0]),
                                               folder / f"material_{g}_opacity.exr")}
    return {"type": "ply", "filename": str(path), "face_normals": not smooth, "bsdf": bsdf}


CUTOUT_SUPERSAMPLING = 4      # opacity texels per texture texel, each way


def _cutout_opacity(tex, cutoff: float, path: Path) -> dict:
    """A `mask`'s opacity for a cut-out: 1 where our bilinear alpha (Texture.lookup) is at or
    above cutoff, else 0, sampled at CUTOUT_SUPERSAMPLING^2 points per texel and looked up
    nearest (Mitsuba's mask would otherwise blend a fractional opacity)."""
    from ..images.files import write_image

    k = CUTOUT_SUPERSAMPLING
    w, h = tex.width * k, tex.height * k
    y, x = np.mgrid[0:h, 0:w]
    uv = np.column_stack([(x.ravel() + 0.5) / w, (y.ravel() + 0.5) / h])   # row 0: v = 0,
    solid = (tex.lookup(uv)[:, 3] >= cutoff).astype(np.float32).reshape(h, w)  # as Mitsuba's
    write_image(path, np.repeat(solid[..., None], 3, axis=2))
    return {"type": "bitmap", "filename": str(path), "raw": True, "filter_type": "nearest",
            "wrap_mode": mitsuba_wrap(tex)}


def mitsuba_wrap(tex) -> str:
    """Mitsuba's bitmap wrap_mode of a texture ("repeat", "clamp", "mirror"): one mode for both
    axes, so a texture whose axes wrap differently is a UserError naming it."""
    if tex.wrap_u != tex.wrap_v:
        raise UserError(f"{tex.source}: the texture wraps {WRAP_NAMES[tex.wrap_u]} in u and "
                        f"{WRAP_NAMES[tex.wrap_v]} in v; Mitsuba's bitmap takes one mode for both")
    return WRAP_NAMES[tex.wrap_u]


def mitsuba_scene_dict(scene: Scene, max_bounces: int, resolution: tuple[int, int],
                       folder: Path) -> dict:
    """The scene as a dict for mitsuba.load_dict; its meshes (and textures) are written into
    folder (which must outlive the load). Call after mitsuba.set_variant."""
    import mitsuba as mi
    import trimesh

    width, height = resolution
    cam = scene.camera
    d = {"type": "scene",
         "integrator": integrator_dict(scene, max_bounces),
         "sensor": {"type": "perspective", "fov_axis": "y", "fov": float(cam.fov),
                    "near_clip": 1e-6 * scene.diagonal, "far_clip": 1e3 * scene.diagonal,
                    "to_world": mi.ScalarTransform4f().look_at(
                        origin=list(map(float, cam.position)), target=list(map(float, cam.look_at)),
                        up=list(map(float, cam.up))),
                    "film": {"type": "hdrfilm", "width": width, "height": height,
                             "pixel_format": "rgb", "rfilter": {"type": "box"}}}}
    for g, tris in enumerate(material_groups(scene)):
        emission = scene.emission[tris[0]]
        if scene.surface is None:
            vertices = scene.triangles[tris].reshape(-1, 3).astype(np.float64)
            faces = np.arange(len(vertices)).reshape(-1, 3)
            path = folder / f"material_{g}.ply"
            trimesh.Trimesh(vertices, faces, process=False).export(path)
            albedo = scene.albedo[tris[0]]
            shape = {"type": "ply", "filename": str(path), "face_normals": True,
                     "bsdf": {"type": "twosided",
                              "bsdf": {"type": "diffuse",
                                       "reflectance": {"type": "rgb", "value": albedo.tolist()}}}}
        else:
            shape = _surface_shape(scene, g, tris, folder)
        if (emission > 0).any():
            shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": emission.tolist()}}
        d[f"material_{g}"] = shape
    return d


def sample_positions(pix: np.ndarray, width: int, height: int, pixel_filter: str,
                     rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(u, v): (len(pix),) float32 film positions in [0, 1) (u rightwards, v downwards) of one
    sample per entry of pix (row-major pixel indices from the top, repeated for several
    samples of a pixel). "centre": the pixel's centre, ((x + 0.5) / width, (y + 0.5) / height);
    "box": ((x + r1) / width, (y + r2) / height), r1, r2 uniform in [0, 1) drawn from rng
    independently per entry (rng unused by "centre")."""
    x, y = pix % width, pix // width
    if pixel_filter == "centre":
        rx = ry = 0.5
    elif pixel_filter == "box":
        rx, ry = rng.random((2, len(pix)))
    else:
        raise ValueError(f"pixel filter {pixel_filter!r}: use one of {', '.join(PIXEL_FILTERS)}")
    u = ((x + rx) / width).astype(np.float32)
    v = ((y + ry) / height).astype(np.float32)
    if pixel_filter == "box":       # float32 rounding may carry (x + r1) / width onto x + 1's edge
        u = np.minimum(u, np.nextafter(((x + 1) / width).astype(np.float32), np.float32(0)))
        v = np.minimum(v, np.nextafter(((y + 1) / height).astype(np.float32), np.float32(0)))
    return u, v


@dataclass
class Truth:
    """image: (height, width, 3) float32 linear radiance, the mean of spp samples per pixel
    through the pixel's centre or its footprint (pixel_filter, one of PIXEL_FILTERS);
    noise: relative RMSE of image against the exact solution, estimated from the means a, b of
    its two independent halves of spp / 2 samples each (|a - b| / 2 |image|: each half has
    twice the image's variance); seconds: render wall
    time (the scene loaded, the kernels compiled); variant: the Mitsuba variant."""
    image: np.ndarray
    noise: float
    seconds: float
    spp: int
    max_bounces: int
    variant: str
    pixel_filter: str = "centre"

    def stats(self) -> dict:
        return {"spp": self.spp, "max_bounces": self.max_bounces, "noise": self.noise,
                "render_s": self.seconds, "variant": self.variant,
                "pixel_filter": self.pixel_filter}

    @classmethod
    def from_stats(cls, image: np.ndarray, stats: dict) -> "Truth":
        """A cached truth; stats written before pixel filters existed are "centre"."""
        return cls(image, stats["noise"], stats["render_s"], stats["spp"], stats["max_bounces"],
                   stats["variant"], stats.get("pixel_filter", "centre"))


def truth_key(scene: Scene, resolution, spp: int, max_bounces: int, seed: int, variant: str,
              pixel_filter: str = "centre") -> str:
    """The cache key of a truth: the scene's arrays (and its surface's, where it has one) and
    camera, the settings, the variant, Mitsuba's version and the sources of this module and
    the integrator (a changed conversion or tracer makes entries stale).
    The pixel filter enters only when it is not "centre" (so centre keys hash what they did)."""
    import mitsuba as mi
    h = hashlib.sha256()
    for a in (scene.triangles, scene.albedo, scene.emission):
        h.update(np.ascontiguousarray(a).tobytes())
    if scene.surface is not None:
        sf = scene.surface
        for name in sf.PER_TRIANGLE:
            h.update(np.ascontiguousarray(getattr(sf, name)).tobytes())
        for t in sf.textures:
            h.update(repr((t.texels.shape, t.wrap)).encode())
            h.update(np.ascontiguousarray(t.texels).tobytes())
    settings = (scene.camera, tuple(resolution), spp, max_bounces, seed, variant, mi.__version__)
    if pixel_filter != "centre":
        settings += (pixel_filter,)
    h.update(repr(settings).encode())
    h.update(Path(__file__).read_bytes())
    h.update((Path(__file__).parent / "integrator.py").read_bytes())
    return h.hexdigest()[:32]


class MitsubaTruth:
    """A scene loaded into Mitsuba once, rendered at any spp with the rays of pixel_filter
    (see sample_positions): `__call__(spp, seed)` -> Truth. The samples of each pixel are split
    into two halves with independent seeds (whose difference estimates the noise)."""

    def __init__(self, scene: Scene, resolution: tuple[int, int], max_bounces: int,
                 pixel_filter: str = "centre"):
        if pixel_filter not in PIXEL_FILTERS:
            raise UserError(f"pixel filter {pixel_filter!r}: use one of {', '.join(PIXEL_FILTERS)}")
        mi = require_mitsuba()
        self.variant, _ = choose_variant()
        mi.set_variant(self.variant)
        from .integrator import register
        register()
        self.resolution, self.max_bounces = tuple(resolution), max_bounces
        self.pixel_filter = pixel_filter
        self.groups = material_groups(scene)
        with tempfile.TemporaryDirectory(prefix="wspd-cl-truth-") as folder:
            self.mscene = mi.load_dict(mitsuba_scene_dict(scene, max_bounces, resolution,
                                                          Path(folder)))
        self.sensor = self.mscene.sensors()[0]
        self.integrator = self.mscene.integrator()
        single = {f"material_{g}" for g, tris in enumerate(self.groups)
                  if scene.surface is not None and scene.surface.single_sided[tris[0]]}
        if single:                          # the diffuse-depth tracer's (integrator_dict)
            self.integrator.single_sided = [mi.ShapePtr(s) if self.vectorised else s
                                            for s in self.mscene.shapes() if s.id() in single]
        self.mi = mi

    @property
    def vectorised(self) -> bool:
        return self.variant != SLOW_VARIANT

    def _rays(self, u: np.ndarray, v: np.ndarray):
        """The sensor's rays through film positions (u, v) ((n,) float32 each, see
        sample_positions): one Ray3f of n lanes (vectorised variants) or a list of n Ray3f
        (scalar)."""
        mi = self.mi
        if self.vectorised:
            ray, _ = self.sensor.sample_ray(0.0, 0.5, mi.Point2f(mi.Float(u), mi.Float(v)),
                                            mi.Point2f(0.5, 0.5))
            return ray
        return [self.sensor.sample_ray(0.0, 0.5, mi.Point2f(float(a), float(b)),
                                       mi.Point2f(0.5, 0.5))[0] for a, b in zip(u, v)]

    def _centre_rays(self):
        """The rays through every pixel's centre, row-major from the top (as _rays)."""
        width, height = self.resolution
        return self._rays(*sample_positions(np.arange(width * height), width, height, "centre"))

    def camera_rays(self) -> tuple[np.ndarray, np.ndarray]:
        """(n, 3) float64 origins and unit directions of the sensor's pixel-centre rays,
        row-major from the top (compare render.camera_rays), whatever the pixel filter."""
        rays = self._centre_rays()
        if self.vectorised:
            o = np.stack([np.asarray(c, dtype=np.float64) for c in rays.o], axis=1)
            d = np.stack([np.asarray(c, dtype=np.float64) for c in rays.d], axis=1)
        else:
            o = np.array([list(r.o) for r in rays], dtype=np.float64)
            d = np.array([list(r.d) for r in rays], dtype=np.float64)
        return o, d

    def primary_hits(self) -> np.ndarray:
        """(n,) int64: the scene triangle each pixel-centre ray hits first in Mitsuba (-1: none)."""
        mi = self.mi
        width, height = self.resolution
        rays = self._centre_rays()
        ids = {f"material_{g}": tris for g, tris in enumerate(self.groups)}
        if not self.vectorised:
            out = []
            for r in rays:
                si = self.mscene.ray_intersect(r)
                out.append(ids[si.shape.id()][si.prim_index] if si.is_valid() else -1)
            return np.array(out, dtype=np.int64)
        si = self.mscene.ray_intersect(rays)
        out = np.full(width * height, -1, np.int64)
        prim = np.asarray(si.prim_index).astype(np.int64)
        for shape in self.mscene.shapes():
            mine = np.asarray(si.shape == mi.ShapePtr(shape)) & np.asarray(si.is_valid())
            out[mine] = ids[shape.id()][prim[mine]]
        return out

    def _radiance(self, seed: int, spp: int, bar) -> np.ndarray:
        """(n_pixels, 3) float64: the sum of spp samples per pixel, seeded with seed (Mitsuba's
        sampler and, for the box filter, numpy's film positions)."""
        mi = self.mi
        width, height = self.resolution
        n = width * height
        total = np.zeros((n, 3))
        sampler = mi.load_dict({"type": "independent"})
        if not self.vectorised:
            sampler.seed(seed)
            if self.pixel_filter == "centre":      # one ray per pixel, traced spp times
                rays = (itertools.repeat(ray, spp) for ray in self._centre_rays())
            else:
                rng = np.random.default_rng(seed)
                rays = (self._rays(*sample_positions(np.full(spp, p), width, height,
                                                     self.pixel_filter, rng)) for p in range(n))
            for p, pixel_rays in enumerate(rays):
                for ray in pixel_rays:
                    spec, _, _ = self.integrator.sample(self.mscene, sampler, ray)
                    sampler.advance()
                    total[p] += list(spec)
                bar.update(spp)
            return total
        step = max(1, SAMPLES_PER_LAUNCH // spp)         # pixels per launch
        for launch, start in enumerate(range(0, n, step)):
            pix = np.repeat(np.arange(start, min(n, start + step)), spp)
            sampler.seed(seed * 1_000_003 + launch, len(pix))
            u, v = sample_positions(pix, width, height, self.pixel_filter,
                                    np.random.default_rng((seed, launch)))
            spec, _, _ = self.integrator.sample(self.mscene, sampler, self._rays(u, v))
            rgb = np.stack([np.asarray(c, dtype=np.float64) for c in spec], axis=1)
            total[start:start + len(pix) // spp] = rgb.reshape(-1, spp, 3).sum(axis=1)
            bar.update(len(pix))
        return total

    def __call__(self, spp: int, seed: int = 0, progress: bool = False) -> Truth:
        from ..base.progress import progress_bar
        if spp < 2:
            raise UserError(f"--spp {spp}: the truth needs at least 2 samples per pixel")
        width, height = self.resolution
        half = spp // 2
        t0 = time.perf_counter()
        with progress_bar(total=width * height * 2 * half, unit="sample", unit_scale=True,
                  disable=not progress, leave=False, desc=f"mitsuba {self.variant}") as bar:
            a = self._radiance(2 * seed, half, bar)
            b = self._radiance(2 * seed + 1, half, bar)
        seconds = time.perf_counter() - t0
        image = (a + b) / (2 * half)
        norm = float(np.linalg.norm(image))
        noise = float(np.linalg.norm(a - b)) / half / (2 * norm) if norm > 0 else 0.0
        return Truth(image.reshape(height, width, 3).astype(np.float32), noise, seconds,
                     2 * half, self.max_bounces, self.variant, self.pixel_filter)


def render_truth(scene: Scene, resolution, spp: int, max_bounces: int, seed: int = 0,
                 cache_folder: Path | None = None, progress: bool = False,
                 pixel_filter: str = "centre") -> tuple[Truth, bool]:
    """The truth of scene with pixel_filter (one of PIXEL_FILTERS), from the cache when it
    holds it (cache_folder None: no cache). Returns (truth, whether it came from the cache).
    spp is rounded down to an even count."""
    from ..images.cache import ReferenceCache
    cache = ReferenceCache(cache_folder)
    variant, _ = choose_variant()
    key = truth_key(scene, resolution, spp // 2 * 2, max_bounces, seed, variant, pixel_filter)
    hit = cache.load(key)
    if hit is not None:
        return Truth.from_stats(*hit), True
    truth = MitsubaTruth(scene, resolution, max_bounces, pixel_filter)(spp, seed, progress)
    cache.store(key, truth.image, truth.stats())
    return truth, False
