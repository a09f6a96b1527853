"""Materials as the file formats write them -> what the renderer models (wspd_cl/scene/surface.py):
OBJ's MTL files (read here: trimesh keeps too little of them), glTF's PBR materials (from trimesh,
with the JSON for what trimesh drops: extensions, samplers) and PLY's vertex normals.

What a file asks for that the renderer cannot model (a glossy lobe, a normal map, an unknown
extension) is collected in `Dropped` and said in one warning per file. docs/scene-format.md's
material table is the summary of this module.
"""
from __future__ import annotations

import json
import shlex
import struct
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..base.errors import UserError
from .surface import (CLAMP, DIFFUSE, GLASS, MIRROR, MIRRORED, REPEAT, WRAP_CLAMP, WRAP_REPEAT,
                      Surface, Texture, check_texture_size, read_texture, rgba8, wrap_code)

DEFAULT_ALBEDO = (0.8, 0.8, 0.8)   # of a material without Kd (wspd_cl/scene/loader.py's default)
MTL_ALPHA_CUTOFF = 0.5       # an MTL map_d's texels below this are holes
MIRROR_MIN_KS = 0.5          # MTL illum 3/5: a mirror when max(Ks) >= this and max(Kd) <= ...
MIRROR_MAX_KD = 0.05
SMOOTH_ROUGHNESS = 0.05      # glTF: a perfect specular surface at roughness <= this
GLOSSY_ROUGHNESS = 0.5       # glTF: a dielectric's specular layer (F0 0.04) said below this
DEFAULT_IOR = 1.5
GLTF_REPEAT, GLTF_CLAMP, GLTF_MIRRORED = 10497, 33071, 33648
GLTF_WRAPS = {GLTF_REPEAT: REPEAT, GLTF_CLAMP: CLAMP, GLTF_MIRRORED: MIRRORED}   # per axis
GLTF_NEAREST = 9728                                   # magFilter / minFilter NEAREST ...
GLTF_NEAREST_MIN = {9728, 9984, 9986}                 # ... and the minFilters that sample so
KNOWN_GLTF_EXTENSIONS = {"KHR_materials_transmission", "KHR_materials_ior",
                         "KHR_materials_emissive_strength"}     # of a material
TEXTURE_TRANSFORM = "KHR_texture_transform"                      # of a textureInfo
SUPPORTED_GLTF_EXTENSIONS = KNOWN_GLTF_EXTENSIONS | {TEXTURE_TRANSFORM}


@dataclass
class Dropped:
    """What one file asks for and the renderer leaves out, as (material, what) pairs; `say`
    warns once, naming the file. textures: the textures made for the file, by what they are
    made of, so that its geometries and instances share them (one upload each)."""
    source: str
    items: list[tuple[str, str]] = field(default_factory=list)
    textures: dict = field(default_factory=dict)

    def texture(self, key, make) -> Texture:
        """The texture of key, made by make() the first time."""
        if key not in self.textures:
            self.textures[key] = make()
        return self.textures[key]

    def add(self, material: str, what: str) -> None:
        if (material, what) not in self.items:
            self.items.append((material, what))

    def say(self) -> None:
        if self.items:
            text = "; ".join(f"material '{m}': {w}" if m else w for m, w in self.items)
            warnings.warn(f"{self.source}: not modelled, rendered without it: {text}",
                          stacklevel=4)


# --------------------------------------------------------------------------- MTL

MTL_READ = {"kd", "ks", "ke", "ns", "ni", "d", "tr", "tf", "illum", "map_kd", "map_d"}
MTL_SAID = {"map_bump": "bump map", "bump": "bump map", "norm": "normal map",
            "map_ks": "specular map", "map_ns": "glossiness map", "refl": "reflection map",
            "map_ke": "emission map", "disp": "displacement map", "map_ka": "ambient map",
            "decal": "decal map", "map_pr": "roughness map", "map_pm": "metallic map",
            "map_ps": "sheen map", "pr": "roughness (PBR extension)",
            "pm": "metallic (PBR extension)", "ps": "sheen (PBR extension)",
            "pc": "clearcoat (PBR extension)", "pcr": "clearcoat roughness (PBR extension)",
            "aniso": "anisotropy (PBR extension)", "anisor": "anisotropy rotation (PBR extension)"}
# statements that change nothing in a global-illumination render: the ambient colour (a local
# model's stand-in for indirect light, which is computed here), the reflection map's sharpness
MTL_NO_EFFECT = {"ka", "sharpness"}

def parse_mtl(path: Path) -> dict[str, dict[str, list[str]]]:
    """The materials of an MTL file: name -> {lower-case keyword: its arguments}; {} when the
    file is missing (trimesh then gives the default colour, as we do)."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return {}
    materials, current = {}, None
    for line in text.replace("\r", "\n").split("\n"):
        words = line.split()
        if words and words[0].lower() == "newmtl":      # a name may hold '#'
            current = materials.setdefault(" ".join(words[1:]), {})
            continue
        words = line.split("#", 1)[0].split()
        if words and current is not None:
            current[words[0].lower()] = words[1:]
    return materials


def mtl_files(obj_text: bytes, obj_path: Path) -> list[Path]:
    """The MTL files an OBJ's `mtllib` statements name, beside the OBJ."""
    out = []
    for line in obj_text.decode("utf-8", "replace").split("\n"):
        if line.startswith("mtllib "):
            try:
                names = shlex.split(line[7:], posix=False)
            except ValueError:                          # an unbalanced quote
                names = line[7:].split()
            out.extend(obj_path.parent / name.replace("\\", "/") for name in names)
    return out


def _numbers(args: list[str], n: int, what: str, where: str) -> np.ndarray:
    try:
        values = [float(a) for a in args[:n]]
    except ValueError:
        raise UserError(f"{where}: {what} is not a list of numbers: {' '.join(args)}") from None
    if not values:
        raise UserError(f"{where}: {what} has no value")
    return np.asarray(values * n if len(values) == 1 else values, dtype=np.float64)[:n]


def _map_file(args: list[str], mtl: Path, material: str, what: str,
              dropped: Dropped) -> tuple[Path, int]:
    """The image file of an MTL texture statement (`map_Kd [options] file`) and its wrap mode;
    options other than `-clamp` are said dropped."""
    wrap, i = WRAP_REPEAT, 0
    option_args = {"-blendu": 1, "-blendv": 1, "-boost": 1, "-mm": 2, "-o": 3, "-s": 3, "-t": 3,
                   "-texres": 1, "-clamp": 1, "-bm": 1, "-imfchan": 1, "-type": 1, "-cc": 1}
    while i < len(args) and args[i].lower() in option_args:
        opt, n = args[i].lower(), option_args[args[i].lower()]
        if opt == "-clamp":
            wrap = WRAP_CLAMP if args[i + 1:i + 2] == ["on"] else WRAP_REPEAT
        else:
            dropped.add(material, f"{what} option {opt}")
        i += 1
        if opt in ("-o", "-s", "-t"):       # u [v [w]]: up to 3 numbers
            taken = 0
            while taken < n and i < len(args) - 1 and _is_number(args[i]):
                i, taken = i + 1, taken + 1
        else:
            i += n
    if i >= len(args):
        raise UserError(f"{mtl} (material '{material}'): {what} names no file")
    return mtl.parent / " ".join(args[i:]).replace("\\", "/"), wrap


def _is_number(word: str) -> bool:
    try:
        float(word)
    except ValueError:
        return False
    return True


def _mtl_texture(args, mtl, material, what, dropped) -> Texture | None:
    """The texture of an MTL map statement; a missing file is a warning (None: the factor
    colour is used, as viewers do); an unreadable one an error."""
    path, wrap = _map_file(args, mtl, material, what, dropped)
    if not path.is_file():
        dropped.add(material, f"{what} {path.name} not found (its factor colour used)")
        return None
    return dropped.texture(("file", str(path.resolve()), wrap),
                           lambda: read_texture(path, material, wrap))


def _with_map_d(texture: Texture | None, props, mtl: Path, name: str, surface: Surface,
                dropped: Dropped) -> Texture | None:
    """The diffuse texture with map_d's cut-out in its alpha (a white one when there is no
    map_Kd), and surface.alpha_cutoff set: map_d's alpha channel where it has one, else its
    first; texels below MTL_ALPHA_CUTOFF are holes."""
    mask = _mtl_texture(props["map_d"], mtl, name, "map_d", dropped)
    if mask is None:
        return texture
    alpha = mask.texels[..., 3] if (mask.texels[..., 3] < 255).any() else mask.texels[..., 0]
    if texture is None:
        rgb = np.full(mask.texels.shape[:2] + (3,), 255, np.uint8)
        texture = dropped.texture(("map_d", id(mask)), lambda: Texture(
            np.ascontiguousarray(np.concatenate([rgb, alpha[..., None]], axis=2)), mask.source,
            mask.wrap))
    elif texture.texels.shape[:2] == alpha.shape:
        base = texture
        texture = dropped.texture(("map_d", id(mask), id(base)), lambda: Texture(
            np.ascontiguousarray(np.concatenate([base.texels[..., :3], alpha[..., None]], axis=2)),
            base.source, base.wrap))
    else:
        dropped.add(name, f"map_d of {alpha.shape[1]}x{alpha.shape[0]} texels over a map_Kd of "
                          f"{texture.width}x{texture.height} (rendered opaque)")
        return texture
    surface.alpha_cutoff[:] = MTL_ALPHA_CUTOFF
    return texture


def mtl_surface(props: dict[str, list[str]], name: str, mtl: Path, n: int, uv: np.ndarray,
                dropped: Dropped) -> tuple[Surface, np.ndarray | None]:
    """The surface of n triangles of MTL material `name` (props from parse_mtl) and the albedo
    factor it implies: 0 for mirrors and glass (illum 3/5 with Ks >= MIRROR_MIN_KS and no Kd or
    Kd <= MIRROR_MAX_KD; illum 4/6/7), DEFAULT_ALBEDO without Kd, None: Kd as trimesh read it."""
    where = f"{mtl} (material '{name}')"
    surface = Surface.plain(n)
    kd = _numbers(props["kd"], 3, "Kd", where) if "kd" in props else None
    ks = _numbers(props["ks"], 3, "Ks", where) if "ks" in props else np.zeros(3)
    illum = int(_numbers(props["illum"], 1, "illum", where)[0]) if props.get("illum") else 2
    albedo = None
    if illum in (4, 6, 7):
        surface.kind[:] = GLASS
        surface.ior[:] = float(_numbers(props["ni"], 1, "Ni", where)[0]) if "ni" in props \
            else DEFAULT_IOR
        if "tf" in props:
            surface.tint[:] = np.clip(_numbers(props["tf"], 3, "Tf", where), 0, 1)
        albedo = np.zeros(3)
    elif illum in (3, 5) and ks.max() >= MIRROR_MIN_KS and (kd is None or kd.max() <= MIRROR_MAX_KD):
        surface.kind[:] = MIRROR
        surface.tint[:] = np.clip(ks, 0, 1)
        albedo = np.zeros(3)
    elif ks.max() > 0 and illum != 1 and illum != 0:
        dropped.add(name, f"specular lobe (Ks {' '.join(props['ks'])}"
                          + (f", Ns {props['ns'][0]}" if "ns" in props else "") + ")")
    for key, what in MTL_SAID.items():
        if key in props:
            dropped.add(name, what)
    for key in props:
        if key not in MTL_READ and key not in MTL_SAID and key not in MTL_NO_EFFECT:
            dropped.add(name, f"MTL statement {key}")
    if "d" in props and surface.kind[0] == DIFFUSE:
        d = float(_numbers([a for a in props["d"] if a != "-halo"], 1, "d", where)[0])
        if d < 1:
            dropped.add(name, f"transparency (d {d:g})")
    if "tr" in props and surface.kind[0] == DIFFUSE:
        tr = float(_numbers(props["tr"], 1, "Tr", where)[0])
        if tr > 0:
            dropped.add(name, f"transparency (Tr {tr:g})")
    if surface.kind[0] != DIFFUSE:
        return surface, albedo
    if kd is None:                  # trimesh's default is its 0.4 grey; ours, the loader's
        albedo = np.asarray(DEFAULT_ALBEDO, dtype=np.float64)
    texture = _mtl_texture(props["map_kd"], mtl, name, "map_Kd", dropped) \
        if "map_kd" in props else None
    if "map_d" in props:
        texture = _with_map_d(texture, props, mtl, name, surface, dropped)
    if texture is not None:
        surface.textures.append(texture)
        surface.texture[:] = 0
        surface.uv[:] = uv
    return surface, albedo


# --------------------------------------------------------------------------- glTF

def gltf_json(path: Path) -> dict:
    """The JSON of a .gltf or .glb file ({} when it cannot be read: trimesh has read it)."""
    try:
        data = path.read_bytes()
        if data[:4] == b"glTF":
            length = struct.unpack("<I", data[12:16])[0]
            return json.loads(data[20:20 + length])
        return json.loads(data)
    except (OSError, ValueError, struct.error):
        return {}


def check_required_extensions(doc: dict, source: str) -> None:
    """A UserError naming the file when it requires (extensionsRequired) a glTF extension the
    loader does not implement: glTF 2.0 forbids loading such a file."""
    missing = [e for e in doc.get("extensionsRequired", []) if e not in SUPPORTED_GLTF_EXTENSIONS]
    if missing:
        raise UserError(f"{source}: requires the glTF extension{'s' * (len(missing) > 1)} "
                        f"{', '.join(missing)}, which wspd-cl does not implement")


GLTF_POINTS_AND_LINES = {0: "points", 1: "lines", 2: "line loops", 3: "line strips"}
GLTF_TRIANGLE_FAN = 6
GLTF_READ_MODES = {0, 1, 4, 5}    # POINTS, LINES, TRIANGLES, TRIANGLE_STRIP: trimesh reads these


def gltf_primitives(doc: dict, scene, source: str) -> dict[str, dict]:
    """The JSON primitive each geometry of trimesh's scene of a glTF file was read from, by
    geometry name (doc: the file's JSON). trimesh (5.2.5) makes one geometry per primitive of
    the modes GLTF_READ_MODES, in the order of the meshes and of their primitives (it skips the
    others), and one PBRMaterial per JSON material, shared by every primitive that names it. The
    pairing is checked against both: each geometry's vertex count against its POSITION
    accessor's count, and each triangle geometry's material against its primitive's index (none
    without one, one object per index, another for another index). A UserError names the file
    where they disagree (a trimesh that merges, drops or reorders primitives): a material found
    any other way is a guess."""
    read = [prim for mesh in doc.get("meshes", []) for prim in mesh.get("primitives", [])
            if prim.get("mode", 4) in GLTF_READ_MODES]
    names = list(scene.geometry)
    if len(names) != len(read):
        problem = f"{len(names)} geometries for {len(read)} primitives"
    else:
        problem, materials = None, {}           # material index -> trimesh's object
        for k, (name, prim) in enumerate(zip(names, read)):
            geom = scene.geometry[name]
            count = doc["accessors"][prim["attributes"]["POSITION"]]["count"]   # trimesh read it
            material = getattr(getattr(geom, "visual", None), "material", None)
            index = prim.get("material")
            if len(geom.vertices) != count:
                problem = f"geometry {k} has {len(geom.vertices)} vertices, its primitive {count}"
            elif prim.get("mode", 4) in GLTF_POINTS_AND_LINES:
                continue                        # trimesh gives these no material
            elif (index is None) != (material is None) or \
                    materials.setdefault(index, material) is not material:
                problem = f"geometry {k} does not have the material of its primitive"
            if problem:
                break
        if problem is None and len({id(m) for m in materials.values()}) != len(materials):
            problem = "two materials read as one"
    if problem:
        raise UserError(f"{source}: cannot pair trimesh's geometries with the file's primitives "
                        f"({problem}), so their materials are unknown")
    return dict(zip(names, read))


def say_gltf_geometry(doc: dict, dropped: Dropped) -> None:
    """Adds to dropped what a glTF file's meshes and nodes ask for beyond triangles: primitives
    of points, lines or triangle fans (not rendered: trimesh reads no fan), morph targets under
    non-zero weights (the base shape is rendered), skins (the bind pose), primitive extensions."""
    meshes = doc.get("meshes", [])
    for m, mesh in enumerate(meshes):
        weighted = any(w for w in mesh.get("weights", [])) or any(
            any(w for w in node.get("weights", [])) for node in doc.get("nodes", [])
            if node.get("mesh") == m)
        for prim in mesh.get("primitives", []):
            mode = prim.get("mode", 4)
            if mode in GLTF_POINTS_AND_LINES:
                dropped.add("", f"primitives of {GLTF_POINTS_AND_LINES[mode]} (not rendered)")
            elif mode == GLTF_TRIANGLE_FAN:
                dropped.add("", "triangle-fan primitives (not rendered)")
            if prim.get("targets") and weighted:
                dropped.add("", "morph targets (the base shape rendered)")
            for key in prim.get("extensions", {}):
                dropped.add("", f"primitive extension {key}")
    if any("skin" in node for node in doc.get("nodes", [])):
        dropped.add("", "skins (the bind pose rendered)")


def texture_transform(uv: np.ndarray, transform: dict) -> np.ndarray:
    """(..., 2) texture coordinates (ours: v = 0 at the image's bottom) under a
    KHR_texture_transform (offset, rotation in radians, scale), which acts on glTF's
    coordinates (v = 0 at the top): uv' = offset + R(rotation) (scale * uv)."""
    ox, oy = (float(x) for x in transform.get("offset", (0.0, 0.0)))
    sx, sy = (float(x) for x in transform.get("scale", (1.0, 1.0)))
    r = float(transform.get("rotation", 0.0))
    u, v = uv[..., 0] * sx, (1.0 - uv[..., 1]) * sy
    c, s = np.cos(r), np.sin(r)
    u2, v2 = c * u + s * v + ox, -s * u + c * v + oy
    return np.stack([u2, 1.0 - v2], axis=-1)


PIL_WIDE_GREY = {"I;16": 65535, "I;16B": 65535, "I;16L": 65535, "I": 65535, "F": 1.0}


def _pil_texture(image, source: str, material: str, wrap: int) -> Texture:
    """A texture from the image trimesh decoded (with Pillow) out of a glTF file. Pillow's
    16-bit and 32-bit grey modes (a 16-bit greyscale PNG opens as "I;16" or "I") are scaled to
    8 bits here: its own conversion to RGBA clips them to white."""
    if image.mode in PIL_WIDE_GREY:
        grey = np.asarray(image, dtype=np.float64) / PIL_WIDE_GREY[image.mode]
        pixels = np.round(np.clip(grey, 0, 1) * 255).astype(np.uint8)[..., None]
    else:
        pixels = np.asarray(image.convert("RGBA") if image.mode not in ("RGBA",) else image)
    check_texture_size(pixels.shape[1], pixels.shape[0], f"{source} (material '{material}')")
    return Texture(rgba8(pixels.astype(np.uint8)), source, wrap)


def gltf_factors(entry: dict) -> tuple[np.ndarray, float, np.ndarray]:
    """(base colour rgb, base colour alpha, emitted radiance rgb) of a glTF material's JSON
    entry: its exact factors (trimesh rounds baseColorFactor to 8 bits), glTF 2.0's defaults
    where it gives none; the radiance, in the renderer's units (Scene.emission), is
    emissiveFactor times KHR_materials_emissive_strength, as the file writes them."""
    rgba = np.asarray(entry.get("pbrMetallicRoughness", {}).get("baseColorFactor", [1, 1, 1, 1]),
                      dtype=np.float64)
    strength = float(entry.get("extensions", {}).get("KHR_materials_emissive_strength", {})
                     .get("emissiveStrength", 1.0))
    emission = np.asarray(entry.get("emissiveFactor", [0, 0, 0]), dtype=np.float64) * strength
    return rgba[:3], float(rgba[3]) if len(rgba) > 3 else 1.0, emission


def _texture_binding(doc: dict, info: dict, uv: np.ndarray, name: str, what: str,
                     dropped: Dropped) -> tuple[np.ndarray, int, dict]:
    """(texture coordinates, wrap code, sampler) of a glTF textureInfo `info` of material
    `name` (what: the texture's role): uv under its KHR_texture_transform, the wrap modes of
    its texture's sampler. Said: its other extensions, a texCoord other than 0 (set 0 is used),
    unknown wrap modes (repeat used), the texture's and sampler's extensions."""
    info_ext = info.get("extensions", {})
    for key in info_ext:
        if key != TEXTURE_TRANSFORM:
            dropped.add(name, f"{what} extension {key}")
    transform = info_ext.get(TEXTURE_TRANSFORM)
    tex_coord = (transform or {}).get("texCoord", info.get("texCoord", 0))
    if tex_coord != 0:
        dropped.add(name, f"texture coordinate set {tex_coord} (set 0 used)")
    if transform:
        uv = texture_transform(uv, transform)
    textures, samplers = doc.get("textures", []), doc.get("samplers", [])
    tex = textures[info["index"]] if info.get("index", len(textures)) < len(textures) else {}
    sampler = samplers[tex["sampler"]] if tex.get("sampler", len(samplers)) < len(samplers) else {}
    for where, obj in (("texture", tex), ("sampler", sampler)):
        for key in obj.get("extensions", {}):
            dropped.add(name, f"{where} extension {key}")
    modes = []
    for axis in ("wrapS", "wrapT"):
        value = sampler.get(axis, GLTF_REPEAT)
        if value not in GLTF_WRAPS:
            dropped.add(name, f"sampler {axis} {value!r} (repeat used)")
        modes.append(GLTF_WRAPS.get(value, REPEAT))
    return uv, wrap_code(*modes), sampler


def triangle_means(texture: Texture, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(mean, spread): (n, 3) float64 each, the mean of texture's linear rgb (Texture.lookup)
    over each of n triangles of corner coordinates uv ((n, 3, 2)), and max - min of its samples:
    the centroids of the triangle's L x L equal-area sub-triangles, L from 4 to 64 by the
    texels it covers (four samples a texel each way)."""
    uv = np.asarray(uv, dtype=np.float64)
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    texels = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) * texture.width \
        * texture.height
    levels = np.clip(np.ceil(4 * np.sqrt(texels)), 4, 64).astype(int)
    mean, spread = np.zeros((len(uv), 3)), np.zeros((len(uv), 3))
    for level in np.unique(levels):
        i, j = np.mgrid[0:level, 0:level]
        up = i + j < level
        down = i + j < level - 1
        b = np.concatenate([np.column_stack([i[up] + 1 / 3, j[up] + 1 / 3]),
                            np.column_stack([i[down] + 2 / 3, j[down] + 2 / 3])]) / level
        tris = np.flatnonzero(levels == level)
        points = (uv[tris, None, 0] + b[None, :, :1] * e1[tris, None]
                  + b[None, :, 1:] * e2[tris, None])                    # (k, level^2, 2)
        rgb = texture.lookup(points.reshape(-1, 2))[:, :3].astype(np.float64)
        rgb = rgb.reshape(len(tris), len(b), 3)
        mean[tris], spread[tris] = rgb.mean(axis=1), np.ptp(rgb, axis=1)
    return mean, spread


def _emissive_texture(material, entry: dict, doc: dict, source: str, uv: np.ndarray | None,
                      emission: np.ndarray, dropped: Dropped) -> np.ndarray:
    """The emitted radiance (n, 3) of a glTF material's triangles under its emissiveTexture:
    emissiveFactor (x strength) times the texture's mean over each triangle (triangle_means;
    variation inside a triangle is said, as the kernels hold one emission per triangle)."""
    name = material.name or "(unnamed)"
    if uv is None:
        dropped.add(name, "emissiveTexture without texture coordinates")
        return emission
    uv, wrap, _ = _texture_binding(doc, entry.get("emissiveTexture", {}), uv, name,
                                   "emissiveTexture", dropped)
    image = material.emissiveTexture
    texture = dropped.texture(("gltf", id(image), wrap),
                              lambda: _pil_texture(image, f"{source}: emissiveTexture", name,
                                                   wrap))
    mean, spread = triangle_means(texture, uv)
    if (spread * emission).max(initial=0) > (1 / 255) * max(emission.max(), 1e-30):
        dropped.add(name, "emissiveTexture varying inside triangles (averaged per triangle)")
    return emission * mean


def gltf_surface(material, entry: dict, doc: dict, source: str, n: int, uv: np.ndarray | None,
                 dropped: Dropped) -> tuple[Surface, np.ndarray, np.ndarray]:
    """The surface of n triangles of a glTF PBR material (trimesh's PBRMaterial and the JSON
    entry it was read from, found by the primitive's material index: gltf_primitives; doc the
    file's JSON; single-sided unless doubleSided), the albedo it implies (black for specular
    kinds) and its emitted radiance, both from the entry's exact factors (gltf_factors)."""
    name = material.name or "(unnamed)"
    surface = Surface.plain(n)
    ext = entry.get("extensions", {})
    for key in ext:
        if key not in KNOWN_GLTF_EXTENSIONS:
            dropped.add(name, f"extension {key}")
    base, base_alpha, emission = gltf_factors(entry)
    double_sided = bool(entry.get("doubleSided", False))
    surface.single_sided[:] = not double_sided      # glTF 2.0: back faces culled
    if getattr(material, "emissiveTexture", None) is not None and emission.max() > 0:
        emission = _emissive_texture(material, entry, doc, source, uv, emission, dropped)
    if double_sided and emission.max() > 0:
        dropped.add(name, "emission from the back of a double-sided material (emitted from "
                          "the front only)")
    metallic = 1.0 if material.metallicFactor is None else float(material.metallicFactor)
    rough = 1.0 if material.roughnessFactor is None else float(material.roughnessFactor)
    transmission = float(ext.get("KHR_materials_transmission", {}).get("transmissionFactor", 0))
    if transmission > 0 and rough <= SMOOTH_ROUGHNESS:
        surface.kind[:] = GLASS
        surface.ior[:] = float(ext.get("KHR_materials_ior", {}).get("ior", DEFAULT_IOR))
        surface.tint[:] = base
        if transmission < 1:
            dropped.add(name, f"partial transmission ({transmission:g}, rendered as clear glass)")
        return surface, np.zeros(3), emission
    if metallic > 0 and rough <= SMOOTH_ROUGHNESS and metallic >= 0.5:
        surface.kind[:] = MIRROR
        surface.tint[:] = base
        if metallic < 1:
            dropped.add(name, f"metallic {metallic:g} (rendered as a mirror)")
        return surface, np.zeros(3), emission
    if metallic > 0:
        dropped.add(name, f"metallic lobe (metallic {metallic:g}, roughness {rough:g})")
    elif rough < GLOSSY_ROUGHNESS:
        dropped.add(name, f"glossy specular layer (roughness {rough:g})")
    for key in entry.get("pbrMetallicRoughness", {}).get("extensions", {}):
        dropped.add(name, f"pbrMetallicRoughness extension {key}")
    if transmission > 0:
        dropped.add(name, f"rough transmission (roughness {rough:g})")
    for attr, what in (("normalTexture", "normal map"), ("occlusionTexture", "occlusion map"),
                       ("metallicRoughnessTexture", "metallic-roughness map")):
        if getattr(material, attr, None) is not None:
            dropped.add(name, what)
    image = material.baseColorTexture
    info = entry.get("pbrMetallicRoughness", {}).get("baseColorTexture", {})
    sampler = {}
    if image is not None and uv is not None:
        uv, wrap, sampler = _texture_binding(doc, info, uv, name, "baseColorTexture", dropped)
        surface.textures.append(dropped.texture(
            ("gltf", id(image), wrap),
            lambda: _pil_texture(image, f"{source}: baseColorTexture", name, wrap)))
        surface.texture[:] = 0
        surface.uv[:] = uv
        if material.alphaMode == "MASK":      # alpha = texel alpha x factor alpha >= cutoff
            alpha = base_alpha
            cutoff = 0.5 if material.alphaCutoff is None else float(material.alphaCutoff)
            surface.alpha_cutoff[:] = min(cutoff / max(alpha, 1e-6), 2.0)
    elif image is not None:
        dropped.add(name, "baseColorTexture without texture coordinates")
    if material.alphaMode == "BLEND":
        dropped.add(name, "alpha blending (rendered opaque)")
    if image is not None and uv is not None:
        for key, nearest in (("magFilter", {GLTF_NEAREST}), ("minFilter", GLTF_NEAREST_MIN)):
            if sampler.get(key) in nearest:
                dropped.add(name, f"sampler {key} nearest (bilinear used)")
    if material.alphaMode == "MASK" and surface.texture[0] < 0:
        dropped.add(name, "alpha mask without a base colour texture (rendered opaque)")
    return surface, base, emission


# --------------------------------------------------------------------------- normals

def file_normals(geom) -> np.ndarray | None:
    """(n_vertices, 3) float64: the vertex normals the file gave (OBJ vn, glTF NORMAL, PLY
    nx ny nz), None when it gave none. trimesh 5.2.5 keeps normals read from a file in its
    cache, where it would otherwise compute them on demand from the faces: only the cached
    ones are the file's."""
    cache = getattr(getattr(geom, "_cache", None), "cache", {})
    normals = cache.get("vertex_normals")
    if normals is None:
        return None
    normals = np.asarray(normals, dtype=np.float64)
    return normals if normals.shape == (len(geom.vertices), 3) else None
