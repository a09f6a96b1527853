/* wspd-lit: per pixel, a cut through the lit tree (wspd_cl/structures/wspd_lit_tree.py) accepted by a radiometric
 * error bound relative to the pixel's estimate. Heap-free and stackless: the decision at each
 * node is local once the estimate is known, and the tree is walked in preorder with skips.
 *
 * The lit tree's layout: lit_tree.h; top: a fixed coarse cut of top_size nodes.
 *
 * Per pixel, three steps:
 *   0. U = the unoccluded estimate of the top cut (representatives, no rays);
 *   1. a coarse cut at threshold max(COARSE_ERROR, error) * max(U, running unoccluded sum),
 *      shadow-tested: its visible sum is the pixel's estimate L, at least ESTIMATE_FLOOR times
 *      the larger of U and the coarse cut's unoccluded sum (given_estimate = 1: L is read from
 *      estimate[pixel] instead, for measuring what the estimate's error costs); its nodes,
 *      representatives and visibility are kept, up to coarse_capacity of them;
 *   2. the cut at threshold error * L: node x is accepted when its
 *      bound E_ub(x) <= threshold, dropped without a ray when E_ub(x) = 0, refined otherwise; a
 *      node whose box holds the point is always refined, an exact node always accepted. An
 *      accepted node whose representative step 1 already shadow-tested reuses that ray (a
 *      node's representative is one of its child's, so the coarse cut's rays are on the final
 *      cut's paths). Where this threshold is at most step 1's, every node step 1 refined is
 *      refined again, so the walk starts from step 1's cut (its entries, while they fit in
 *      coarse_capacity) instead of the root. */
#include "shading.h"
#include "bounds.h"
#include "lit_tree.h"

#define COARSE_ERROR 0.1f     /* step 1's error (at least the final one), relative to U */
#define ESTIMATE_FLOOR 0.01f  /* the estimate is at least this fraction of U */

/* A cut entry: node, skip, representative slot (-1: dropped), 1 visible / 2 occluded / 0 no
 * ray. */
typedef int4 Entry;
#ifndef LIT_ENTRY_BYTES
#error "LIT_ENTRY_BYTES is defined by the host (wspd_cl/device/kernel_constants.py)"
#endif
typedef char entry_size_matches_the_host[sizeof(Entry) == LIT_ENTRY_BYTES ? 1 : -1];

/* One cut being walked: its inputs and what it has gathered. */
typedef struct {
    const ShadingPoint *s;
    const BoundFrame *f;
    LitTree t;
    float dmin2, ray_eps;
    __global const float4 *nodes;
    float threshold, grow;        /* accept when bound <= max(threshold, grow * unoccluded) */
    __global const Entry *known;  /* rays to reuse, in preorder */
    int n_known, next_known;
    __global Entry *keep;         /* where the entries go, up to capacity */
    int capacity, n_kept;
    __global int *cut_nodes;      /* the first cut_capacity entries: x, or -x - 1 if dropped */
    int cut_capacity;
    float3 visible_sum;           /* shadow-tested sum of the accepted clusters */
    float unoccluded;             /* luminance of their unoccluded sum */
    float bounds;                 /* sum of their error bounds (luminance; exact nodes 0) */
    uint rays, clusters, entries;
    int occluder;                 /* bvh.h: any_hit's occluder cache */
} Cut;

inline Cut new_cut(const ShadingPoint *s, const BoundFrame *f, LitTree t, float dmin2,
                   float ray_eps, __global const float4 *nodes,
                   float threshold, float grow, __global const Entry *known, int n_known)
{
    Cut c;
    c.s = s; c.f = f; c.t = t; c.dmin2 = dmin2; c.ray_eps = ray_eps; c.nodes = nodes;
    c.threshold = threshold; c.grow = grow; c.known = known;
    c.n_known = n_known; c.next_known = 0; c.keep = 0; c.capacity = 0; c.n_kept = 0;
    c.cut_nodes = 0; c.cut_capacity = 0; c.visible_sum = (float3)(0.0f); c.unoccluded = 0.0f;
    c.bounds = 0.0f; c.rays = 0; c.clusters = 0; c.entries = 0; c.occluder = -1;
    return c;
}

/* Adds entry e (e.z < 0: dropped) to the cut's records. */
inline void record(Cut *c, Entry e)
{
    if (c->n_kept < c->capacity)
        c->keep[c->n_kept++] = e;
    else
        c->capacity = -1;                              /* overflowed: the record is partial */
    if (c->entries < (uint)c->cut_capacity)
        c->cut_nodes[c->entries] = e.z < 0 ? -e.x - 1 : e.x;
    ++c->entries;
}

/* Shades accepted node x (subtree end skip) with its representative and one shadow ray, or the
 * ray of a known entry with the same representative (one on x's path: an ancestor or x's
 * subtree). */
inline void accept(Cut *c, int x, int skip, float bound)
{
    float4 pw = LIT_POWER(c->t, x);
    int rep = as_int(pw.w);
    float3 xr = c->t.vpl_pos[rep].xyz, nr = c->t.vpl_normal[rep].xyz;
    float3 l = unoccluded_contribution(c->s, xr, nr, pw.xyz, c->dmin2);
    int state = 0;
    if (l.x + l.y + l.z > 0.0f) {
        while (c->next_known < c->n_known && c->known[c->next_known].y <= x)
            ++c->next_known;
        for (int k = c->next_known; k < c->n_known && c->known[k].x < skip && !state; ++k)
            if (c->known[k].z == rep)
                state = c->known[k].w;
        if (!state) {
            ++c->rays;
            state = visible(c->s, xr, nr, c->ray_eps, c->nodes, &c->occluder) ? 1 : 2;
        }
        if (state == 1)
            c->visible_sum += l;
        c->unoccluded += luminance(l);
    }
    ++c->clusters;
    c->bounds += bound;
    record(c, (Entry)(x, skip, rep, state));
}

/* The luminance error bound of node x at s (0: cannot reach s; INFINITY: its box holds s). */
inline float lit_bound(const Cut *c, float4 lo, float4 hi, int x)
{
    if (box_contains(lo.xyz, hi.xyz, c->s->pos))
        return INFINITY;
    return luminance(c->s->albedo * LIT_POWER(c->t, x).xyz)
           * cluster_bound(c->f, lo.xyz, hi.xyz, LIT_CONE(c->t, x), c->dmin2);
}

/* The cut of the subtrees in [x, end) (preorder; end: the skip of a node, or of the root). */
inline void walk(Cut *c, int x, int end)
{
    while (x < end) {
        float4 lo = LIT_LO(c->t, x), hi = LIT_HI(c->t, x);
        int skip = as_int(lo.w), exact = as_int(hi.w);
        float bound = exact ? 0.0f : lit_bound(c, lo, hi, x);
        if (!exact && bound > fmax(c->threshold, c->grow * c->unoccluded)) {
            x = x + 1;                                  /* refine: the first child */
            continue;
        }
        if (exact || bound > 0.0f)
            accept(c, x, skip, bound);
        else
            record(c, (Entry)(x, skip, -1, 0));         /* dropped: it cannot reach s */
        x = skip;
    }
}

/* One work-item per pixel of [offset, offset + global size). Writes radiance, shadow rays (both
 * cuts), clusters (the final cut's accepted nodes), estimate (the pixel's L, luminance),
 * bound_sum (the final cut's summed bounds: with visibility 1 they bound the pixel's error),
 * and with cut_capacity > 0 the final cut's first entries and their count. scratch: coarse_capacity
 * entries per work-item, for step 1's cut. */
__kernel void shade_wspd_lit(int offset, int n_pixels,
                             __global const float4 *g_pos, __global const float4 *g_normal,
                             __global const float4 *g_albedo, __global const float4 *g_emission,
                             __global const float4 *vpl_pos, __global const float4 *vpl_normal,
                             __global const float4 *lit_nodes,
                             __global const int *top, int top_size, float error,
                             int given_estimate, float dmin2, float ray_eps,
                             __global const float4 *nodes,
                             __global float4 *out, __global uint *rays, __global uint *clusters,
                             __global float *estimate, __global float *bound_sum,
                             __global int *cut_nodes, __global uint *cut_entries,
                             int cut_capacity, __global Entry *scratch, int coarse_capacity)
{
    int i = offset + get_global_id(0);
    if (i >= n_pixels)
        return;
    ShadingPoint s = load_shading_point(g_pos, g_normal, g_albedo, i);
    LitTree t = {lit_nodes, vpl_pos, vpl_normal};
    BoundFrame f = bound_frame(&s);
    __global Entry *coarse_cut = scratch + (size_t)get_global_id(0) * coarse_capacity;
    Cut coarse = new_cut(&s, &f, t, dmin2, ray_eps, nodes, 0.0f, 0.0f, coarse_cut, 0);
    Cut fine = coarse;
    float pixel_estimate = 0.0f;
    if (s.hit) {
        float u = cut_estimate(&s, t, top, top_size, dmin2);
        coarse.threshold = fmax(COARSE_ERROR, error) * u;
        coarse.grow = fmax(COARSE_ERROR, error);
        coarse.keep = coarse_cut;
        coarse.capacity = coarse_capacity;
        walk(&coarse, 0, as_int(LIT_LO(t, 0).w));
        pixel_estimate = given_estimate ? estimate[i]
                         : fmax(luminance(coarse.visible_sum),
                                ESTIMATE_FLOOR * fmax(u, coarse.unoccluded));
        fine = new_cut(&s, &f, t, dmin2, ray_eps, nodes, error * pixel_estimate, 0.0f,
                       coarse_cut, coarse.n_kept);
        fine.cut_nodes = cut_nodes + (size_t)i * cut_capacity;
        fine.cut_capacity = cut_capacity;
        if (coarse.capacity > 0 && fine.threshold <= coarse.threshold) {
            for (int k = 0; k < coarse.n_kept; ++k) {      /* from step 1's cut */
                Entry e = coarse_cut[k];
                if (e.z < 0)
                    record(&fine, e);
                else
                    walk(&fine, e.x, e.y);
            }
        } else {
            walk(&fine, 0, as_int(LIT_LO(t, 0).w));
        }
    }
    out[i] = (float4)(g_emission[i].xyz + fine.visible_sum, 0.0f);
    rays[i] = coarse.rays + fine.rays;
    clusters[i] = fine.clusters;
    estimate[i] = pixel_estimate;
    bound_sum[i] = fine.bounds;
    if (cut_capacity > 0)
        cut_entries[i] = fine.entries;
}

/* lit_bound for (point, normal, albedo, node) quadruples, for the tests: the luminance bound of
 * the node's unoccluded contribution (INFINITY where its box holds the point). */
__kernel void node_bounds(__global const float4 *points, __global const float4 *normals,
                          __global const float4 *albedos, __global const int *node_ids, int n,
                          __global const float4 *lit_nodes, float dmin2, __global float *out)
{
    int i = get_global_id(0);
    if (i >= n)
        return;
    ShadingPoint s = shading_point_at(points[i].xyz, normals[i].xyz, albedos[i].xyz);
    BoundFrame f = bound_frame(&s);
    LitTree t = {lit_nodes, 0, 0};
    Cut c = new_cut(&s, &f, t, dmin2, 0.0f, 0, 0.0f, 0.0f, 0, 0);
    int x = node_ids[i];
    out[i] = lit_bound(&c, LIT_LO(t, x), LIT_HI(t, x), x);
}
