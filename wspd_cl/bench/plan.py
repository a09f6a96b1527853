"""What `wspd-cl bench` measures (BenchPlan), its quick variant, and each method's knob: the
parameter the sweeps vary (METHODS[name].knob, e.g. eps of wspd, error of lightcuts), declared
with its sweep beside the method (methods/params.py)."""
from __future__ import annotations

from dataclasses import dataclass, field, replace

from ..methods import METHOD_NAMES, METHODS, bench_params


def knob_name(method: str) -> str:
    """The parameter the bench sweeps for method ("" for brute force, which has none)."""
    return METHODS[method].knob or ""


def default_knob(method: str) -> float | None:
    """The default value of method's knob (None for brute force)."""
    return METHODS[method].knob_default


def declared_sweeps(quick: bool = False) -> dict[str, tuple]:
    """Every knob's values as declared (sweep, or quick_sweep for --quick), by parameter name."""
    return {p.name: p.quick_sweep if quick else p.sweep for p in bench_params("knob")}


def declared_fixed() -> dict[str, object]:
    """The bench's fixed method parameters at their declared defaults, by name."""
    return {p.name: p.default for p in bench_params("fixed")}


@dataclass(frozen=True)
class BenchPlan:
    """What a bench run measures. vpls: VPL counts of the knob sweeps (each its own VPL set and
    reference); sweeps: the knob values by parameter name (e.g. eps of wspd and octree-cut,
    error of lightcuts, wspd-lit and wspd-tiles, cut_size of slc; each method's default is
    always added); fixed: the other method parameters the bench sets (lightcuts' max_cut);
    repeat: renders per setting, medians reported; growth_vpls: VPL counts of the cost-growth
    sweep at the defaults, at growth_resolution (width, height in pixels); peer_rays: rays of
    the Embree comparison (0: none); bvh_scale: with it, also the BVH build of the stress suite's
    million triangles against the reference build."""
    methods: tuple[str, ...] = METHOD_NAMES
    vpls: tuple[int, ...] = (100_000,)
    resolution: tuple[int, int] = (128, 128)
    sweeps: dict = field(default_factory=declared_sweeps)
    fixed: dict = field(default_factory=declared_fixed)
    repeat: int = 3
    growth_vpls: tuple[int, ...] = (1000, 10_000, 100_000, 1_000_000)
    growth_resolution: tuple[int, int] = (32, 32)
    peer_rays: int = 1 << 21
    bvh_scale: bool = True

    def knobs(self, method: str) -> list[float | None]:
        """The knob values of method's sweep, ascending ([None] for brute force)."""
        name = knob_name(method)
        if not name:
            return [None]
        return sorted(set(self.sweeps[name]) | {default_knob(method)})

    def method_params(self, method: str, knob: float | None) -> dict:
        """make_method's parameters of method at knob: the knob, and the fixed parameters it
        takes (lightcuts' max_cut)."""
        params = {knob_name(method): knob} if knob_name(method) else {}
        taken = METHODS[method].param_names
        return {**params, **{k: v for k, v in self.fixed.items() if k in taken}}


QUICK_PLAN = BenchPlan(vpls=(2000,), resolution=(24, 24), sweeps=declared_sweeps(quick=True),
                       repeat=1, growth_vpls=(500, 2000, 8000), growth_resolution=(12, 12),
                       peer_rays=1 << 16, bvh_scale=False)


def plan_with(base: BenchPlan, **overrides) -> BenchPlan:
    """base with the options that were given (None: keep the base's value); sweeps and fixed
    are merged into the base's, value by value."""
    given = {k: v for k, v in overrides.items() if v is not None}
    for key in ("sweeps", "fixed"):
        if key in given:
            given[key] = {**getattr(base, key), **{k: v for k, v in given[key].items()
                                                    if v is not None}}
    return replace(base, **given)
