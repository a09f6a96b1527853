"""Ways of answering "which lights does this shading point see, and how": one interface.

A method is its configuration and nothing else: an immutable object (a frozen dataclass) whose
parameters are checked once, when it is made. Everything a render builds lives outside it:

- `build(vpls, device) -> Structure`: the method's structure of one VPL set (plain arrays,
  picklable, never mutated), which declares the device arrays its kernel reads and the scalar
  parameters that follow from it; built on the device where the method builds there (its
  trees, read back) or by numpy; `Structure.to_device(device)` uploads it;
- `groups(width, height)`: the pixel groups a launch shades whole (image tiles), or None;
- `batch(structure, gbuf, offset, count)`: host arrays of one launch, for a method that builds
  something per launch from the shading points (wspd-tiles' pixel trees of the launch's tiles);
- `outputs(n_pixels)`: the arrays its kernel writes beside the image (diagnostics, counts);
- `enqueue(inputs, structure, batch, offset, count)`: one launch;
- `read_rows(...)`: the diagnostic rows and counts of exactly that launch's pixels and groups,
  from what was read back.

Every method receives the same ShadeInputs: G-buffer, VPLs, BVH and clamp. Methods are found by
name in METHODS (`make_method`); a new method is one module here and one entry there, and runs
the consistency tests every method runs (tests/test_methods.py)."""
from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Callable

from ..base.errors import UserError
from .base import DEFAULT_ERROR, Batch, Output, ShadeInputs, ShadingMethod, Structure

__all__ = ["DEFAULT_ERROR", "Batch", "Output", "ShadeInputs", "ShadingMethod", "Structure",
           "METHODS", "METHOD_NAMES", "DEFAULT_METHOD", "MethodSpec", "method_spec", "make_method"]


@dataclass(frozen=True)
class MethodSpec:
    """A method in the registry: make(seed=..., **params) builds it; params: the names of its
    parameters (CLI options --name); knob: the parameter the bench sweeps, and its default;
    map_label: what --cluster-map shows for it; rmse_at_defaults: the relative RMSE against
    brute force it stays within at its defaults (tests/test_methods.py checks it on a small
    scene with occluders)."""
    name: str
    summary: str
    make: Callable[..., ShadingMethod]
    knob: str | None = None
    knob_default: float | None = None
    map_label: str = "clusters per pixel"
    rmse_at_defaults: float = 0.0

    @property
    def params(self) -> tuple[str, ...]:
        return tuple(p for p in inspect.signature(self.make).parameters if p != "seed")


def _registry() -> dict[str, MethodSpec]:
    from .brute import BruteForce
    from .lightcuts import Lightcuts
    from .slc import DEFAULT_CUT_SIZE, StochasticLightcuts
    from .wspd import DEFAULT_EPS, OctreeClusters
    from .wspd_lit import WspdLit
    from .wspd_tiles import WspdTiles
    specs = [
        MethodSpec("brute", "every VPL with a shadow ray (the reference)", BruteForce,
                   map_label="VPLs per pixel"),
        MethodSpec("lightcuts", "error-bounded cuts through a light tree", Lightcuts,
                   "error", DEFAULT_ERROR, "cut size per pixel", 0.005),
        MethodSpec("wspd", "clusters from the well-separated pair decomposition of the VPLs' "
                   "octree", OctreeClusters.wspd, "eps", DEFAULT_EPS, rmse_at_defaults=0.05),
        MethodSpec("octree-cut", "the same octree and test, top-down from the root",
                   OctreeClusters.octree_cut, "eps", DEFAULT_EPS, rmse_at_defaults=0.05),
        MethodSpec("wspd-lit", "lighting-aware clusters: a normal-separated light tree cut per "
                   "pixel by an error bound relative to the pixel's estimate", WspdLit,
                   "error", DEFAULT_ERROR, rmse_at_defaults=0.005),
        MethodSpec("wspd-tiles", "pairs of pixel nodes (image tiles) and lit-tree nodes: one "
                   "error-bounded decision and shared shadow rays for a whole pixel node",
                   WspdTiles, "error", DEFAULT_ERROR, "light clusters per pixel", 0.005),
        MethodSpec("slc", "Stochastic Lightcuts: a cut of the light tree per pixel, one VPL "
                   "drawn through each cut node by importance, unbiased", StochasticLightcuts,
                   "cut_size", DEFAULT_CUT_SIZE, "cut size per pixel", 0.01),
    ]
    return {s.name: s for s in specs}


METHODS: dict[str, MethodSpec] = _registry()
METHOD_NAMES = tuple(METHODS)
DEFAULT_METHOD = "wspd-tiles"   # render's default: the fastest at equal error (docs/results.md)


def method_spec(name: str) -> MethodSpec:
    """The registry entry of name; UserError naming the known ones if there is none."""
    if name not in METHODS:
        raise UserError(f"unknown method '{name}' (choose from {', '.join(METHOD_NAMES)})")
    return METHODS[name]


def make_method(name: str, *, seed: int = 0, **params) -> ShadingMethod:
    """A method by name, with its parameters (None: the default); e.g. make_method("wspd",
    eps=0.5), make_method("lightcuts", error=0.02, max_cut=1000). A parameter the method does
    not take is a UserError."""
    spec = method_spec(name)
    given = {k: v for k, v in params.items() if v is not None}
    unknown = [k for k in given if k not in spec.params]
    if unknown:
        takers = {k: [s.name for s in METHODS.values() if k in s.params] for k in unknown}
        raise UserError("; ".join(f"--{k.replace('_', '-')} applies to --method "
                                  f"{' or '.join(takers[k]) or '(none)'}, not {name}"
                                  for k in unknown))
    return spec.make(seed=seed, **given)
