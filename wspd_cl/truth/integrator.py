"""A Mitsuba 3 path tracer whose depth counts diffuse bounces only, for the truth of scenes with
mirrors, glass or cut-outs (wspd_cl/truth/mitsuba.py).

Our renderer's B bounces are B diffuse bounces of the light paths, and the gather point adds one:
a path from the camera to an emitter has at most B + 1 diffuse vertices, and any number of
specular ones on the way (up to 8 in a row; kernels/include/surface.h). Mitsuba's `path` integrator has
one depth for every kind of bounce, so no max_depth gives that: B + 2 cuts paths through glass
short, B + 2 + 8 lets diffuse-only paths bounce 8 times more. This integrator keeps the two
counts apart:

- at a vertex whose BSDF has a smooth (non-delta) part, the direct light by emitter sampling
  (next-event estimation, one shadow ray), as long as the path has fewer than max_diffuse
  diffuse vertices before it;
- an emitter hit by the camera ray or after a delta bounce (a mirror, glass, a cut-out's hole)
  adds its radiance (light that next-event estimation cannot reach through a delta bounce: the
  caustics), one hit after a diffuse bounce does not (next-event estimation took it);
- a camera path (no diffuse vertex yet) passes through the back of a single-sided shape (its
  ShapePtr in `single_sided`, set by MitsubaTruth): no vertex there, nothing counted;
- a diffuse reflection, sampled or toward an emitter, whose direction leaves on the other side
  of the geometric surface than the ray came from has f = 0 (pbrt's rule; our light paths end
  there: a direction drawn about a shading normal can point below the geometric surface);
- a bounce sampled from the BSDF: a delta one (mirror, glass, a mask's null crossing) counts
  toward max_specular in a row, a smooth one toward max_diffuse; the path ends when either is
  spent, or when its throughput is zero. No Russian roulette.

Without delta surfaces it estimates what `path` with max_depth = max_diffuse + 1 estimates (and
the test checks that). With vpl_paths it leaves out the paths a VPL renderer cannot represent,
those whose gather point (the first diffuse vertex) receives its light through a delta bounce
(a caustic on the gather point; the room seen lit in a mirror from the floor before it): the
difference between the two truths is the light such a renderer misses by construction.
"""
from __future__ import annotations

import drjit as dr      # imported with the truth only (mitsuba is an optional extra)
import mitsuba as mi

NAME = "wspd_diffuse_path"


def _integrator_class():
    """The integrator's class for the current variant (Mitsuba's base classes exist per
    variant, once one is set)."""

    class DiffuseDepthPath(mi.SamplingIntegrator):
        """Properties: max_diffuse (diffuse vertices of a path, B + 1), max_specular (delta
        bounces in a row between two diffuse vertices), vpl_paths (only the paths a VPL renderer
        can represent: none whose first diffuse vertex, the gather point, receives its light
        through a delta bounce; default false)."""

        def __init__(self, props):
            super().__init__(props)
            self.max_diffuse = int(props.get("max_diffuse", 3))
            self.max_specular = int(props.get("max_specular", 8))
            self.vpl_paths = bool(props.get("vpl_paths", False))
            self.single_sided = []      # ShapePtr of the single-sided shapes (MitsubaTruth's)

        @staticmethod
        def _same_side(si, ray, d):
            """Lanes whose direction d leaves on the geometric side that ray arrived from."""
            return dr.dot(d, si.n) * dr.dot(ray.d, si.n) < 0.0

        def _behind_single_sided(self, si, ray):
            """Lanes whose hit is the back (against the winding) of a single-sided shape."""
            single = mi.Bool(False)
            for shape in self.single_sided:
                single |= si.shape == shape
            return single & (dr.dot(si.n, ray.d) >= 0.0)

        @dr.syntax
        def sample(self, scene, sampler, ray, medium=None, active=True):
            ctx = mi.BSDFContext()
            ray = mi.Ray3f(ray)
            radiance = mi.Spectrum(0.0)
            beta = mi.Spectrum(1.0)
            diffuse = mi.UInt32(0)
            specular = mi.UInt32(0)
            after_delta = mi.Bool(True)           # the camera counts as a delta vertex
            after_first = mi.Bool(False)          # the vertex after the first diffuse one
            active = mi.Bool(active)
            while active:
                si = scene.ray_intersect(ray, active)
                # a camera path (before its first diffuse vertex) passes through the back of a
                # single-sided surface: no vertex there, the ray goes on
                through = active & si.is_valid() & (diffuse == 0) \
                    & self._behind_single_sided(si, ray)
                seen = active & ~through
                emitter = si.emitter(scene, seen & after_delta)
                if emitter is not None:
                    radiance += beta * emitter.eval(si, seen & after_delta)
                active &= si.is_valid()
                bsdf = si.bsdf(ray)
                smooth = mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
                if self.vpl_paths:    # a VPL reaches the gather point by a segment, not a mirror
                    active &= through | ~(after_first & ~smooth)
                vertex = active & ~through
                nee = vertex & smooth & (diffuse < self.max_diffuse)
                ds, weight = scene.sample_emitter_direction(si, sampler.next_2d(nee), True, nee)
                nee &= self._same_side(si, ray, ds.d)
                f = bsdf.eval(ctx, si, si.to_local(ds.d), nee)
                radiance += dr.select(nee & (ds.pdf != 0.0), beta * f * weight, 0.0)
                bs, w = bsdf.sample(ctx, si, sampler.next_1d(vertex), sampler.next_2d(vertex), vertex)
                delta = mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta) \
                    | mi.has_flag(bs.sampled_type, mi.BSDFFlags.Null)
                vertex &= delta | self._same_side(si, ray, si.to_world(bs.wo))
                active &= through | vertex
                after_first = vertex & ~delta & (diffuse == 0)
                diffuse = dr.select(vertex & ~delta, diffuse + 1, diffuse)
                specular = dr.select(vertex & delta, specular + 1, dr.select(through, specular, 0))
                active &= through | dr.select(delta, specular <= self.max_specular,
                                              diffuse < self.max_diffuse)
                beta = dr.select(through, beta, beta * w)
                active &= dr.max(beta) > 0.0
                after_delta = dr.select(through, after_delta, delta)
                ray = si.spawn_ray(dr.select(through, ray.d, si.to_world(bs.wo)))
            return radiance, mi.Bool(True), []
    return DiffuseDepthPath


_registered: set[str] = set()


def register() -> str:
    """Registers the integrator for the current Mitsuba variant (once); its plugin name. Call
    after mitsuba.set_variant."""
    variant = mi.variant()
    if variant not in _registered:
        cls = _integrator_class()
        mi.register_integrator(NAME, lambda props: cls(props))
        _registered.add(variant)
    return NAME
