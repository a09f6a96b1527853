/* Stochastic Lightcuts (Yuksel 2019): per shading point a cut of at most cut_size nodes of the
 * light tree, then one VPL of each cut node drawn by descending its subtree, each child chosen in
 * proportion to its importance, the VPL's contribution divided by the probability of drawing it
 * (an unbiased estimate of the node's light), one shadow ray each.
 *
 * The cut: the root, then the cut node of the largest importance refined into its two children,
 * until the cut holds cut_size nodes or only exact nodes (one VPL, or lights at one point with one
 * normal). Importance of a node for a shading point: luminance(albedo x intensity) x
 * cluster_bound (bounds.h), the bound of its unoccluded light, which is 0 only where none of its
 * lights can reach the point; of an exact node, its unoccluded light. No shadow ray is traced to
 * choose the cut (Lightcuts traces one per node). */
#include "shading.h"
#include "bounds.h"
#include "rng.h"

/* Built with -DWSPD_CL_SLC_SKIP_DESCENT a cut node's light is taken at its representative and
 * nothing is drawn (biased): docs/slc_measure.py's measure of what choosing the cut alone costs,
 * the most that a cut shared by a block of pixels (Lin and Yuksel 2020) could save. */
#ifdef WSPD_CL_SLC_SKIP_DESCENT
#define SLC_DESCENDS 0
#else
#define SLC_DESCENDS 1
#endif

#ifndef RNG_STREAM_SLC
#error "RNG_STREAM_SLC is defined by the host (wspd_cl/device/kernel_constants.py)"
#endif
#ifndef SLC_ENTRY_BYTES
#error "SLC_ENTRY_BYTES is defined by the host (wspd_cl/device/kernel_constants.py)"
#endif

/* An entry of a work-item's cut: the node and its refinement priority (its importance; -1 for an
 * exact node, which is never refined). A binary max-heap on the priority, cut_size entries per
 * work-item in a global scratch buffer. */
typedef struct {
    float priority;
    int node;
} SlcEntry;
typedef char slc_entry_size_matches_the_host[sizeof(SlcEntry) == SLC_ENTRY_BYTES ? 1 : -1];

inline void slc_swap(__global SlcEntry *h, int a, int b)
{
    SlcEntry t = h[a]; h[a] = h[b]; h[b] = t;
}

inline void slc_push(__global SlcEntry *h, int *n, SlcEntry e)
{
    int i = (*n)++;
    h[i] = e;
    while (i > 0 && h[(i - 1) / 2].priority < h[i].priority) {
        slc_swap(h, i, (i - 1) / 2);
        i = (i - 1) / 2;
    }
}

/* Replace the top by e and sift it down (a pop and a push in one). */
inline void slc_replace_top(__global SlcEntry *h, int n, SlcEntry e)
{
    h[0] = e;
    int i = 0;
    for (;;) {
        int l = 2 * i + 1, r = l + 1, m = i;
        if (l < n && h[l].priority > h[m].priority) m = l;
        if (r < n && h[r].priority > h[m].priority) m = r;
        if (m == i) break;
        slc_swap(h, i, m);
        i = m;
    }
}

/* 1 for a node whose light is one point light: a leaf (VPL c), or lights at one point with one
 * normal (its light is exactly its summed intensity at its representative, as in Lightcuts). */
inline int slc_exact(__global const float4 *lt_lo, __global const float4 *lt_hi,
                     __global const float4 *lt_cone, int c)
{
    float4 lo = lt_lo[c];
    return as_int(lo.w) < 0 || (all(lo.xyz == lt_hi[c].xyz) && lt_cone[c].w == 1.0f);
}

/* The unoccluded light of exact node c at s; x, nx: the light's position and normal. */
inline float3 slc_exact_light(const ShadingPoint *s, int c, __global const float4 *lt_lo,
                              __global const float4 *lt_power, __global const float4 *vpl_pos,
                              __global const float4 *vpl_normal,
                              __global const float4 *vpl_intensity, float dmin2,
                              float3 *x, float3 *nx)
{
    int leaf = as_int(lt_lo[c].w) < 0;
    int v = leaf ? c : as_int(lt_power[c].w);
    *x = vpl_pos[v].xyz;
    *nx = vpl_normal[v].xyz;
    return unoccluded_contribution(s, *x, *nx, leaf ? vpl_intensity[v].xyz : lt_power[c].xyz,
                                   dmin2);
}

/* The importance of node c for s (see the top of the file): an exact node's light, else its
 * bound. */
inline float slc_importance(const ShadingPoint *s, const BoundFrame *f, int c,
                            __global const float4 *lt_lo, __global const float4 *lt_hi,
                            __global const float4 *lt_cone, __global const float4 *lt_power,
                            __global const float4 *vpl_pos, __global const float4 *vpl_normal,
                            __global const float4 *vpl_intensity, float dmin2)
{
    float3 x, nx;
    if (slc_exact(lt_lo, lt_hi, lt_cone, c))
        return luminance(slc_exact_light(s, c, lt_lo, lt_power, vpl_pos, vpl_normal,
                                         vpl_intensity, dmin2, &x, &nx));
    return luminance(s->albedo * lt_power[c].xyz)
           * cluster_bound(f, lt_lo[c].xyz, lt_hi[c].xyz, lt_cone[c], dmin2);
}

/* One work-item per shading point of [offset, offset + global size). seed: the render's; the
 * draws of cut node k of point i are uniform4(seed, RNG_STREAM_SLC, i, k, level / 4), so the
 * image does not depend on the device or the batch. Writes radiance, shadow rays and the cut's
 * size (clusters). */
__kernel void shade_slc(int offset, int n_pixels,
                        __global const float4 *g_pos, __global const float4 *g_normal,
                        __global const float4 *g_albedo, __global const float4 *g_emission,
                        __global const float4 *vpl_pos, __global const float4 *vpl_normal,
                        __global const float4 *vpl_intensity,
                        __global const float4 *lt_lo, __global const float4 *lt_hi,
                        __global const float4 *lt_cone, __global const float4 *lt_power,
                        int root, int cut_size, uint seed, float dmin2, float ray_eps,
                        __global const float4 *nodes,
                        __global float4 *out, __global uint *rays, __global uint *clusters,
                        __global SlcEntry *heaps)
{
    int i = offset + get_global_id(0);
    if (i >= n_pixels)
        return;
    ShadingPoint s = load_shading_point(g_pos, g_normal, g_albedo, i);
    int occluder = -1;                 /* bvh.h: any_hit's occluder cache */
    float3 sum = g_emission[i].xyz;
    uint traced = 0;
    int n = 0;
    if (s.hit) {
        BoundFrame f = bound_frame(&s);
        __global SlcEntry *cut = heaps + (size_t)get_global_id(0) * cut_size;
        SlcEntry e;
        e.node = root;
        e.priority = slc_exact(lt_lo, lt_hi, lt_cone, root) ? -1.0f : 0.0f;
        slc_push(cut, &n, e);
        /* refine the top while it is an inner node and the cut has room for one more */
        while (n < cut_size && cut[0].priority >= 0.0f) {
            int c = cut[0].node;
            int kids[2] = {as_int(lt_lo[c].w), as_int(lt_hi[c].w)};
            for (int k = 0; k < 2; ++k) {
                e.node = kids[k];
                e.priority = slc_exact(lt_lo, lt_hi, lt_cone, kids[k]) ? -1.0f
                             : slc_importance(&s, &f, kids[k], lt_lo, lt_hi, lt_cone, lt_power,
                                              vpl_pos, vpl_normal, vpl_intensity, dmin2);
                if (k == 0)
                    slc_replace_top(cut, n, e);
                else
                    slc_push(cut, &n, e);
            }
        }
        /* one VPL of each cut node, drawn by importance */
        for (int k = 0; k < n; ++k) {
            int c = cut[k].node;
            float p = 1.0f;
            float4 u;
            for (int level = 0; SLC_DESCENDS && !slc_exact(lt_lo, lt_hi, lt_cone, c); ++level) {
                if ((level & 3) == 0)
                    u = uniform4(seed, RNG_STREAM_SLC, (uint)i, (uint)k, (uint)(level >> 2));
                float ui = (level & 3) == 0 ? u.x : (level & 3) == 1 ? u.y
                           : (level & 3) == 2 ? u.z : u.w;
                int l = as_int(lt_lo[c].w), r = as_int(lt_hi[c].w);
                float wl = slc_importance(&s, &f, l, lt_lo, lt_hi, lt_cone, lt_power,
                                          vpl_pos, vpl_normal, vpl_intensity, dmin2);
                float wr = slc_importance(&s, &f, r, lt_lo, lt_hi, lt_cone, lt_power,
                                          vpl_pos, vpl_normal, vpl_intensity, dmin2);
                if (!(wl + wr > 0.0f) || !isfinite(wl + wr)) {
                    /* no light of c reaches s (or a bound overflowed): by intensity, then evenly */
                    wl = luminance(lt_power[l].xyz);
                    wr = luminance(lt_power[r].xyz);
                    if (!(wl + wr > 0.0f) || !isfinite(wl + wr))
                        wl = wr = 1.0f;
                }
                float pk;
                c = choose_left(wl, wr, ui, &pk) ? l : r;   /* rng.h: pk is the draw's own */
                p *= pk;
            }
            float3 x, nx;
            float3 contribution = slc_exact_light(&s, c, lt_lo, lt_power, vpl_pos, vpl_normal,
                                                  vpl_intensity, dmin2, &x, &nx);
            if (contribution.x + contribution.y + contribution.z <= 0.0f || !(p > 0.0f))
                continue;
            ++traced;
            if (visible(&s, x, nx, ray_eps, nodes, &occluder))
                sum += contribution / p;
        }
    }
    out[i] = (float4)(sum, 0.0f);
    rays[i] = traced;
    clusters[i] = n;
}
