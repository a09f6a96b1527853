"""Scenes: a TOML file over standard mesh files, or a bare mesh file, loaded into flat arrays.

The scene format is documented in docs/scene-format.md. Everything is modelled as the scenes
need it and no more: Lambertian surfaces (two-sided), optionally textured, cut out or smooth
shaded, perfect mirrors and smooth glass (wspd_cl/scene/surface.py), emissive triangles (one-sided,
emitting on the side of their winding normal) and a pinhole camera.
"""
from __future__ import annotations

import io
import math
import tomllib
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..base.errors import UserError
from ..base.settings import RenderSettings
from .materials import (DEFAULT_ALBEDO, Dropped, check_required_extensions, file_normals,
                        gltf_json, gltf_primitives, gltf_surface, mtl_files, mtl_surface,
                        parse_mtl, say_gltf_geometry)
from .mesh_files import SNIFF_BYTES, SUFFIX_FORMATS, canonical_obj, check_contents, ply_face_colors
from .surface import DIFFUSE, Surface

MESH_SUFFIXES = set(SUFFIX_FORMATS)


@dataclass(frozen=True)
class Camera:
    """Pinhole camera: position and look_at in scene units, up vector, vertical fov in degrees."""
    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    fov: float = 45.0


@dataclass
class Scene:
    """A loaded scene.

    triangles: (n, 3, 3) float32, world-space vertices of each triangle
    albedo:    (n, 3) float32, Lambertian reflectance in [0, 1]
    emission:  (n, 3) float32, emitted radiance (>= 0) on the side of the winding normal
    settings: the render settings the file gives (base/settings.py: VPLs, bounces, clamp,
              seed, resolution, spp), checked
    surface: textures, shading normals, cut-outs, mirrors and glass per triangle
             (wspd_cl/scene/surface.py); None where every triangle is flat, plain and diffuse
    """
    name: str
    triangles: np.ndarray
    albedo: np.ndarray
    emission: np.ndarray
    camera: Camera
    settings: RenderSettings = field(default_factory=RenderSettings)
    surface: Surface | None = None

    @property
    def resolution(self) -> tuple[int, int]:
        """(width, height) in pixels: the settings'."""
        return self.settings.resolution

    @property
    def spp(self) -> int:
        """Gather points per pixel: the settings'."""
        return self.settings.spp

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) float64 corners of the bounding box."""
        pts = self.triangles.reshape(-1, 3)
        return pts.min(axis=0).astype(np.float64), pts.max(axis=0).astype(np.float64)

    def fingerprint(self) -> str:
        """A short text identifying the geometry and emitters (stored with saved VPL sets)."""
        lo, hi = self.bounds
        p = self.emitted_power()
        return (f"{len(self.triangles)} triangles, bounds {np.array2string(lo, precision=4)} "
                f"{np.array2string(hi, precision=4)}, power {np.array2string(p, precision=4)}")

    @property
    def diagonal(self) -> float:
        lo, hi = self.bounds
        return float(np.linalg.norm(hi - lo))

    @property
    def emitter_mask(self) -> np.ndarray:
        return (self.emission > 0).any(axis=1)

    def emitted_power(self) -> np.ndarray:
        """(3,) float64: total emitted flux pi * area * Le over the emitters."""
        return (np.pi * triangle_areas(self.triangles)[:, None] * self.emission).sum(axis=0)


def triangle_areas(triangles: np.ndarray) -> np.ndarray:
    """(n,) float64 areas of (n, 3, 3) triangles."""
    t = triangles.astype(np.float64)
    return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)


# --------------------------------------------------------------------------- meshes

MAX_COORDINATE = 1e15   # the kernels square distances in float32


@dataclass
class _MeshPart:
    triangles: np.ndarray   # (n, 3, 3) float64
    albedo: np.ndarray      # (n, 3)
    emission: np.ndarray    # (n, 3)
    source: str             # the mesh file, for messages
    surface: Surface | None = None

    def transformed(self, m: np.ndarray) -> "_MeshPart":
        """The part under the affine 4x4 m (normals by its inverse transpose); a mirroring m
        (negative determinant) flips the winding, so that the front faces stay the ones the
        file's winding made front faces (glTF 2.0, "Transformations"; pbrt's
        SwapsHandedness): emitters keep emitting to the side they did."""
        surface = self.surface
        if surface is not None:
            surface = replace(surface, normals=_transformed_normals(surface.normals, m))
        part = replace(self, triangles=self.triangles @ m[:3, :3].T + m[:3, 3], surface=surface)
        return part.flipped() if mirrors(m) else part

    def flipped(self) -> "_MeshPart":
        """The part with every triangle's winding reversed (corners 1 and 2 swapped, with their
        shading normals and texture coordinates)."""
        swap = [0, 2, 1]
        surface = self.surface
        if surface is not None:
            surface = replace(surface, normals=surface.normals[:, swap], uv=surface.uv[:, swap])
        return replace(self, triangles=self.triangles[:, swap], surface=surface)


def mirrors(m: np.ndarray) -> bool:
    """Whether the affine 4x4 (or 3x3) m reverses handedness: a negative determinant."""
    return bool(np.linalg.det(np.asarray(m, dtype=np.float64)[:3, :3]) < 0)


def _transformed_normals(normals: np.ndarray, m: np.ndarray) -> np.ndarray:
    """(n, 3, 3) normals under the affine 4x4 m: by the inverse transpose of its 3x3 part
    (zero rows stay zero: flat; a singular m makes every normal zero)."""
    if not normals.any():
        return normals
    m = np.asarray(m, dtype=np.float64)[:3, :3]
    try:
        inv_t = np.linalg.inv(m).T
    except np.linalg.LinAlgError:
        return np.zeros_like(normals)
    return (normals.astype(np.float64) @ inv_t.T).astype(np.float32)


def _floats(values, what: str, source: str) -> np.ndarray:
    try:
        arr = np.asarray([float(v) for v in values], dtype=np.float64)
    except (TypeError, ValueError):
        raise UserError(f"{source}: {what} is not a list of numbers: {values!r}") from None
    return arr


def _material_colors(geom, source: str) -> tuple[np.ndarray, np.ndarray]:
    """(albedo (n, 3), emission (n, 3)) per face of a trimesh geometry, from its material."""
    n = len(geom.faces)
    albedo = np.tile(DEFAULT_ALBEDO, (n, 1))
    emission = np.zeros((n, 3))
    visual = getattr(geom, "visual", None)
    material = getattr(visual, "material", None)
    face_colors = ply_face_colors(geom, source)
    if face_colors is not None:                              # PLY face colours
        albedo = face_colors
    elif material is not None:
        kwargs = {k.lower(): v for k, v in (getattr(material, "kwargs", None) or {}).items()}
        if "kd" in kwargs:                                   # OBJ/MTL (trimesh keeps raw values)
            albedo[:] = _floats(np.ravel(kwargs["kd"])[:3], "MTL Kd", source)
        elif getattr(material, "baseColorFactor", None) is not None:   # glTF
            albedo[:] = np.asarray(material.baseColorFactor, dtype=np.float64)[:3] / 255.0
        elif getattr(material, "diffuse", None) is not None:
            albedo[:] = np.asarray(material.diffuse, dtype=np.float64)[:3] / 255.0
        if "ke" in kwargs:                                   # trimesh hands Ke over as strings
            emission[:] = _floats(np.ravel(kwargs["ke"])[:3], "MTL Ke", source)
        elif getattr(material, "emissiveFactor", None) is not None:
            emission[:] = np.asarray(material.emissiveFactor, dtype=np.float64)[:3]
    elif getattr(visual, "kind", None) == "vertex":          # 8-bit codes: trimesh scales
        # float and 16-bit colours (PLY, glTF's COLOR_0 without a material) to them
        albedo = np.asarray(visual.vertex_colors, dtype=np.float64)[geom.faces][:, :, :3].mean(1) / 255.0
    return albedo, emission


def load_mesh_file(path: Path) -> list[_MeshPart]:
    """Triangles and per-face materials of every geometry in a mesh file trimesh can read, once
    its contents are checked against its suffix; OBJ files pass through `canonical_obj` first
    (relative indices, checked references: see wspd_cl/scene/mesh_files.py)."""
    import trimesh

    if not path.is_file():
        raise UserError(f"{path}: mesh file not found")
    with path.open("rb") as f:
        head = f.read(SNIFF_BYTES)
    fmt = check_contents(head, path.stat().st_size, path.suffix, str(path))
    obj = canonical_obj(path.read_bytes(), str(path)) if fmt == "obj" else None
    doc = gltf_json(path) if fmt in ("glb", "gltf") else {}
    check_required_extensions(doc, str(path))
    try:
        if obj is None:
            scene = trimesh.load_scene(str(path), process=False)
        else:                                   # the MTL files are found beside the OBJ
            scene = trimesh.load_scene(io.BytesIO(obj), file_type="obj", process=False,
                                       resolver=trimesh.resolvers.FilePathResolver(str(path)))
    except Exception as exc:  # trimesh raises many types for unreadable files
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if isinstance(exc, ImportError):   # trimesh guessing the encoding of undecodable text
            msg = f"not a valid {path.suffix} file"
        raise UserError(f"{path}: cannot read mesh file ({msg})") from None
    dropped = Dropped(str(path))
    say_gltf_geometry(doc, dropped)
    primitives = gltf_primitives(doc, scene, str(path)) if fmt in ("glb", "gltf") else {}
    mtls = {}
    if fmt == "obj":
        for mtl in mtl_files(obj, path):
            mtls.update({name: (props, mtl) for name, props in parse_mtl(mtl).items()})
    parts = []
    for node in scene.graph.nodes_geometry:           # every instance, with its transform
        transform, name = scene.graph[node]
        geom = scene.geometry[name]
        faces = getattr(geom, "faces", None)
        if faces is None or len(faces) == 0:
            continue
        vertices = np.asarray(geom.vertices, dtype=np.float64)
        faces = np.asarray(faces)
        if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
            raise UserError(f"{path}: malformed mesh (vertices of shape {vertices.shape}, "
                            f"faces of shape {faces.shape}; expected 3 coordinates and 3 corners)")
        if not np.isfinite(vertices).all():
            raise UserError(f"{path}: mesh has NaN or infinite vertex coordinates")
        if faces.min() < 0 or faces.max() >= len(vertices):
            raise UserError(f"{path}: face index out of range (mesh has {len(vertices)} vertices)")
        albedo, emission = _material_colors(geom, str(path))
        primitive = primitives.get(name, {})
        surface, factor, emitted = _file_surface(geom, faces, fmt, mtls, doc, primitive,
                                                 str(path), dropped)
        if factor is not None:
            albedo[:] = factor
        if emitted is not None:
            emission[:] = emitted
        colours = _gltf_vertex_colours(geom, faces, doc, primitive, str(path), dropped)
        if colours is not None:          # base colour = factor x texture x COLOR_0 (glTF 2.0)
            albedo = albedo * colours
            if surface is not None:
                specular = surface.kind != DIFFUSE
                surface.tint[specular] *= colours[specular].astype(np.float32)
        parts.append(_MeshPart(vertices[faces], albedo, emission, str(path), surface)
                     .transformed(np.asarray(transform, dtype=np.float64)))
    if not parts:
        raise UserError(f"{path}: mesh file holds no triangles")
    dropped.say()
    return parts


# COLOR_0's componentTypes, glTF 2.0's only three: FLOAT as it is, normalised UNSIGNED_BYTE and
# UNSIGNED_SHORT (a code over the type's largest)
GLTF_COLOUR_SCALES = {5126: 1.0, 5121: 255.0, 5123: 65535.0}


def _gltf_vertex_colours(geom, faces, doc: dict, primitive: dict, source: str,
                         dropped: Dropped) -> np.ndarray | None:
    """(n, 3) float64 per triangle of a glTF primitive with a material (doc: the file's JSON,
    primitive: the geometry's in it): the mean of its corners' COLOR_0, linear rgb in [0, 1]
    (trimesh keeps the accessor's values beside the material: normalised here by its
    componentType, GLTF_COLOUR_SCALES). None without a COLOR_0, or without a material (trimesh
    then keeps COLOR_0 as 8-bit vertex colours, which _material_colors reads). Colours that vary
    inside a triangle are averaged (the kernels hold one albedo per triangle), and that is said,
    as is a COLOR_0 alpha, which the alpha mask does not read. A COLOR_0 naming no accessor, or
    one of a componentType glTF 2.0 does not allow, is a UserError naming the file."""
    attribute = primitive.get("attributes", {}).get("COLOR_0")
    if attribute is None:
        return None
    accessors = doc.get("accessors", [])
    if not isinstance(attribute, int) or not 0 <= attribute < len(accessors):
        raise UserError(f"{source}: COLOR_0 names accessor {attribute!r}, but the file has "
                        f"{len(accessors)} accessors")
    component = accessors[attribute].get("componentType")
    if component not in GLTF_COLOUR_SCALES:
        raise UserError(f"{source}: COLOR_0 of componentType {component!r} (glTF 2.0 allows "
                        f"FLOAT, UNSIGNED_BYTE and UNSIGNED_SHORT: 5126, 5121, 5123)")
    visual = getattr(geom, "visual", None)
    colour = getattr(visual, "vertex_attributes", {}).get("color")
    if colour is None or len(colour) != len(geom.vertices):
        return None
    name = getattr(getattr(visual, "material", None), "name", None) or "(unnamed)"
    corners = np.asarray(colour, dtype=np.float64)[faces] / GLTF_COLOUR_SCALES[component]
    if np.ptp(corners[..., :3], axis=1).max(initial=0) > 0:
        dropped.add(name, "COLOR_0 varying inside triangles (averaged per triangle)")
    if corners.shape[-1] > 3 and (corners[..., 3] < 1).any():
        dropped.add(name, "COLOR_0 alpha")
    return corners[..., :3].mean(axis=1)


def _file_surface(geom, faces, fmt: str, mtls: dict, doc: dict, primitive: dict, source: str,
                  dropped: Dropped) -> tuple[Surface | None, np.ndarray | None, np.ndarray | None]:
    """The surface of a trimesh geometry's triangles (None when plain), the albedo factor its
    material implies and its emitted radiance (None: the ones _material_colors read); doc and
    primitive: a glTF file's JSON and the geometry's primitive in it (gltf_primitives)."""
    n = len(faces)
    visual = getattr(geom, "visual", None)
    material = getattr(visual, "material", None)
    uv = getattr(visual, "uv", None)
    uv = None if uv is None or len(uv) != len(geom.vertices) else \
        np.asarray(uv, dtype=np.float64)[faces]
    surface, factor, emission = Surface.plain(n), None, None
    if fmt == "obj" and material is not None and getattr(material, "name", None) in mtls:
        props, mtl = mtls[material.name]
        surface, factor = mtl_surface(props, material.name, mtl, n,
                                      np.zeros((n, 3, 2)) if uv is None else uv, dropped)
        if uv is None and (surface.texture >= 0).any():
            dropped.add(material.name, "map_Kd on faces without texture coordinates")
            surface = replace(surface, texture=np.full(n, -1, np.int32),
                              alpha_cutoff=np.zeros(n, np.float32), textures=[])
    elif fmt == "obj" and getattr(visual, "kind", None) != "vertex" and \
            "kd" not in {k.lower() for k in (getattr(material, "kwargs", None) or {})}:
        factor = np.asarray(DEFAULT_ALBEDO)   # no MTL material: trimesh's default is 0.4 grey
    elif fmt in ("glb", "gltf") and "material" in primitive:
        surface, factor, emission = gltf_surface(material, doc["materials"][primitive["material"]],
                                                 doc, source, n, uv, dropped)
    elif fmt in ("glb", "gltf"):
        surface.single_sided[:] = True      # glTF's default material: not doubleSided
    normals = file_normals(geom)
    if normals is not None:
        surface.normals[:] = normals[faces]
    return (None if surface.is_plain else surface), factor, emission


# --------------------------------------------------------------------------- TOML

_SCHEMA = {
    "camera": {"position": "vec3", "look_at": "vec3", "up": "vec3", "fov": "float"},
    "image": {"resolution": "int2", "spp": "int"},
    "render": {"vpls": "int", "max_bounces": "int", "clamp": "float", "seed": "int"},
    "mesh": {"file": "str", "transform": "mat4", "albedo": "vec3", "emission": "vec3"},
}


def _check_value(value, kind: str, where: str):
    def is_num(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    ok = {
        "float": is_num(value),
        "int": isinstance(value, int) and not isinstance(value, bool),
        "str": isinstance(value, str),
        "vec3": isinstance(value, list) and len(value) == 3 and all(map(is_num, value)),
        "int2": isinstance(value, list) and len(value) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) for v in value),
        "mat4": isinstance(value, list) and len(value) == 4
        and all(isinstance(r, list) and len(r) == 4 and all(map(is_num, r)) for r in value),
    }[kind]
    expected = {"float": "a number", "int": "an integer", "str": "a string",
                "vec3": "a list of 3 numbers", "int2": "a list of 2 integers",
                "mat4": "a 4x4 list of lists of numbers"}[kind]
    if not ok:
        raise UserError(f"{where}: expected {expected}, got {value!r}")
    if kind in ("float", "vec3", "mat4") and not np.isfinite(np.asarray(value, dtype=float)).all():
        raise UserError(f"{where}: must be finite, got {value!r}")
    return value


def _check_table(table, name: str, source: str) -> dict:
    if not isinstance(table, dict):
        raise UserError(f"{source}: [{name}] must be a table")
    schema = _SCHEMA[name]
    for key, value in table.items():
        if key not in schema:
            raise UserError(f"{source}: [{name}] unknown key '{key}' (known: {', '.join(schema)})")
        _check_value(value, schema[key], f"{source}: [{name}] {key}")
    return table


def _check_camera(cam: Camera, source: str) -> Camera:
    pos, at, up = (np.asarray(v, dtype=float) for v in (cam.position, cam.look_at, cam.up))
    forward = at - pos
    if np.linalg.norm(forward) == 0:
        raise UserError(f"{source}: [camera] position and look_at coincide")
    if np.linalg.norm(np.cross(forward, up)) <= 1e-9 * np.linalg.norm(forward) * max(np.linalg.norm(up), 1e-30):
        raise UserError(f"{source}: [camera] up is parallel to the viewing direction (or zero)")
    if not 0 < cam.fov < 180:
        raise UserError(f"{source}: [camera] fov must be in (0, 180) degrees, got {cam.fov}")
    return cam


def default_camera(triangles: np.ndarray, fov: float = 45.0) -> Camera:
    """A camera on the +z side of the scene bounds looking at their centre, framing them."""
    pts = triangles.reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-6)
    dist = 1.1 * radius / math.sin(math.radians(fov) / 2)
    pos = centre + np.array([0.0, 0.0, dist])
    return Camera(tuple(map(float, pos)), tuple(map(float, centre)), (0.0, 1.0, 0.0), fov)


def _finish(name, parts: list[_MeshPart], camera, settings: RenderSettings, source) -> Scene:
    kept = []
    for p in parts:
        where = f"{source}: {p.source}" if p.source != source else source
        if np.abs(p.triangles).max() > MAX_COORDINATE:
            raise UserError(f"{where}: coordinates beyond +-{MAX_COORDINATE:g} are not supported")
        bad = ~(np.isfinite(p.albedo) & (p.albedo >= 0) & (p.albedo <= 1)).all(axis=1)
        if bad.any():
            raise UserError(f"{where}: albedo must lie in [0, 1], got {p.albedo[bad][0].tolist()}")
        bad = ~(np.isfinite(p.emission) & (p.emission >= 0)).all(axis=1)
        if bad.any():
            raise UserError(f"{where}: emission must be finite and >= 0, got "
                            f"{p.emission[bad][0].tolist()}")
        area = triangle_areas(p.triangles)
        extent = float(np.ptp(p.triangles.reshape(-1, 3), axis=0).max())
        keep = area > (1e-12 * extent * extent)
        if not keep.all():
            warnings.warn(f"{where}: dropped {int((~keep).sum())} zero-area triangle(s)",
                          stacklevel=3)
        surface = None if p.surface is None else p.surface.take(keep).check(where)
        kept.append(replace(p, triangles=p.triangles[keep], albedo=p.albedo[keep],
                            emission=p.emission[keep], surface=surface))
    tris = np.concatenate([p.triangles for p in kept])
    albedo = np.concatenate([p.albedo for p in kept])
    emission = np.concatenate([p.emission for p in kept])
    if len(tris) == 0:
        raise UserError(f"{source}: scene has no triangle of non-zero area")
    if not (emission > 0).any():
        hint = (" (PLY files carry no emission: set `emission` for a mesh in a TOML scene)"
                if any(p.source.lower().endswith(".ply") for p in kept) else "")
        raise UserError(f"{source}: scene has no emitter (no triangle with emission > 0){hint}")
    surface = None
    if any(p.surface is not None for p in kept):
        surface = Surface.concatenate([
            p.surface if p.surface is not None else Surface.plain(len(p.triangles))
            for p in kept])
        surface.check_texels(source)
        surface = None if surface.is_plain else surface
    if camera is None:
        camera = default_camera(tris)
    return Scene(name, tris.astype(np.float32), albedo.astype(np.float32),
                 emission.astype(np.float32), _check_camera(camera, source),
                 settings, surface)


def load_scene(path: str | Path) -> Scene:
    """Load a scene from a .toml scene file or a bare mesh file (OBJ+MTL, PLY, glTF/GLB, ...)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: scene file not found")
    if path.suffix.lower() != ".toml":
        if path.suffix.lower() not in MESH_SUFFIXES:
            raise UserError(f"{path}: not a scene (.toml) or a known mesh file "
                            f"({', '.join(sorted(MESH_SUFFIXES))})")
        return _finish(path.stem, load_mesh_file(path), None, RenderSettings(), str(path))

    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: malformed TOML ({exc})") from None
    for key in doc:
        if key not in _SCHEMA:
            raise UserError(f"{path}: unknown table '{key}' (known: {', '.join(_SCHEMA)})")
    camera = None
    if "camera" in doc:
        cam = _check_table(doc["camera"], "camera", str(path))
        for key in ("position", "look_at"):
            if key not in cam:
                raise UserError(f"{path}: [camera] missing '{key}'")
        camera = Camera(tuple(cam["position"]), tuple(cam["look_at"]),
                        tuple(cam.get("up", (0.0, 1.0, 0.0))), float(cam.get("fov", 45.0)))
    image = _check_table(doc.get("image", {}), "image", str(path))
    render = _check_table(doc.get("render", {}), "render", str(path))
    settings = RenderSettings.made(
        str(path), {"spp": "[image] spp"},
        **{("vpl_count" if k == "vpls" else k): v for k, v in render.items()},
        resolution=tuple(image.get("resolution", (256, 256))), spp=image.get("spp", 1))
    meshes = doc.get("mesh", [])
    if not isinstance(meshes, list) or not meshes:
        raise UserError(f"{path}: no [[mesh]] entries")
    parts: list[_MeshPart] = []
    for i, entry in enumerate(meshes):
        where = f"{path}: [[mesh]] #{i + 1}"
        _check_table(entry, "mesh", where)
        if "file" not in entry:
            raise UserError(f"{where}: missing 'file'")
        for part in load_mesh_file(path.parent / entry["file"]):
            if "transform" in entry:
                m = np.asarray(entry["transform"], dtype=np.float64)
                if not np.array_equal(m[3], [0, 0, 0, 1]):
                    raise UserError(f"{where}: transform must be affine (last row 0 0 0 1)")
                part = part.transformed(m)
                if not np.isfinite(part.triangles).all():
                    raise UserError(f"{where}: transform gives non-finite vertices")
            if "albedo" in entry:
                part = replace(part, albedo=np.tile(entry["albedo"], (len(part.triangles), 1)))
            if "emission" in entry:
                part = replace(part, emission=np.tile(entry["emission"], (len(part.triangles), 1)))
            parts.append(part)
    return _finish(path.stem, parts, camera, settings, str(path))
