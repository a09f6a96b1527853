/* wspd-lit: per pixel, a cut through the lit tree (wspd_cl/lit_tree.py) accepted by a radiometric
 * error bound relative to the pixel's estimate. Heap-free and stackless: the decision at each
 * node is local once the estimate is known, and the tree is walked in preorder with skips.
 *
 * Lit tree buffers, float4 per node in depth-first preorder (node 0 = root; the subtree of x is
 * [x, skip), its children x + 1 and skip(x + 1)):
 *   lit_lo    box lo.xyz, w = as_float(skip)
 *   lit_hi    box hi.xyz, w = as_float(exact): 1 when the node's VPLs share one position and one
 *             normal (a leaf, or coincident VPLs), so its representative is exact
 *   lit_cone  normal cone: unit axis, cosine of the widened half-angle (-1: none; bounds.h)
 *   lit_power summed RGB intensity, w = as_float(representative slot)
 * VPLs in slot order (vpl_pos, vpl_normal); top: a fixed coarse cut of top_size nodes.
 *
 * Per pixel, three steps:
 *   0. U = the unoccluded estimate of the top cut (representatives, no rays);
 *   1. a coarse cut at threshold COARSE_ERROR * max(U, running unoccluded sum), shadow-tested:
 *      its visible sum is the pixel's estimate L (its nodes, representatives and visibility are
 *      kept, up to COARSE_CAPACITY of them);
 *   2. the cut at threshold error * max(L, ESTIMATE_FLOOR * U): node x is accepted when its
 *      bound E_ub(x) <= threshold, dropped without a ray when E_ub(x) = 0, refined otherwise; a
 *      node whose box holds the point is always refined, an exact node always accepted. An
 *      accepted node whose representative step 1 already shadow-tested reuses that ray (a
 *      node's representative is one of its child's, so the coarse cut's rays are on the final
 *      cut's paths). */
#include "shading.h"
#include "bounds.h"

#define COARSE_ERROR 0.1f     /* step 1's error, relative to the unoccluded estimate */
#define ESTIMATE_FLOOR 0.05f  /* step 2's estimate is at least this fraction of U */
#define COARSE_CAPACITY 64    /* coarse-cut nodes kept for their rays */

typedef struct {
    __global const float4 *lo, *hi, *cone, *power, *vpl_pos, *vpl_normal;
} LitTree;

/* A shadow-tested cluster: node, skip, representative slot, 1 visible / 2 occluded. */
typedef int4 Traced;

/* The luminance error bound of node x at s (0: cannot reach s; INFINITY: its box holds s). */
inline float lit_bound(const ShadingPoint *s, const BoundFrame *f, LitTree t, int x, float dmin2)
{
    float4 lo = t.lo[x], hi = t.hi[x];
    if (box_contains(lo.xyz, hi.xyz, s->pos))
        return INFINITY;
    return luminance(s->albedo * t.power[x].xyz)
           * cluster_bound(f, lo.xyz, hi.xyz, t.cone[x], dmin2);
}

typedef struct {
    float3 visible_sum;      /* shadow-tested sum of the accepted clusters */
    float unoccluded;        /* luminance of their unoccluded sum */
    float bounds;            /* sum of their error bounds (luminance; exact nodes 0) */
    uint rays, clusters, entries;
} CutResult;

/* One cut of the tree at threshold (grown by the running unoccluded sum times grow when grow >
 * 0). known[0 .. n_known) (preorder): rays to reuse; keep (capacity > 0): where the accepted
 * clusters go; cut_nodes (cut_capacity > 0): the first entries of the cut, accepted x as x,
 * dropped x as -x - 1. */
inline CutResult lit_cut(const ShadingPoint *s, const BoundFrame *f, LitTree t, float dmin2, float ray_eps,
                         __global const float4 *nodes, __global const float4 *tris,
                         float threshold, float grow, const Traced *known, int n_known,
                         Traced *keep, int capacity, int *n_kept,
                         __global int *cut_nodes, int cut_capacity)
{
    CutResult r = {(float3)(0.0f), 0.0f, 0.0f, 0, 0, 0};
    int end = as_int(t.lo[0].w), j = 0, x = 0;
    while (x < end) {
        float4 hi = t.hi[x];
        int skip = as_int(t.lo[x].w), exact = as_int(hi.w);
        float bound = exact ? 0.0f : lit_bound(s, f, t, x, dmin2);
        float limit = fmax(threshold, grow * r.unoccluded);
        if (!exact && bound > limit) {
            x = x + 1;                                  /* refine: the first child */
            continue;
        }
        int entry = x;
        if (exact || bound > 0.0f) {
            float4 pw = t.power[x];
            int rep = as_int(pw.w);
            float3 xr = t.vpl_pos[rep].xyz, nr = t.vpl_normal[rep].xyz;
            float3 c = unoccluded_contribution(s, xr, nr, pw.xyz, dmin2);
            int state = 0;
            if (c.x + c.y + c.z > 0.0f) {
                while (j < n_known && known[j].y <= x)
                    ++j;
                for (int k = j; k < n_known && known[k].x < skip && !state; ++k)
                    if (known[k].z == rep)
                        state = known[k].w;
                if (!state) {
                    ++r.rays;
                    state = visible(s, xr, nr, ray_eps, nodes, tris) ? 1 : 2;
                }
                if (state == 1)
                    r.visible_sum += c;
                r.unoccluded += luminance(c);
            }
            if (*n_kept < capacity)
                keep[(*n_kept)++] = (Traced)(x, skip, rep, state);
            ++r.clusters;
            r.bounds += bound;
        } else {
            entry = -x - 1;                             /* dropped: it cannot reach s */
        }
        if (r.entries < (uint)cut_capacity)
            cut_nodes[r.entries] = entry;
        ++r.entries;
        x = skip;
    }
    return r;
}

/* One work-item per pixel of [offset, offset + global size). Writes radiance, shadow rays (both
 * cuts), clusters (the final cut's accepted nodes), estimate (the pixel's L, luminance),
 * bound_sum (the final cut's summed bounds: with visibility 1 they bound the pixel's error),
 * and with cut_capacity > 0 the final cut's first entries and their count. */
__kernel void shade_wspd_lit(int offset, int n_pixels,
                             __global const float4 *g_pos, __global const float4 *g_normal,
                             __global const float4 *g_albedo, __global const float4 *g_emission,
                             __global const float4 *vpl_pos, __global const float4 *vpl_normal,
                             __global const float4 *lit_lo, __global const float4 *lit_hi,
                             __global const float4 *lit_cone, __global const float4 *lit_power,
                             __global const int *top, int top_size, float error,
                             float dmin2, float ray_eps,
                             __global const float4 *nodes, __global const float4 *tris,
                             __global float4 *out, __global uint *rays, __global uint *clusters,
                             __global float *estimate, __global float *bound_sum,
                             __global int *cut_nodes, __global uint *cut_entries,
                             int cut_capacity)
{
    int i = offset + get_global_id(0);
    if (i >= n_pixels)
        return;
    ShadingPoint s = load_shading_point(g_pos, g_normal, g_albedo, i);
    LitTree t = {lit_lo, lit_hi, lit_cone, lit_power, vpl_pos, vpl_normal};
    BoundFrame f = bound_frame(&s);
    float3 sum = (float3)(0.0f);
    CutResult fine = {(float3)(0.0f), 0.0f, 0.0f, 0, 0, 0};
    uint coarse_rays = 0;
    float pixel_estimate = 0.0f;
    if (s.hit) {
        float u = 0.0f;
        for (int k = 0; k < top_size; ++k) {
            float4 pw = lit_power[top[k]];
            int rep = as_int(pw.w);
            u += luminance(unoccluded_contribution(&s, vpl_pos[rep].xyz, vpl_normal[rep].xyz,
                                                   pw.xyz, dmin2));
        }
        Traced known[COARSE_CAPACITY];
        int n_known = 0;
        CutResult coarse = lit_cut(&s, &f, t, dmin2, ray_eps, nodes, tris, COARSE_ERROR * u,
                                   COARSE_ERROR, known, 0, known, COARSE_CAPACITY, &n_known,
                                   cut_nodes, 0);
        coarse_rays = coarse.rays;
        pixel_estimate = fmax(luminance(coarse.visible_sum),
                              ESTIMATE_FLOOR * fmax(u, coarse.unoccluded));
        int none = 0;
        fine = lit_cut(&s, &f, t, dmin2, ray_eps, nodes, tris, error * pixel_estimate, 0.0f,
                       known, n_known, known, 0, &none,
                       cut_nodes + (size_t)i * cut_capacity, cut_capacity);
        sum = fine.visible_sum;
    }
    out[i] = (float4)(g_emission[i].xyz + sum, 0.0f);
    rays[i] = coarse_rays + fine.rays;
    clusters[i] = fine.clusters;
    estimate[i] = pixel_estimate;
    bound_sum[i] = fine.bounds;
    if (cut_capacity > 0)
        cut_entries[i] = fine.entries;
}
