"""Charts of the benchmark records (matplotlib, Agg, PNG): error against cost per scene, cost
against the VPL count, and heat maps of clusters and error per pixel."""
from __future__ import annotations

from pathlib import Path

import numpy as np

COLOURS = {"brute": "grey", "lightcuts": "C0", "wspd": "C1", "octree-cut": "C2", "wspd-lit": "C3",
           "wspd-tiles": "C4", "slc": "C5"}
MARKERS = {"brute": "x", "lightcuts": "o", "wspd": "s", "octree-cut": "^", "wspd-lit": "D",
           "wspd-tiles": "P", "slc": "v"}
LABELS = {"render_s": "render seconds (shading: query or cut + shadow rays)",
          "shadow_rays_per_pixel": "shadow rays per pixel", "rel_rmse": "relative RMSE",
          "rel_err_p99": "p99 per-pixel relative error", "build_s": "structure build seconds",
          "total_s": "time to image, seconds (structure build + shading)"}


def _figure(panels: int, width: float = 5.5, height: float = 4.5):
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    fig = Figure(figsize=(width * panels, height), dpi=100)
    return fig, [fig.add_subplot(1, panels, k + 1) for k in range(panels)]


def _panel_key(r: dict) -> tuple:
    return (r["scene"], r["vpls"], r["resolution"])


def error_chart(records: list[dict], path: str | Path, y: str = "rel_rmse", x: str = "render_s") -> None:
    """y (an error) against x (a cost) for the knob-sweep records, log-log, one panel per scene
    and VPL count, one line per method with each point labelled with its knob; brute force's x as
    a vertical line (its error is 0)."""
    panels = list(dict.fromkeys(_panel_key(r) for r in records))
    fig, axes = _figure(len(panels))
    for ax, key in zip(axes, panels):
        rows = [r for r in records if _panel_key(r) == key]
        for r in rows:
            if r["method"] == "brute":
                ax.axvline(r[x], color=COLOURS["brute"], ls="--", lw=1)
                ax.text(r[x], 0.98, " brute", transform=ax.get_xaxis_transform(), va="top",
                        fontsize=8, color=COLOURS["brute"])
        for method in dict.fromkeys(r["method"] for r in rows if r["method"] != "brute"):
            pts = sorted((r[x], r[y], r["knob"]) for r in rows if r["method"] == method and r[y] > 0)
            if not pts:
                continue
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker=MARKERS.get(method, "o"),
                    color=COLOURS.get(method), label=method)
            for px, py, knob in pts:
                ax.annotate(f"{knob:g}", (px, py), textcoords="offset points", xytext=(4, 4),
                            fontsize=7)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(LABELS.get(x, x))
        ax.set_ylabel(LABELS.get(y, y))
        ax.set_title(f"{key[0]}: {key[1]} VPLs, {key[2]}", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, format="png")


def growth_chart(records: list[dict], path: str | Path) -> None:
    """Render seconds (solid) and structure build seconds (dashed) against the VPL count, log-log,
    one panel per scene, one colour per method (growth-sweep records, each method at its
    default)."""
    scenes = list(dict.fromkeys(r["scene"] for r in records))
    fig, axes = _figure(len(scenes))
    for ax, scene in zip(axes, scenes):
        rows = [r for r in records if r["scene"] == scene]
        for method in dict.fromkeys(r["method"] for r in rows):
            pts = sorted((r["vpls"], r["render_s"], r["build_s"]) for r in rows if r["method"] == method)
            n = [p[0] for p in pts]
            ax.plot(n, [p[1] for p in pts], marker=MARKERS.get(method, "o"),
                    color=COLOURS.get(method), label=f"{method} render")
            if any(p[2] > 0 for p in pts):
                ax.plot(n, [p[2] for p in pts], ls="--", marker=MARKERS.get(method, "o"),
                        mfc="none", color=COLOURS.get(method), label=f"{method} build")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("VPLs")
        ax.set_ylabel("seconds")
        ax.set_title(f"{scene}: cost against VPL count ({rows[0]['resolution']} pixels)", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, format="png")


def _exposure(reference: np.ndarray) -> float:
    """Exposure (EV) that maps the reference's 99th-percentile luminance to 1."""
    from ..base.arrays import LUMINANCE
    return -float(np.log2(max(float(np.percentile(reference @ LUMINANCE, 99)), 1e-30)))


def _image_cell(fig, cell, rgb: np.ndarray, exposure: float, title: str) -> None:
    from ..images.files import tonemap_srgb8
    ax = fig.add_subplot(cell)
    ax.imshow(tonemap_srgb8(rgb, exposure), interpolation="nearest")
    ax.set_title(title, fontsize=9)
    ax.set_axis_off()


def _map_cell(fig, cell, values: np.ndarray, label: str, log_range=None) -> None:
    """A per-pixel map with its colour bar; log_range (lo, hi): logarithmic colours."""
    from matplotlib.colors import LogNorm
    ax = fig.add_subplot(cell)
    ax.set_axis_off()
    if log_range:
        lo, hi = log_range
        im = ax.imshow(np.maximum(values, lo), cmap="inferno", norm=LogNorm(lo, max(hi, lo * 10)),
                       interpolation="nearest")
    else:
        im = ax.imshow(values, cmap="inferno", interpolation="nearest")
    fig.colorbar(im, ax=ax, label=label, fraction=0.046, pad=0.04)


def _error_range(maps) -> tuple[float, float]:
    errors = np.concatenate([m.error.ravel() for m in maps]) if maps else np.ones(1)
    errors = errors[np.isfinite(errors)] if np.isfinite(errors).any() else np.ones(1)
    return max(float(np.percentile(errors, 1)), 1e-5), max(float(errors.max()), 1e-4)


def _grid_figure(columns: int):
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    fig = Figure(figsize=(4.4 * columns, 9.6), dpi=100)
    return fig, fig.add_gridspec(3, columns)


def heatmap_grid(path: str | Path, title: str, reference: np.ndarray, maps: list) -> None:
    """One scene: the brute-force image, then per method (records.DefaultMaps) its image, its
    clusters per pixel and its relative error per pixel, each map with a colour bar."""
    fig, grid = _grid_figure(len(maps) + 1)
    exposure = _exposure(reference)
    _image_cell(fig, grid[0, 0], reference, exposure, "brute force")
    log_range = _error_range(maps)
    for col, m in enumerate(maps, start=1):
        knob = "" if m.knob is None else f" {m.knob:g}"
        _image_cell(fig, grid[0, col], m.image, exposure, f"{m.method}{knob}")
        _map_cell(fig, grid[1, col], m.clusters, "clusters per pixel")
        _map_cell(fig, grid[2, col], m.error, "relative error", log_range)
    fig.suptitle(title, fontsize=11)
    fig.savefig(path, format="png", bbox_inches="tight")


def worst_case_grid(path: str | Path, cases: list) -> None:
    """Each method's worst stress case, one column each: (maps: records.DefaultMaps, reference
    (h, w, 3), label): the brute-force image, the method's image, its relative error."""
    fig, grid = _grid_figure(len(cases))
    log_range = _error_range([m for m, _, _ in cases])
    for col, (m, reference, label) in enumerate(cases):
        exposure = _exposure(reference)
        _image_cell(fig, grid[0, col], reference, exposure, f"{m.scene}: brute force")
        _image_cell(fig, grid[1, col], m.image, exposure, f"{m.method}: {label}")
        _map_cell(fig, grid[2, col], m.error, "relative error", log_range)
    fig.suptitle("Each method's worst stress case (largest relative RMSE)", fontsize=11)
    fig.savefig(path, format="png", bbox_inches="tight")
