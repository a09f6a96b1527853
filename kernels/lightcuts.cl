/* Lightcuts (Walter et al. 2005): per pixel, an error-bounded cut through the light tree. */
#include "shading.h"
#include "bounds.h"

/* Light tree buffers (wspd_cl/structures/lightcuts_tree.py), float4 per node:
 *   lt_lo (box lo, as_float(left)), lt_hi (box hi, as_float(right)), left < 0 for a leaf,
 *   lt_cone (normal cone axis, cosine of the half-angle: 1 only for a cone of one direction, else
 *   widened by a margin; -1: none), lt_power (RGB intensity, as_float(rep)). */

/* A cluster of the cut: its estimate (shadow-tested representative) and its error bound. The
 * cut of each work-item is a binary max-heap on the bound, in a global scratch buffer of
 * max_cut + 1 entries per work-item (a heap of 1000 entries is too large for private memory
 * on CPU runtimes). */
typedef struct {
    float4 estimate;  /* xyz: RGB estimate, w: luminance of the error bound */
    int node;
    int visible;
} CutEntry;
#ifndef CUT_ENTRY_BYTES
#error "CUT_ENTRY_BYTES is defined by the host (wspd_cl/device/kernel_constants.py)"
#endif
typedef char cut_entry_size_matches_the_host[sizeof(CutEntry) == CUT_ENTRY_BYTES ? 1 : -1];

inline void heap_swap(__global CutEntry *h, int a, int b)
{
    CutEntry t = h[a]; h[a] = h[b]; h[b] = t;
}

inline void heap_push(__global CutEntry *h, int *n, CutEntry e)
{
    int i = (*n)++;
    h[i] = e;
    while (i > 0 && h[(i - 1) / 2].estimate.w < h[i].estimate.w) {
        heap_swap(h, i, (i - 1) / 2);
        i = (i - 1) / 2;
    }
}

inline CutEntry heap_pop(__global CutEntry *h, int *n)
{
    CutEntry top = h[0];
    h[0] = h[--(*n)];
    int i = 0;
    for (;;) {
        int l = 2 * i + 1, r = l + 1, m = i;
        if (l < *n && h[l].estimate.w > h[m].estimate.w) m = l;
        if (r < *n && h[r].estimate.w > h[m].estimate.w) m = r;
        if (m == i) break;
        heap_swap(h, i, m);
        i = m;
    }
    return top;
}

/* One work-item per pixel of [offset, offset + global size). Writes radiance, shadow rays, cut
 * size (clusters), whether max_cut stopped the refinement, the sum of the cut's error bounds
 * (luminance: with visibility 1 it bounds the pixel's error), and (cut_capacity > 0) the cut's
 * first cut_capacity nodes, at cut_nodes[pixel * cut_capacity ...], -1 past the cut's end. */
__kernel void shade_lightcuts(int offset, int n_pixels,
                              __global const float4 *g_pos, __global const float4 *g_normal,
                              __global const float4 *g_albedo, __global const float4 *g_emission,
                              __global const float4 *vpl_pos, __global const float4 *vpl_normal,
                              __global const float4 *lt_lo, __global const float4 *lt_hi,
                              __global const float4 *lt_cone, __global const float4 *lt_power,
                              int root, float error, int max_cut, float dmin2, float ray_eps,
                              __global const float4 *nodes,
                              __global float4 *out, __global uint *rays, __global uint *clusters,
                              __global uint *truncated, __global float *bound_sum,
                              __global CutEntry *heaps,
                              __global int *cut_nodes, int cut_capacity)
{
    int i = offset + get_global_id(0);
    if (i >= n_pixels)
        return;
    ShadingPoint s = load_shading_point(g_pos, g_normal, g_albedo, i);
    int occluder = -1;                 /* bvh.h: any_hit's occluder cache */
    BoundFrame f = bound_frame(&s);
    float3 emitted = g_emission[i].xyz;
    float3 sum = emitted;
    __global CutEntry *heap = heaps + (size_t)get_global_id(0) * (max_cut + 1);
    int n = 0;
    uint traced = 0, cut_truncated = 0;
    float bounds = 0.0f;
    if (s.hit) {
        int node = root, parent_rep = -1, parent_visible = 0;
        /* the root, then the two children of each refined node */
        for (int step = 0;; ++step) {
            int kids[2] = {node, -1};
            if (step > 0) {
                kids[0] = as_int(lt_lo[node].w);
                kids[1] = as_int(lt_hi[node].w);
            }
            for (int k = 0; k < (step > 0 ? 2 : 1); ++k) {
                int c = kids[k];
                float4 pw = lt_power[c];
                int rep = as_int(pw.w);
                float3 x = vpl_pos[rep].xyz, nx = vpl_normal[rep].xyz;
                CutEntry e;
                e.node = c;
                float3 estimate = unoccluded_contribution(&s, x, nx, pw.xyz, dmin2);
                e.visible = 0;
                if (estimate.x + estimate.y + estimate.z > 0.0f) {
                    if (rep == parent_rep) {
                        e.visible = parent_visible;          /* same light: same ray */
                    } else {
                        ++traced;
                        e.visible = visible(&s, x, nx, ray_eps, nodes, &occluder);
                    }
                }
                if (!e.visible)
                    estimate = (float3)(0.0f);
                float4 lo = lt_lo[c], hi = lt_hi[c], cone = lt_cone[c];
                /* a leaf is exact, and so is a node of lights at one point with one normal */
                int exact = as_int(lo.w) < 0 || (all(lo.xyz == hi.xyz) && cone.w == 1.0f);
                float bound = exact ? 0.0f : luminance(s.albedo * pw.xyz)
                                             * cluster_bound(&f, lo.xyz, hi.xyz, cone, dmin2);
                /* a cluster whose box holds p is refined first (INFINITY: its bound is taken
                 * again below if max_cut leaves it in the cut) */
                if (!exact && box_contains(lo.xyz, hi.xyz, s.pos))
                    bound = INFINITY;
                e.estimate = (float4)(estimate, bound);
                heap_push(heap, &n, e);
                sum += estimate;
            }
            float total = fmax(luminance(sum - emitted), 0.0f);
            /* a bound of 0 (a leaf, an exact node, or lights that cannot reach p) ends it too */
            if (heap[0].estimate.w <= error * total || heap[0].estimate.w <= 0.0f)
                break;
            if (n >= max_cut) {
                cut_truncated = 1;
                break;
            }
            CutEntry top = heap_pop(heap, &n);
            sum -= top.estimate.xyz;
            node = top.node;
            parent_rep = as_int(lt_power[node].w);
            parent_visible = top.visible;
        }
        /* the sum again from the cut, free of the running additions' rounding */
        sum = emitted;
        for (int k = 0; k < n; ++k) {
            int c = heap[k].node;
            float w = heap[k].estimate.w;
            if (isinf(w))
                w = luminance(s.albedo * lt_power[c].xyz)
                    * cluster_bound(&f, lt_lo[c].xyz, lt_hi[c].xyz, lt_cone[c], dmin2);
            sum += heap[k].estimate.xyz;
            bounds += w;
            if (k < cut_capacity)
                cut_nodes[(size_t)i * cut_capacity + k] = c;
        }
    }
    for (int k = n; k < cut_capacity; ++k)        /* past the cut (and for a miss): -1 */
        cut_nodes[(size_t)i * cut_capacity + k] = -1;
    out[i] = (float4)(sum, 0.0f);
    rays[i] = traced;
    clusters[i] = n;
    truncated[i] = cut_truncated;
    bound_sum[i] = bounds;
}

/* cluster_bound for (point, normal, node) triples, for the tests. */
__kernel void node_bounds(__global const float4 *points, __global const float4 *normals,
                          __global const int *node_ids, int n,
                          __global const float4 *lt_lo, __global const float4 *lt_hi,
                          __global const float4 *lt_cone, float dmin2, __global float *out)
{
    int i = get_global_id(0);
    if (i >= n)
        return;
    ShadingPoint s = shading_point_at(points[i].xyz, normals[i].xyz, (float3)(1.0f));
    int c = node_ids[i];
    BoundFrame f = bound_frame(&s);
    out[i] = cluster_bound(&f, lt_lo[c].xyz, lt_hi[c].xyz, lt_cone[c], dmin2);
}
