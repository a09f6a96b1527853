"""Errors of a whole image estimated on a sampled subset of its pixels, with confidence
intervals: where a brute-force reference of every pixel costs too much (an hour at 1024 x 1024
with 100,000 VPLs on two cores), the reference renders a stratified random subset and each
method's full image is compared there.

The subset: the image cut into `count` equal strata, one point drawn uniformly in each (seeded),
the pixel under it taken: every pixel has the same chance. Its estimates (the same metrics as images/metrics.py):

- relative RMSE = sqrt(sum |t - r|^2 / sum |r|^2): the ratio q of two means over the subset,
  its interval by the delta method on log q (the variance of a - q b over the sample, divided
  by q: a positive, skewed ratio's interval is nearer symmetric on the log scale and never
  reaches 0), mapped through the square root;
- the p-th percentile of the relative error (on luminance, floor times the reference's largest
  subset value): the sample quantile, its interval the distribution-free one of order statistics
  (ranks n p -+ z sqrt(n p (1 - p))).

Stratified sampling is at least as precise as independent draws for these means, so the
intervals (written for independent draws, without a finite-population correction) are
conservative.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..base.arrays import LUMINANCE
from ..base.errors import UserError
from .metrics import RELATIVE_FLOOR

Z_99_9 = 3.2905            # two-sided 99.9 % normal quantile: the intervals' default


def stratified_pixels(width: int, height: int, count: int, seed: int) -> np.ndarray:
    """(count,) int64 row-major pixel ids, sorted: the image cut into a gx x gy grid of equal
    strata (gx gy = count, gx / gy as near width / height as count's divisors allow; a stratum
    is width / gx by height / gy pixels, not whole pixels in general), one point uniform in
    each (numpy's default_rng(seed)), the pixel under it taken. Every pixel then has the same
    chance, 1 / (a stratum's area), to be drawn (a pixel that two strata share may be drawn
    twice, and then counts twice), so the subset's plain means estimate the image's. A
    UserError for a count of 0 or above the image's pixels."""
    if count < 1:
        raise UserError(f"sampled pixels: {count} (at least 1)")
    if count > width * height:
        raise UserError(f"sampled pixels: {count}, more than the {width}x{height} image's "
                        f"{width * height}")
    rng = np.random.default_rng(seed)
    divisors = [d for d in range(1, count + 1) if count % d == 0]
    gx = min(divisors, key=lambda d: (abs(math.log(d * d / count * height / width)), d))
    gy = count // gx
    cx, cy = (c.ravel() for c in np.meshgrid(np.arange(gx), np.arange(gy)))
    x = np.floor((cx + rng.random(count)) * (width / gx)).astype(np.int64)
    y = np.floor((cy + rng.random(count)) * (height / gy)).astype(np.int64)
    return np.sort(np.minimum(y, height - 1) * width + np.minimum(x, width - 1))


@dataclass(frozen=True)
class Estimate:
    """value and its confidence interval [low, high]."""
    value: float
    low: float
    high: float

    def covers(self, x: float) -> bool:
        return self.low <= x <= self.high


def sampled_relative_rmse(test: np.ndarray, ref: np.ndarray, z: float = Z_99_9) -> Estimate:
    """The image's relative RMSE estimated from its sampled pixels: test, ref (k, 3) linear rgb
    at the same k pixels."""
    a = ((test.astype(np.float64) - ref) ** 2).sum(axis=1)
    b = (ref.astype(np.float64) ** 2).sum(axis=1)
    k = len(a)
    if b.sum() == 0:
        return Estimate(0.0, 0.0, 0.0) if a.sum() == 0 else Estimate(math.inf, math.inf, math.inf)
    q = a.mean() / b.mean()
    if k < 2:
        return Estimate(math.sqrt(q), 0.0, math.inf)
    if q == 0:
        return Estimate(0.0, 0.0, 0.0)
    spread = z * math.sqrt(np.var(a - q * b, ddof=1) / k) / b.mean() / q   # of log q
    return Estimate(math.sqrt(q), math.sqrt(q * math.exp(-spread)), math.sqrt(q * math.exp(spread)))


def sampled_error_percentile(test: np.ndarray, ref: np.ndarray, p: float = 99.0,
                             z: float = Z_99_9, floor: float = RELATIVE_FLOOR) -> Estimate:
    """The p-th percentile of the image's per-pixel relative error (metrics.relative_error_map,
    its floor relative to the largest reference value among the sampled pixels) from its
    sampled pixels (test, ref: (k, 3)); the interval from order statistics."""
    t, r = test.astype(np.float64) @ LUMINANCE, ref.astype(np.float64) @ LUMINANCE
    err = np.sort(np.abs(t - r) / (r + floor * max(float(r.max()), 1e-30)))
    k, f = len(err), p / 100.0
    half = z * math.sqrt(k * f * (1 - f))
    lo, hi = int(math.floor(k * f - half)), int(math.ceil(k * f + half))
    return Estimate(float(np.percentile(err, p)), float(err[max(lo, 0)]),
                    float(err[min(hi, k - 1)]))
