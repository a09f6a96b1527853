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
name in METHODS (`make_method`). A method declares each parameter once, as its field
(`error: float = ERROR.field()`, of methods/params.py's Param), which casts and checks it;
`wspd-cl render`'s method options, `make_method`'s check, the bench's knobs and the README's
methods table are made from the declarations here. A new method is one module here
and one entry in the registry, and runs the consistency tests every method runs
(tests/test_methods.py); CONTRIBUTING.md shows the steps."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..base.errors import UserError
from .base import Batch, Output, ShadeInputs, ShadingMethod, Structure
from .params import Param

__all__ = ["Batch", "Output", "ShadeInputs", "ShadingMethod", "Structure",
           "Param", "METHODS", "METHOD_NAMES", "DEFAULT_METHOD", "MethodSpec", "method_spec",
           "make_method", "cli_params", "add_method_options", "bench_params", "methods_table"]


@dataclass(frozen=True)
class MethodSpec:
    """A method in the registry: cls, its class (whose params it takes); make(seed=...,
    **params) builds it (default: cls itself); summary: one line for `--method`'s help; idea: the
    README table's column; map_label: what --cluster-map shows for it; rmse_at_defaults: the
    relative RMSE against brute force it stays within at its defaults (tests/test_methods.py
    checks it on a small scene with occluders)."""
    name: str
    cls: type
    summary: str
    idea: str
    make: Callable[..., ShadingMethod] | None = None
    map_label: str = "clusters per pixel"
    rmse_at_defaults: float = 0.0

    def __post_init__(self):
        if self.make is None:
            object.__setattr__(self, "make", self.cls)

    @property
    def params(self) -> tuple[Param, ...]:
        return self.cls.params

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    @property
    def knob_param(self) -> Param | None:
        """The parameter the bench sweeps (None: none, brute force)."""
        return next((p for p in self.params if p.bench == "knob"), None)

    @property
    def knob(self) -> str | None:
        return None if self.knob_param is None else self.knob_param.name

    @property
    def knob_default(self):
        return None if self.knob_param is None else self.knob_param.default


def _registry() -> dict[str, MethodSpec]:
    from .brute import BruteForce
    from .lightcuts import Lightcuts
    from .slc import StochasticLightcuts
    from .wspd import OctreeClusters
    from .wspd_lit import WspdLit
    from .wspd_tiles import WspdTiles
    specs = [
        MethodSpec("brute", BruteForce, "every VPL with a shadow ray (the reference)",
                   "every VPL, one shadow ray each: the reference", map_label="VPLs per pixel"),
        MethodSpec("lightcuts", Lightcuts, "error-bounded cuts through a light tree",
                   "a binary light tree; per pixel, a cut refined until every cluster's error "
                   "bound is below `error` times the pixel's estimate (Walter et al. 2005)",
                   map_label="cut size per pixel", rmse_at_defaults=0.005),
        MethodSpec("wspd", OctreeClusters, "clusters from the well-separated pair decomposition "
                   "of the VPLs' octree", "an octree over the VPLs and its well-separated pairs; "
                   "a pixel takes the partners of its nearest VPL's leaf-to-root path as "
                   "clusters, refined until well separated from it (Bus, Mustafa and Biri)",
                   OctreeClusters.wspd, rmse_at_defaults=0.05),
        MethodSpec("octree-cut", OctreeClusters, "the same octree and test, top-down from the "
                   "root", "the same octree and separation test applied from the root, without "
                   "pairs: what the WSPD itself buys", OctreeClusters.octree_cut,
                   rmse_at_defaults=0.05),
        MethodSpec("wspd-lit", WspdLit, "lighting-aware clusters: a normal-separated light tree "
                   "cut per pixel by an error bound relative to the pixel's estimate",
                   "a light tree split by normal direction first; per pixel a cut by a "
                   "radiometric bound, walked without heap or stack", rmse_at_defaults=0.005),
        MethodSpec("wspd-tiles", WspdTiles, "pairs of pixel nodes (image tiles) and lit-tree "
                   "nodes: one error-bounded decision and shared shadow rays for a whole pixel "
                   "node", "a pixel tree per image tile paired with `wspd-lit`'s tree: one "
                   "bounded decision per (pixel node, light node), and the node's pixels share "
                   "shadow rays (after IlluminationCut)", map_label="light clusters per pixel",
                   rmse_at_defaults=0.005),
        MethodSpec("slc", StochasticLightcuts, "Stochastic Lightcuts: a cut of the light tree per "
                   "pixel, one VPL drawn through each cut node by importance, unbiased",
                   "Stochastic Lightcuts, the peer: per pixel a cut of K nodes of Lightcuts' "
                   "tree, one VPL drawn through each by bound-weighted descent and divided by its "
                   "probability: unbiased, and noisy where lights are few per node (Yuksel 2019)",
                   map_label="cut size per pixel", rmse_at_defaults=0.01),
    ]
    return {s.name: s for s in specs}


METHODS: dict[str, MethodSpec] = _registry()
METHOD_NAMES = tuple(METHODS)
DEFAULT_METHOD = "wspd-tiles"   # render's default: the fastest at equal error (docs/results.md)


def takers(name: str) -> list[str]:
    """The methods that take parameter name, in the registry's order."""
    return [s.name for s in METHODS.values() if name in s.param_names]


def _unique_params(keep) -> list[Param]:
    """Every declared parameter that keep(param) accepts, once (the first declaration: methods
    that share a parameter share its Param), in the registry's order."""
    seen: dict[str, Param] = {}
    for spec in METHODS.values():
        for p in spec.params:
            if keep(p) and p.name not in seen:
                seen[p.name] = p
    return list(seen.values())


def cli_params() -> list[Param]:
    """The parameters `wspd-cl render` takes as options."""
    return _unique_params(lambda p: p.on_cli)


def add_method_options(parser) -> None:
    """`wspd-cl render`'s method options, one per parameter of cli_params() (default None:
    each method's own), its help naming the methods that take it."""
    for p in cli_params():
        parser.add_argument(p.option, **p.argparse_kwargs(takers(p.name)))


def bench_params(kind: str) -> list[Param]:
    """The parameters the bench takes as options: kind "knob" (swept) or "fixed"."""
    return _unique_params(lambda p: p.bench == kind)


def methods_table() -> str:
    """The README's methods table (markdown), from the registry and the declarations."""
    rows = ["| method | parameters (default) | idea |", "| --- | --- | --- |"]
    for s in METHODS.values():
        name = f"`{s.name}`" + (" (default)" if s.name == DEFAULT_METHOD else "")
        params = ", ".join(p.usage() for p in s.params if p.on_cli) or "–"
        rows.append(f"| {name} | {params} | {s.idea} |")
    return "\n".join(rows) + "\n"


def method_spec(name: str) -> MethodSpec:
    """The registry entry of name; UserError naming the known ones if there is none."""
    if name not in METHODS:
        raise UserError(f"unknown method '{name}' (choose from {', '.join(METHODS)})")
    return METHODS[name]


def make_method(name: str, *, seed: int = 0, **params) -> ShadingMethod:
    """A method by name, with its parameters (None: the default); e.g. make_method("wspd",
    eps=0.5), make_method("lightcuts", error=0.02, max_cut=1000). A parameter the method does
    not take is a UserError."""
    spec = method_spec(name)
    given = {k: v for k, v in params.items() if v is not None}
    unknown = [k for k in given if k not in spec.param_names]
    if unknown:
        raise UserError("; ".join(f"--{k.replace('_', '-')} applies to --method "
                                  f"{' or '.join(takers(k)) or '(none)'}, not {name}"
                                  for k in unknown))
    return spec.make(seed=seed, **given)
