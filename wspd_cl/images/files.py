"""Image output through OpenImageIO: linear float32 EXR, or tonemapped 8-bit sRGB PNG.
Outputs are written atomically with `atomic_outputs` (temporary files in the same folders,
renamed into place only when every one of them has been written)."""
from __future__ import annotations

import contextlib
import os
from pathlib import Path

import numpy as np

from ..base.errors import UserError

IMAGE_SUFFIXES = (".exr", ".png")


def check_output_path(path: str | Path | None, suffixes=IMAGE_SUFFIXES, what: str = "-o") -> Path | None:
    """Refuse, before any work is done, an output whose format or folder is unusable."""
    if path is None:
        return None
    path = Path(path)
    if path.suffix.lower() not in suffixes:
        raise UserError(f"{what} {path}: unsupported file type '{path.suffix}' "
                        f"(use {' or '.join(suffixes)})")
    if not path.parent.is_dir():
        raise UserError(f"{what} {path}: folder {path.parent} does not exist")
    if path.is_dir():
        raise UserError(f"{what} {path}: is a folder")
    return path


@contextlib.contextmanager
def atomic_outputs(*paths):
    """Yields a temporary path beside each output path (same suffix; None stays None). When the
    block succeeds they replace their outputs; when it fails no output is touched."""
    finals = [None if p is None else Path(p) for p in paths]
    tmps = [None if p is None else p.with_name(f".{p.stem}.{os.getpid()}.tmp{p.suffix}")
            for p in finals]
    try:
        yield tmps
        for tmp, final in zip(tmps, finals):
            if tmp is not None:
                os.replace(tmp, final)
    finally:
        for tmp in tmps:
            if tmp is not None:
                tmp.unlink(missing_ok=True)


def tonemap_srgb8(rgb: np.ndarray, exposure: float = 0.0) -> np.ndarray:
    """(h, w, 3) linear radiance -> (h, w, 3) uint8 sRGB: scale by 2^exposure, clip, encode."""
    x = np.clip(np.nan_to_num(rgb * (2.0 ** exposure), nan=0.0), 0.0, 1.0)
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.round(srgb * 255.0).astype(np.uint8)


def write_image(path: str | Path, rgb: np.ndarray, exposure: float = 0.0) -> None:
    """Write (h, w, 3) float linear RGB: .exr as float32, .png tonemapped (see tonemap_srgb8)."""
    import OpenImageIO as oiio

    path = check_output_path(path)
    h, w, _ = rgb.shape
    if path.suffix.lower() == ".exr":
        pixels, fmt = np.ascontiguousarray(rgb, dtype=np.float32), oiio.FLOAT
    else:
        pixels, fmt = tonemap_srgb8(rgb, exposure), oiio.UINT8
    out = oiio.ImageOutput.create(str(path))
    if out is None:
        raise UserError(f"{path}: OpenImageIO cannot write this format ({oiio.geterror()})")
    ok = out.open(str(path), oiio.ImageSpec(w, h, 3, fmt)) and out.write_image(pixels)
    err = out.geterror()
    out.close()
    if not ok:
        raise UserError(f"{path}: write failed ({err})")


def read_image(path: str | Path) -> np.ndarray:
    """(h, w, 3) float32 RGB of an image file (EXR stays linear; PNG as stored, in [0, 1])."""
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        raise UserError(f"{path}: cannot read image ({buf.geterror()})")
    pixels = buf.get_pixels(oiio.FLOAT)
    if pixels is None or pixels.ndim != 3 or pixels.shape[2] < 3:
        raise UserError(f"{path}: not an RGB image")
    return pixels[:, :, :3].astype(np.float32)


def write_heatmap(path: str | Path, values: np.ndarray, label: str, title: str = "") -> None:
    """A false-colour PNG of (h, w) per-pixel values with a colour bar (matplotlib, Agg)."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    h, w = values.shape
    fig = Figure(figsize=(6.0 * max(w / h, 0.5) + 1.2, 6.0), dpi=100)
    ax = fig.add_subplot()
    im = ax.imshow(values, cmap="inferno", interpolation="nearest")
    ax.set_axis_off()
    if title:
        ax.set_title(title)
    fig.colorbar(im, ax=ax, label=label, fraction=0.046, pad=0.04)
    fig.savefig(path, bbox_inches="tight", format="png")
