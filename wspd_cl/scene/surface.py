"""What a surface is beyond its Lambertian albedo, per triangle: shading normals, a diffuse texture
(whose alpha may cut holes), or a perfect specular kind (mirror, smooth glass).

A scene whose files describe none of these carries no `Surface` (Scene.surface is None) and the
kernels never look one up, so such a scene renders as it did before these existed, bit for bit.
docs/scene-format.md's material table says what each file format's fields become.
"""
from __future__ import annotations

import contextlib
import os
import sys
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from ..base.arrays import int_bits
from ..base.errors import UserError
from ..device.kernel_constants import SURFACE_ROWS

DIFFUSE, MIRROR, GLASS = 0, 1, 2          # Surface.kind (kernels/include/surface.h: SURFACE_*)
KIND_NAMES = {DIFFUSE: "diffuse", MIRROR: "mirror", GLASS: "glass"}
MAX_TEXTURE_SIDE = 16384                  # texels, either side
MAX_TEXTURE_TEXELS = 1 << 27              # all textures of a scene together (512 MiB as uchar4)
REPEAT, CLAMP, MIRRORED = 0, 1, 2         # how one axis of a texture wraps (glTF's samplers)
WRAP_NAMES = {REPEAT: "repeat", CLAMP: "clamp", MIRRORED: "mirror"}


def wrap_code(u_mode: int, v_mode: int) -> int:
    """Texture.wrap of the modes of its u and v axes (kernels/include/common.h: texel_offset)."""
    return int(u_mode) + 3 * int(v_mode)


WRAP_REPEAT, WRAP_CLAMP = wrap_code(REPEAT, REPEAT), wrap_code(CLAMP, CLAMP)
WRAP_MIRRORED = wrap_code(MIRRORED, MIRRORED)


def wrapped_index(i: np.ndarray, n: int, mode: int) -> np.ndarray:
    """Texel indices i of an axis of n texels under mode: repeat (periodic), clamp to the edge,
    or mirrored repeat (period 2n, the second half reversed)."""
    if mode == REPEAT:
        return np.mod(i, n)
    if mode == CLAMP:
        return np.clip(i, 0, n - 1)
    m = np.mod(i, 2 * n)
    return np.where(m < n, m, 2 * n - 1 - m)


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """The sRGB transfer function inverted (IEC 61966-2-1): values in [0, 1] -> linear [0, 1]."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


SRGB_TABLE = srgb_to_linear(np.arange(256) / 255.0).astype(np.float32)   # 8-bit code -> linear


@dataclass(frozen=True)
class Texture:
    """An image for a diffuse texture: texels (h, w, 4) uint8, rgb sRGB-encoded and alpha
    linear (OpenGL's and glTF's convention), row 0 at the top of the image; texture coordinate
    v = 0 is the image's bottom row (OBJ's and trimesh's convention). wrap: wrap_code of the
    modes of u and v (REPEAT, CLAMP, MIRRORED; WRAP_REPEAT and WRAP_CLAMP: the same in both).
    source: the file (or 'file.glb: image k') for messages."""
    texels: np.ndarray
    source: str
    wrap: int = WRAP_REPEAT

    @property
    def width(self) -> int:
        return self.texels.shape[1]

    @property
    def wrap_u(self) -> int:
        return self.wrap % 3

    @property
    def wrap_v(self) -> int:
        return self.wrap // 3

    @property
    def height(self) -> int:
        return self.texels.shape[0]

    def linear_rgb(self) -> np.ndarray:
        """(h, w, 3) float32 linear rgb of the texels."""
        return SRGB_TABLE[self.texels[..., :3]]

    def lookup(self, uv: np.ndarray) -> np.ndarray:
        """(n, 4) float32: linear rgb and alpha at texture coordinates uv ((n, 2)), bilinear
        between texel centres, wrapped (or clamped) as the kernels do (kernels/include/surface.h)."""
        uv = np.asarray(uv, dtype=np.float64)
        lin = np.concatenate([self.linear_rgb(), self.texels[..., 3:] / np.float32(255)], axis=2)
        x = uv[:, 0] * self.width - 0.5
        y = (1.0 - uv[:, 1]) * self.height - 0.5
        x0, y0 = np.floor(x), np.floor(y)
        fx, fy = (x - x0)[:, None], (y - y0)[:, None]

        def texel(ix, iy):
            ix = wrapped_index(ix.astype(np.int64), self.width, self.wrap_u)
            iy = wrapped_index(iy.astype(np.int64), self.height, self.wrap_v)
            return lin[iy, ix]

        return ((1 - fy) * ((1 - fx) * texel(x0, y0) + fx * texel(x0 + 1, y0))
                + fy * ((1 - fx) * texel(x0, y0 + 1) + fx * texel(x0 + 1, y0 + 1))
                ).astype(np.float32)


def linear_to_srgb8(c: np.ndarray) -> np.ndarray:
    """uint8 sRGB codes of linear values in [0, 1]: for each, the code whose decoded value
    (SRGB_TABLE) is nearest it."""
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    hi = np.clip(np.searchsorted(SRGB_TABLE, c), 1, 255)
    lo = hi - 1
    return np.where(c - SRGB_TABLE[lo] <= SRGB_TABLE[hi] - c, lo, hi).astype(np.uint8)


def read_texture(path, material: str, wrap: int = WRAP_REPEAT) -> Texture:
    """A texture file read with OpenImageIO, converted to 8 bits per channel (rgb from grey or
    rgb, alpha from a 2nd or 4th channel, else opaque). An image of floating-point pixels
    (EXR, HDR, float TIFF) holds linear values: its rgb is encoded to the sRGB codes nearest
    them (values above 1, which no albedo may exceed, clipped with a warning) and its alpha
    scaled to 8 bits. A UserError naming the file and the material when it cannot be read or is
    of an absurd size."""
    import OpenImageIO as oiio

    where = f"{path} (material '{material}')"
    with _stderr_muted():             # image libraries (libpng) print their errors themselves
        inp = oiio.ImageInput.open(str(path))
        if inp is None:
            msg = (oiio.geterror() or "unreadable").splitlines()[0]
            raise UserError(f"{where}: cannot read texture ({msg})")
        try:
            spec = inp.spec()
            check_texture_size(spec.width, spec.height, where)
            floating = spec.format.basetype in (oiio.FLOAT, oiio.HALF, oiio.DOUBLE)
            pixels = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT if floating else oiio.UINT8)
        finally:
            inp.close()
    if pixels is None or getattr(pixels, "size", 0) == 0:
        raise UserError(f"{where}: cannot read texture ({oiio.geterror() or 'no pixels'})")
    pixels = np.asarray(pixels).reshape(spec.height, spec.width, spec.nchannels)
    if floating:
        pixels = _linear_pixels8(pixels, where)
    return Texture(rgba8(pixels), str(path), wrap)


def _linear_pixels8(pixels: np.ndarray, where: str) -> np.ndarray:
    """(h, w, c) uint8 of linear floating-point pixels: colour channels (all but a 2nd or 4th,
    alpha) to sRGB codes, alpha to 8 bits; NaN counts as 0, values above 1 are clipped (said)."""
    pixels = np.nan_to_num(pixels.astype(np.float64), nan=0.0)
    c = pixels.shape[2]
    colour = [0] if c < 3 else [0, 1, 2]
    alpha = [1] if c == 2 else [3] if c >= 4 else []
    if (pixels[..., colour] > 1).any():
        warnings.warn(f"{where}: texture values above 1 clipped to 1 (an albedo is at most 1)",
                      stacklevel=4)
    out = np.zeros(pixels.shape[:2] + (c,), np.uint8)
    out[..., colour] = linear_to_srgb8(pixels[..., colour])
    out[..., alpha] = np.round(np.clip(pixels[..., alpha], 0, 1) * 255).astype(np.uint8)
    return out


@contextlib.contextmanager
def _stderr_muted():
    """File descriptor 2 sent to /dev/null for the duration (what C libraries write there
    directly; OpenImageIO's error text is read with geterror instead)."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def check_texture_size(width: int, height: int, where: str) -> None:
    if not (0 < width <= MAX_TEXTURE_SIDE and 0 < height <= MAX_TEXTURE_SIDE):
        raise UserError(f"{where}: texture of {width}x{height} texels (at most "
                        f"{MAX_TEXTURE_SIDE} either side)")


def rgba8(pixels: np.ndarray) -> np.ndarray:
    """(h, w, 4) uint8 from (h, w, c) uint8 of 1 (grey), 2 (grey, alpha), 3 or 4+ channels."""
    c = pixels.shape[2]
    grey = pixels[..., :1]
    rgb = np.repeat(grey, 3, axis=2) if c < 3 else pixels[..., :3]
    alpha = pixels[..., 1:2] if c == 2 else pixels[..., 3:4] if c >= 4 else \
        np.full(pixels.shape[:2] + (1,), 255, np.uint8)
    return np.ascontiguousarray(np.concatenate([rgb, alpha], axis=2), dtype=np.uint8)


@dataclass
class Surface:
    """Per-triangle surface data of a scene (n triangles), in the scene's triangle order.

    normals:  (n, 3, 3) float32 shading normal at each corner (unit), or all zero for a flat
              triangle (the geometric normal shades it)
    uv:       (n, 3, 2) float32 texture coordinates at each corner (v = 0: image bottom)
    texture:  (n,) int32 index into textures of the diffuse texture (its rgb times the albedo),
              -1 for none
    alpha_cutoff: (n,) float32: where the texture's alpha (bilinear) is below it, the surface
              is a hole for every ray; 0: opaque
    kind:     (n,) int32 DIFFUSE, MIRROR or GLASS
    tint:     (n, 3) float32 a mirror's reflectance, or glass's transmittance (1 for clear)
    ior:      (n,) float32 glass's index of refraction (outside: 1)
    single_sided: (n,) bool: seen by camera paths (the camera ray and its specular chain) from
              the winding's front side only, passed through from behind (glTF's doubleSided
              false); light paths and shadow rays meet both sides of every triangle
    textures: the images, each uploaded once
    """
    normals: np.ndarray
    uv: np.ndarray
    texture: np.ndarray
    alpha_cutoff: np.ndarray
    kind: np.ndarray
    tint: np.ndarray
    ior: np.ndarray
    single_sided: np.ndarray
    textures: list[Texture] = field(default_factory=list)

    PER_TRIANGLE = ("normals", "uv", "texture", "alpha_cutoff", "kind", "tint", "ior",
                    "single_sided")

    @classmethod
    def plain(cls, n: int) -> "Surface":
        """n flat, untextured diffuse triangles."""
        return cls(np.zeros((n, 3, 3), np.float32), np.zeros((n, 3, 2), np.float32),
                   np.full(n, -1, np.int32), np.zeros(n, np.float32), np.zeros(n, np.int32),
                   np.ones((n, 3), np.float32), np.ones(n, np.float32), np.zeros(n, bool))

    def __len__(self) -> int:
        return len(self.kind)

    def take(self, index) -> "Surface":
        """The triangles at index, the textures kept."""
        return replace(self, **{name: getattr(self, name)[index] for name in self.PER_TRIANGLE})

    @property
    def is_plain(self) -> bool:
        """True when every triangle is flat, untextured, opaque, diffuse and double-sided."""
        return (not self.normals.any() and (self.texture < 0).all()
                and not self.alpha_cutoff.any() and (self.kind == DIFFUSE).all()
                and not self.single_sided.any())

    @property
    def has_cutouts(self) -> bool:
        """True when some triangle's texture alpha cuts holes (kernels built with
        -DWSPD_CL_CUTOUTS: kernels/include/bvh.h)."""
        return bool(self.alpha_cutoff.any())

    @property
    def texel_bytes(self) -> int:
        return sum(t.texels.nbytes for t in self.textures)

    @staticmethod
    def concatenate(parts: list["Surface"]) -> "Surface":
        """One surface of the parts' triangles in order, their textures renumbered (a texture
        that several parts hold, the same object, kept once)."""
        textures, index, pieces = [], {}, []
        for p in parts:
            for t in p.textures:
                if id(t) not in index:
                    index[id(t)] = len(textures)
                    textures.append(t)
            renumber = np.array([index[id(t)] for t in p.textures] + [-1], np.int32)
            pieces.append((p, renumber[p.texture]))       # -1 picks the last entry: -1
        arrays = {name: np.concatenate([getattr(p, name) for p, _ in pieces])
                  for name in Surface.PER_TRIANGLE}
        arrays["texture"] = np.concatenate([t for _, t in pieces])
        return Surface(**arrays, textures=textures)

    def check_texels(self, where: str) -> None:
        """A UserError naming where when the textures hold more than MAX_TEXTURE_TEXELS."""
        texels = sum(t.width * t.height for t in self.textures)
        if texels > MAX_TEXTURE_TEXELS:
            raise UserError(f"{where}: textures of {texels} texels in all (at most "
                            f"{MAX_TEXTURE_TEXELS})")

    def check(self, where: str) -> "Surface":
        """This surface with unusable shading normals (zero-length or NaN at a corner) made
        flat, said in one warning, the others made unit length; a
        UserError naming where for NaN or infinite texture coordinates (of textured
        triangles), a texture of more than MAX_TEXTURE_TEXELS texels in all, or an index of
        refraction outside [1, 10]."""
        import warnings

        textured = self.texture >= 0
        if not np.isfinite(self.uv[textured]).all():
            raise UserError(f"{where}: texture coordinates hold NaN or infinite values")
        if np.abs(self.uv[textured]).max(initial=0) > 1e6:
            raise UserError(f"{where}: texture coordinates beyond +-1e6")
        self.check_texels(where)
        glass = self.kind == GLASS
        if not ((self.ior[glass] >= 1) & (self.ior[glass] <= 10)).all():
            raise UserError(f"{where}: index of refraction must lie in [1, 10], got "
                            f"{self.ior[glass][~((self.ior[glass] >= 1) & (self.ior[glass] <= 10))][0]}")
        if not (np.isfinite(self.tint) & (self.tint >= 0) & (self.tint <= 1)).all():
            raise UserError(f"{where}: specular colour must lie in [0, 1]")
        smooth = self.normals.any(axis=(1, 2))
        lengths = np.linalg.norm(self.normals.astype(np.float64), axis=2)
        bad = smooth & (~np.isfinite(lengths).all(axis=1) | (lengths < 1e-8).any(axis=1))
        normals = np.where(smooth[:, None, None] & ~bad[:, None, None],
                           self.normals / np.maximum(lengths, 1e-30)[..., None], 0.0)
        if bad.any():
            warnings.warn(f"{where}: {int(bad.sum())} triangle(s) with zero-length or NaN vertex "
                          f"normals shade flat", stacklevel=4)
        return replace(self, normals=normals.astype(np.float32),
                       uv=np.nan_to_num(self.uv).astype(np.float32))


def surface_records(s: Surface | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The surface s in kernels/include/surface.h's layout, in its triangles' order (the BVH's:
    Surface.take): rows (n * SURFACE_ROWS, 4) float32, tex_info (k, 4) int32, texels (m, 4)
    uint8 (all textures, one after the other); one-element arrays for None."""
    if s is None:
        return (np.zeros((1, 4), np.float32), np.zeros((1, 4), np.int32),
                np.zeros((1, 4), np.uint8))
    n = len(s)
    rows = np.zeros((n, SURFACE_ROWS, 4), np.float32)
    rows[:, :3, :3] = s.normals
    rows[:, 0, 3] = s.single_sided
    rows[:, 3] = s.uv[:, :2].reshape(n, 4)
    rows[:, 4, :2] = s.uv[:, 2]
    rows[:, 4, 2] = int_bits(s.texture)
    rows[:, 4, 3] = int_bits(s.kind)
    rows[:, 5, :3] = s.tint
    rows[:, 5, 3] = s.ior
    sizes = [t.width * t.height for t in s.textures]
    first = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64) if sizes else []
    tex_info = np.array([[f, t.width, t.height, t.wrap] for f, t in zip(first, s.textures)],
                        dtype=np.int32).reshape(-1, 4)
    texels = (np.concatenate([t.texels.reshape(-1, 4) for t in s.textures])
              if s.textures else np.zeros((1, 4), np.uint8))
    return (rows.reshape(-1, 4), tex_info if len(tex_info) else np.zeros((1, 4), np.int32),
            texels)
