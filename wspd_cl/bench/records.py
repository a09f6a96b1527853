"""What `wspd-cl bench` keeps of its runs: one flat, JSON-ready dict per measured setting (the
columns of runs.csv), the per-pixel maps of the defaults, and the BenchResult holding them."""
from __future__ import annotations

import statistics
from dataclasses import dataclass, field

import numpy as np

from ..images.metrics import RELATIVE_FLOOR, compare_images, psnr, relative_error_map
from ..pipeline.render import RenderResult
from ..scene.loader import Scene
from .plan import default_knob, knob_name

CSV_COLUMNS = ["sweep", "scene", "triangles", "method", "knob_name", "knob", "default", "vpls",
               "resolution", "clamp", "device", "repeats", "render_s", "render_kernel_s",
               "build_s", "total_s", "render_s_no_shadow_rays", "shadow_ray_share", "shadow_rays_per_pixel",
               "clusters_mean", "clusters_p95", "clusters_max", "clusters_mean_no_shadow_rays",
               "rel_rmse", "rel_err_mean", "rel_err_p95", "rel_err_p99", "rel_err_max", "psnr_db",
               "flip", "ssim", "rel_rmse_low", "rel_rmse_high", "rel_err_p99_low",
               "rel_err_p99_high", "reference_pixels", "cut_truncated_pixels", "speedup",
               "speedup_with_build",
               "reference_render_s", "reference_cached"]
STABILITY_COLUMNS = CSV_COLUMNS + ["finite", "nonnegative", "reference_max", "max_abs_error"]


@dataclass
class Reference:
    """The brute-force image (h, w, 3) float32 of one VPL set, its render statistics, and
    whether it came from the cache (then its timing was measured in an earlier run, on the same
    device); pixels: for a reference of a sampled subset of the image's pixels (row-major ids,
    images/sampled.py), those, and image (1, k, 3) their values; None: the whole image."""
    image: np.ndarray
    stats: dict
    cached: bool
    pixels: np.ndarray | None = None

    def compare(self, image: np.ndarray) -> dict:
        """compare_images' metrics of a method's whole image (h, w, 3) against this reference,
        with intervals: rel_rmse_low / _high and p99_low / _high (the value itself for a whole
        image; sampled.py's 99.9 % intervals for a sampled one, whose FLIP and SSIM are
        None)."""
        if self.pixels is None:
            m = compare_images(self.image, image)
            e = m["relative_error"]
            return {**m, "rel_rmse_low": m["relative_rmse"], "rel_rmse_high": m["relative_rmse"],
                    "p99_low": e["p99"], "p99_high": e["p99"], "sampled": 0}
        from ..images.sampled import sampled_error_percentile, sampled_relative_rmse
        ref, test = self.image.reshape(-1, 3), image.reshape(-1, 3)[self.pixels]
        rel = relative_error_map(test[None], ref[None], RELATIVE_FLOOR)
        rmse, p99 = sampled_relative_rmse(test, ref), sampled_error_percentile(test, ref)
        return {"relative_rmse": rmse.value, "psnr_db": psnr(test, ref), "flip": None,
                "ssim": None, "relative_error": {
                    "floor": RELATIVE_FLOOR, "mean": float(rel.mean()),
                    "p95": float(np.percentile(rel, 95)), "p99": p99.value,
                    "max": float(rel.max())},
                "rel_rmse_low": rmse.low, "rel_rmse_high": rmse.high, "p99_low": p99.low,
                "p99_high": p99.high, "sampled": len(self.pixels)}

    def checked_pixels(self, image: np.ndarray) -> np.ndarray:
        """image's pixels that this reference holds, shaped as its image."""
        return image if self.pixels is None else image.reshape(-1, 3)[self.pixels][None]


@dataclass
class DefaultMaps:
    """Per-pixel maps of a method at its default knob, for the heat maps: clusters (h, w)
    uint32, error (h, w) float32 relative error against brute force, image (h, w, 3) float32."""
    scene: str
    vpls: int
    method: str
    knob: float | None
    clusters: np.ndarray
    error: np.ndarray
    image: np.ndarray


@dataclass
class BenchResult:
    """records: one dict per measured setting (sweep "knob", "growth" or "stress"); maps: the
    heat-map data of the knob sweep's defaults (largest VPL count; every stress case) and
    references: the brute-force image (h, w, 3) float32 they are compared with, per scene;
    peers: shadow-ray throughput of ours and of Embree per scene; meta: plan, device and
    machine; equal_time: per scene (largest VPL count) the default method's maps at its default
    and the peer's (runner.EQUAL_TIME_PEER) at the knob of the nearest render time, in pairs."""
    records: list[dict] = field(default_factory=list)
    maps: list[DefaultMaps] = field(default_factory=list)
    equal_time: list[DefaultMaps] = field(default_factory=list)
    references: dict[str, np.ndarray] = field(default_factory=dict)
    peers: list[dict] = field(default_factory=list)
    meta: dict = field(default_factory=dict)


def image_checks(image: np.ndarray, ref: np.ndarray) -> dict:
    """finite: no NaN or infinity; nonnegative: no negative radiance; max_abs_error: the largest
    |test - reference| over pixels and channels, as a fraction of the reference's maximum (in
    radiance where the reference is black)."""
    peak = float(ref.max())
    err = float(np.abs(image.astype(np.float64) - ref).max()) if image.size else 0.0
    return {"finite": bool(np.isfinite(image).all()), "nonnegative": bool((image >= 0).all()),
            "reference_max": peak, "max_abs_error": err / peak if peak > 0 else err}


def timing_record(sweep: str, scene: Scene, method: str, knob, common: dict, st: dict,
                  render_s: list[float], build_s: float) -> dict:
    """What a measured setting's record says without a reference: what ran (common, the shared
    render inputs; st, its first render's statistics), its render seconds (each run and their
    median), build_s and total_s (as in setting_record) and its counts."""
    median = statistics.median(render_s)
    settings = common["settings"]
    w, h = settings.resolution
    return {"sweep": sweep, "scene": scene.name, "triangles": int(len(scene.triangles)),
            "method": method, "knob_name": knob_name(method), "knob": knob,
            "default": knob == default_knob(method), "vpls": len(common["vpls"]),
            "resolution": f"{w}x{h}", "spp": settings.spp, "clamp": settings.clamp,
            "device": st["device"],
            "repeats": len(render_s), "render_s": median, "render_s_runs": render_s,
            "build_s": build_s, "total_s": median + build_s,
            "shadow_rays_per_pixel": st["shadow_rays_per_pixel"],
            "clusters_mean": st["clusters_per_pixel"]["mean"],
            "clusters_p95": st["clusters_per_pixel"]["p95"],
            "clusters_max": st["clusters_per_pixel"]["max"]}


def setting_record(sweep: str, scene: Scene, method: str, knob, common: dict, st: dict,
                   render_s: list[float], kernel_s: list[float], bare_s: list[float],
                   build_s: float, image: np.ndarray, ref: Reference) -> dict:
    """One measured setting as a flat, JSON-ready dict: common, the shared render inputs
    (shared.shared_inputs); st: the statistics of its first render; render_s / kernel_s /
    bare_s: seconds of each run (wall, OpenCL kernel, wall with the shadow rays skipped), kept as
    lists beside their medians (bare_s None: not measured); build_s: seconds of the build of its structure (on the device or
    the host: its statistics' structure_build_s); total_s: the time to image of the method,
    build_s + the median render seconds (the VPLs and G-buffer every method shares apart); image:
    its (h, w, 3) image, compared with the reference's."""
    median = statistics.median(render_s)
    bare = None if bare_s is None or None in bare_s else statistics.median(bare_s)
    ref_s = None if ref.pixels is not None else ref.stats["render_s"]   # of some pixels only
    m = ref.compare(image)
    e = m["relative_error"]
    return {**timing_record(sweep, scene, method, knob, common, st, render_s, build_s),
            "render_kernel_s": statistics.median(kernel_s),
            "render_s_no_shadow_rays": bare,
            "shadow_ray_share": None if bare is None else
            max(0.0, 1.0 - bare / median) if median > 0 else 0.0,
            "rel_rmse": m["relative_rmse"], "rel_err_mean": e["mean"], "rel_err_p95": e["p95"],
            "rel_err_p99": e["p99"], "rel_err_max": e["max"], "psnr_db": m["psnr_db"],
            "flip": m["flip"], "ssim": m["ssim"],
            "rel_rmse_low": m["rel_rmse_low"], "rel_rmse_high": m["rel_rmse_high"],
            "rel_err_p99_low": m["p99_low"], "rel_err_p99_high": m["p99_high"],
            "reference_pixels": m["sampled"],
            "cut_truncated_pixels": st.get("cut_truncated_pixels", 0),
            "speedup": ref_s / median if ref_s is not None and median > 0 else None,
            "speedup_with_build": ref_s / (median + build_s)
            if ref_s is not None and median + build_s > 0 else None,
            "reference_render_s": ref.stats["render_s"], "reference_cached": ref.cached,
            **image_checks(ref.checked_pixels(image), ref.image)}


def brute_record(sweep: str, scene: Scene, ref: Reference, common: dict) -> dict:
    """The record of the brute-force reference itself (its error is 0 by construction; of a
    sampled reference, the seconds are those of its pixels)."""
    st = ref.stats
    image = ref.image
    if ref.pixels is not None:        # the reference's pixels in place, in an image of zeros
        w, h = common["settings"].resolution
        image = np.zeros((h * w, 3), np.float32)
        image[ref.pixels] = ref.image.reshape(-1, 3)
        image = image.reshape(h, w, 3)
    return setting_record(sweep, scene, "brute", None, common, st, [st["render_s"]],
                          [st["render_kernel_s"]], [st["render_s_no_shadow_rays"]], 0.0,
                          image, ref)


def default_maps(scene: Scene, common: dict, method: str, knob, first: RenderResult,
                 ref: Reference) -> DefaultMaps:
    """The heat-map data of first, method's render at knob, against the reference."""
    return DefaultMaps(scene.name, len(common["vpls"]), method, knob, first.clusters,
                       relative_error_map(first.image, ref.image), first.image)
