"""What `wspd-cl bench` measures (BenchPlan), its quick variant, and each method's knob: the
parameter the sweeps vary (METHODS[name].knob, e.g. eps of wspd, error of lightcuts)."""
from __future__ import annotations

from dataclasses import dataclass, replace

from ..methods import METHOD_NAMES, METHODS
from ..methods.lightcuts import DEFAULT_MAX_CUT


def knob_name(method: str) -> str:
    """The parameter the bench sweeps for method ("" for brute force, which has none)."""
    return METHODS[method].knob or ""


def default_knob(method: str) -> float | None:
    """The default value of method's knob (None for brute force)."""
    return METHODS[method].knob_default


@dataclass(frozen=True)
class BenchPlan:
    """What a bench run measures. vpls: VPL counts of the knob sweeps (each its own VPL set and
    reference); eps / errors / cut_sizes: the knob values (wspd and octree-cut; lightcuts,
    wspd-lit and wspd-tiles; slc: each method's default is always added); repeat:
    renders per setting, medians reported; growth_vpls: VPL counts of the cost-growth sweep at the
    defaults, at growth_resolution (width, height in pixels); peer_rays: rays of the Embree
    comparison (0: none); bvh_scale: with it, also the BVH build of the stress suite's million
    triangles against the reference build."""
    methods: tuple[str, ...] = METHOD_NAMES
    vpls: tuple[int, ...] = (100_000,)
    resolution: tuple[int, int] = (128, 128)
    eps: tuple[float, ...] = (0.2, 0.35, 0.5, 1.0, 2.0, 4.0)
    errors: tuple[float, ...] = (0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2)
    cut_sizes: tuple[int, ...] = (8, 16, 32, 64, 128, 256, 512, 1024)
    max_cut: int = DEFAULT_MAX_CUT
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
        values = {"eps": self.eps, "error": self.errors, "cut_size": self.cut_sizes}[name]
        return sorted(set(values) | {default_knob(method)})

    def method_params(self, method: str, knob: float | None) -> dict:
        """make_method's parameters of method at knob: the knob, and lightcuts' max_cut."""
        params = {knob_name(method): knob} if knob_name(method) else {}
        if "max_cut" in METHODS[method].params:
            params["max_cut"] = self.max_cut
        return params


QUICK_PLAN = BenchPlan(vpls=(2000,), resolution=(24, 24), eps=(0.25, 2.0), errors=(0.005, 0.1),
                       cut_sizes=(4, 32),
                       repeat=1, growth_vpls=(500, 2000, 8000), growth_resolution=(12, 12),
                       peer_rays=1 << 16, bvh_scale=False)


def plan_with(base: BenchPlan, **overrides) -> BenchPlan:
    """base with the options that were given (None: keep the base's value)."""
    return replace(base, **{k: v for k, v in overrides.items() if v is not None})
