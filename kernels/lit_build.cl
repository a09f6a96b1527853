/* The lit tree of wspd-lit and wspd-tiles from the device-built agglomeration (kernels/ploc.cl,
 * grouped by normal bucket), the device twin of wspd_cl/structures/wspd_lit_tree.py's lit_tree_from_light_tree:
 *   lit_leaf_normals, lit_normals  the normals' sums and boxes, bottom-up one merge round at a
 *                                  time (children were made in earlier rounds)
 *   lit_nodes                      every node written at its preorder index: box, sums, cone of
 *                                  its VPLs' normals, representative slot, flags.
 * Agglomeration arrays by node id (preorder indices and depths among them): see ploc.cl. */
#include "common.h"

__kernel void lit_leaf_normals(int n, __global const float4 *vpl_normal,
                               __global float4 *node_nsum, __global float4 *node_nlo,
                               __global float4 *node_nhi)
{
    int i = get_global_id(0);
    if (i >= n)
        return;
    float4 v = (float4)(vpl_normal[i].xyz, 0.0f);
    node_nsum[i] = node_nlo[i] = node_nhi[i] = v;
}

__kernel void lit_normals(int first, int count, __global const int2 *node_child,
                          __global float4 *node_nsum, __global float4 *node_nlo,
                          __global float4 *node_nhi)
{
    int i = get_global_id(0);
    if (i >= count)
        return;
    int x = first + i;
    int2 c = node_child[x];
    node_nsum[x] = node_nsum[c.x] + node_nsum[c.y];
    node_nlo[x] = fmin(node_nlo[c.x], node_nlo[c.y]);
    node_nhi[x] = fmax(node_nhi[c.x], node_nhi[c.y]);
}

/* Node x at its preorder index p: lo, hi (float4, w unused), power (RGB intensity, luminance),
 * cone (unit axis; half-angle in radians, pi: no bound), start, end, skip, depth, rep (the slot
 * of its representative VPL), exact (one position and one normal), bucket (-1: several). The
 * cone's axis is the normalised sum of the normals, its angle the largest to them (from the
 * largest chord |axis - normal|, accurate at small angles); an exact node's cone is its normal. */
__kernel void lit_nodes(int m, __global const float4 *node_lo, __global const float4 *node_hi,
                        __global const float4 *node_power, __global const int *node_rep,
                        __global const int *node_group, __global const int *node_size,
                        __global const int *node_start, __global const int *node_pre,
                        __global const int *node_depth, __global const float4 *node_nsum,
                        __global const float4 *node_nlo, __global const float4 *node_nhi,
                        __global const int *leaf_order, __global const float4 *vpl_normal,
                        __global float4 *lo, __global float4 *hi, __global float4 *power,
                        __global float4 *cone, __global int *start, __global int *end,
                        __global int *skip, __global int *depth, __global int *rep,
                        __global int *exact, __global int *bucket)
{
    int x = get_global_id(0);
    if (x >= m)
        return;
    int p = node_pre[x], s = node_start[x], size = node_size[x];
    float4 l = node_lo[x], h = node_hi[x];
    lo[p] = l;
    hi[p] = h;
    power[p] = node_power[x];
    start[p] = s;
    end[p] = s + size;
    skip[p] = p + 2 * size - 1;
    depth[p] = node_depth[x];
    rep[p] = node_start[node_rep[x]];        /* a leaf's start is its VPL's slot */
    bucket[p] = node_group[x];
    int one = all(l.xyz == h.xyz) && all(node_nlo[x].xyz == node_nhi[x].xyz);
    exact[p] = one;
    float3 first = vpl_normal[leaf_order[s]].xyz;
    if (one) {
        cone[p] = length(first) > 0.0f ? (float4)(first, 0.0f) : (float4)(0.0f, 0.0f, 0.0f, PI_F);
        return;
    }
    float3 sum = node_nsum[x].xyz;
    float len = length(sum);
    if (!(len > 1e-12f)) {
        cone[p] = (float4)(0.0f, 0.0f, 0.0f, PI_F);
        return;
    }
    float3 axis = sum / len;
    float chord = 0.0f;
    for (int k = s; k < s + size; ++k)
        chord = fmax(chord, length(axis - vpl_normal[leaf_order[k]].xyz));
    cone[p] = (float4)(axis, fmin(2.0f * asin(fmin(1.0f, 0.5f * chord)), PI_F));
}
