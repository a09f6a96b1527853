"""Image error metrics against a reference, all on (h, w, 3) linear RGB arrays.

relative RMSE   ||t - r||_2 / ||r||_2 over all pixels and channels
relative error  per pixel on luminance, |t - r| / (r + floor * max(r)); floor 1e-3 by default
PSNR            10 log10(max(r)^2 / MSE), in dB, with the reference's maximum as the peak
                (None for identical images)
FLIP, SSIM      when their packages are installed (`pip install 'wspd-cl[metrics]'`)
"""
from __future__ import annotations

import math

import numpy as np

from ..base.arrays import LUMINANCE

RELATIVE_FLOOR = 1e-3


def relative_rmse(test: np.ndarray, ref: np.ndarray) -> float:
    """0 for identical images; infinite where a black reference meets a test that is not."""
    den, num = float(np.linalg.norm(ref)), float(np.linalg.norm(test - ref))
    if den == 0:
        return 0.0 if num == 0 else math.inf
    return num / den


def relative_error_map(test: np.ndarray, ref: np.ndarray, floor: float = RELATIVE_FLOOR) -> np.ndarray:
    """(h, w) per-pixel relative error on luminance, with the floor against division by ~0."""
    t, r = test @ LUMINANCE, ref @ LUMINANCE
    return np.abs(t - r) / (r + floor * max(float(r.max()), 1e-30))


def psnr(test: np.ndarray, ref: np.ndarray) -> float | None:
    mse = float(np.mean((test - ref) ** 2))
    peak = float(ref.max())
    if mse == 0 or peak <= 0:     # identical, or no peak to measure against
        return None
    return float(10.0 * np.log10(peak * peak / mse))


def compare_images(ref: np.ndarray, test: np.ndarray, floor: float = RELATIVE_FLOOR) -> dict:
    """Every metric as a JSON-ready dict (FLIP / SSIM: None when the package is missing)."""
    rel = relative_error_map(test, ref, floor)
    out = {"relative_rmse": relative_rmse(test, ref),
           "relative_error": {"floor": floor, "mean": float(rel.mean()),
                              "p95": float(np.percentile(rel, 95)),
                              "p99": float(np.percentile(rel, 99)), "max": float(rel.max())},
           "psnr_db": psnr(test, ref), "flip": None, "ssim": None}
    try:
        import flip_evaluator
        if ref.max() > 0:
            out["flip"] = float(flip_evaluator.evaluate(ref, test, "HDR")[1])
    except ImportError:
        pass
    try:
        from skimage.metrics import structural_similarity
        win = min(7, *ref.shape[:2]) // 2 * 2 + 1      # odd, at most the image (default 7)
        if win > min(ref.shape[:2]):
            win -= 2
        if win >= 3:                                        # smaller images have no SSIM
            out["ssim"] = float(structural_similarity(
                ref, test, channel_axis=2, win_size=win,
                data_range=float(ref.max() - ref.min()) or 1.0))
    except ImportError:
        pass
    return out
