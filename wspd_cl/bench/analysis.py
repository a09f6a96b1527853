"""The answers the results page gives, computed from the bench's records (runs.json's flat
dicts): each method's error-time front, its render time at a given error (interpolated log-log
on the front), time ratios of two methods at equal error, and cost-growth exponents. Pure
functions: seconds in, seconds out; errors are the records' metrics (rel_rmse, rel_err_p99)."""
from __future__ import annotations

import math

import numpy as np


def front(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The Pareto front of (time, error) points: by increasing time, each strictly more accurate
    than every faster point."""
    out: list[tuple[float, float]] = []
    for t, e in sorted(points):
        if e > 0 and (not out or e < out[-1][1]):
            out.append((t, e))
    return out


def time_at_error(points: list[tuple[float, float]], error: float) -> float | None:
    """Render time a method needs for `error`, interpolated log-log on its front; None outside
    the errors its runs reached."""
    f = front(points)
    if not f or not (f[-1][1] <= error <= f[0][1]):
        return None
    for (t0, e0), (t1, e1) in zip(f, f[1:] + f[-1:]):
        if e1 <= error <= e0:
            if e0 == e1:
                return t0
            a = (math.log(e0) - math.log(error)) / (math.log(e0) - math.log(e1))
            return math.exp(math.log(t0) + a * (math.log(t1) - math.log(t0)))
    return f[0][0]


def equal_error_ratios(records: list[dict], a: str, b: str, metric: str, levels: int = 4,
                       time: str = "render_s") -> list[dict]:
    """time(a) / time(b) at equal `metric`, at `levels` errors log-spaced over the range both
    reach (one, at its middle, where that range spans less than a factor 2), per scene and VPL
    count of the knob sweep (>1: b is faster); time: the records' seconds compared (render_s,
    the shading; total_s, the time to image). Empty where the ranges do not overlap."""
    out = []
    for key in dict.fromkeys((r["scene"], r["vpls"]) for r in records):
        pa = _points(records, key, a, metric, time)
        pb = _points(records, key, b, metric, time)
        fa, fb = front(pa), front(pb)
        if not fa or not fb:
            continue
        lo, hi = max(fa[-1][1], fb[-1][1]), min(fa[0][1], fb[0][1])
        if lo > hi:
            continue
        for e in np.geomspace(lo, hi, levels) if hi > 2 * lo else [math.sqrt(lo * hi)]:
            ta, tb = time_at_error(pa, e), time_at_error(pb, e)
            if ta and tb:
                out.append({"scene": key[0], "vpls": key[1], "error": float(e), a: ta, b: tb,
                            "ratio": ta / tb})
    return out


def _points(records, key, method, metric, time="render_s"):
    """(seconds, metric) of method's knob-sweep records of key, (scene, VPLs); time: which
    seconds (render_s or total_s)."""
    return [(r[time], r[metric]) for r in records
            if (r["scene"], r["vpls"]) == key and r["method"] == method and r["sweep"] == "knob"]


def error_ranges(records: list[dict], method: str, metric: str, time: str = "render_s") -> dict:
    """(lowest, highest) `metric` on a method's error-time front per (scene, VPLs) of the knob
    sweep (the runs no faster run beats in accuracy; time: as in equal_error_ratios)."""
    keys = dict.fromkeys((r["scene"], r["vpls"]) for r in records
                         if r["sweep"] == "knob" and r["method"] == method)
    out = {}
    for key in keys:
        f = front(_points(records, key, method, metric, time))
        if f:
            out[key] = (f[-1][1], f[0][1])
    return out


def growth_exponents(records: list[dict]) -> list[dict]:
    """Least-squares slope of log(seconds) against log(VPLs) per scene and method, for render and
    build time of the growth sweep (1: linear in the number of VPLs)."""
    out = []
    growth = [r for r in records if r["sweep"] == "growth"]
    for scene in dict.fromkeys(r["scene"] for r in growth):
        for method in dict.fromkeys(r["method"] for r in growth if r["scene"] == scene):
            rows = sorted((r["vpls"], r["render_s"], r["build_s"]) for r in growth
                          if r["scene"] == scene and r["method"] == method)
            if len(rows) < 2:
                continue
            n = np.log([r[0] for r in rows])
            slope = lambda ys: (float(np.polyfit(n, np.log(ys), 1)[0])   # noqa: E731
                                if all(y > 0 for y in ys) else None)
            out.append({"scene": scene, "method": method, "vpls": [r[0] for r in rows],
                        "render_s": [r[1] for r in rows], "build_s": [r[2] for r in rows],
                        "render_exponent": slope([r[1] for r in rows]),
                        "build_exponent": slope([r[2] for r in rows])})
    return out
