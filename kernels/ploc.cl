/* The agglomerative light tree built on the device: parallel locally-ordered clustering (PLOC,
 * Meister and Bittner 2018) with the Lightcuts metric, the device twin of
 * wspd_cl/structures/lightcuts_tree.py's build_light_tree (the numpy reference the tests compare against).
 * The host (wspd_cl/structures/light_trees_on_device.py) sorts the leaves by (group, Morton code) and runs the
 * rounds; each round:
 *   ploc_costs     the metric of every cluster against its PLOC_WINDOW successors
 *   ploc_nearest   each cluster's cheapest neighbour among PLOC_WINDOW on either side
 *   ploc_mutual    mutual nearest neighbours pair up (lower position first)
 *   (if they are too few: ploc_run_pairs, Morton neighbours pairwise within a group's run)
 *   ploc_merge     each pair becomes a new node (box, cone, sums, representative)
 *   and a scan compacts the active list.
 * Node arrays (m = 2n - 1; 0 .. n-1 the leaves, then the inner nodes in merge order):
 *   node_lo, node_hi: float4 box (w unused); node_cone: float4 unit axis, half-angle (radians,
 *   pi: any direction) in w; node_half: float2 cos and sin of half that angle; node_power: float4 RGB intensity, luminance in w; node_child: int2
 *   (left, right), -1 for leaves; node_rep: int representative VPL; node_group: int (-1: mixed);
 *   node_size: int leaves; node_start: int first slot of the node's leaves; node_pre, node_depth:
 *   int preorder index and depth (0 at the root). */
#include "common.h"
#include "rng.h"

#ifndef PLOC_WINDOW
#error "PLOC_WINDOW must be defined (wspd_cl/device/kernel_constants.py)"
#endif

#define RNG_STREAM_PLOC 0x504c4f43u     /* 'PLOC': the representatives' draws */

/* Angle between unit vectors, accurate near 0 as well (acos alone is not in float32). */
inline float unit_angle(float3 a, float3 b)
{
    float d = dot(a, b);
    if (d < 0.0f)
        return PI_F - 2.0f * asin(fmin(1.0f, 0.5f * length(a + b)));
    return 2.0f * asin(fmin(1.0f, 0.5f * length(a - b)));
}

/* The smallest cone holding cones c1 and c2 (xyz unit axis, w half-angle), as lightcuts_tree.py's
 * merge_cones, widened by a float32 rounding margin. */
inline float4 merge_cone(float4 c1, float4 c2)
{
    float3 a1 = c1.xyz, a2 = c2.xyz;
    float t1 = c1.w, t2 = c2.w;
    float phi = unit_angle(a1, a2);
    if (phi + t2 <= t1)
        return c1;
    if (phi + t1 <= t2)
        return c2;
    float theta = fmin(0.5f * (phi + t1 + t2), PI_F);
    float s = sin(phi);
    float3 axis = a1;
    if (s > 1e-6f) {
        float w = theta - t1;
        axis = normalize(sin(phi - w) / s * a1 + sin(w) / s * a2);
    } else {
        theta = dot(a1, a2) > 0.0f ? fmax(t1, t2 + phi) : PI_F;
    }
    return (float4)(axis, fmin(theta * (1.0f + 4e-7f) + 1e-6f, PI_F));
}

/* cos and sin of half a cone's half-angle t (node_half), for merge_cost. */
inline float2 half_angle(float t)
{
    float c;
    float s = sincos(0.5f * t, &c);
    return (float2)(c, s);
}

/* The Lightcuts metric of merging nodes i and j: I (diag^2 + c2 (1 - cos theta)^2), theta the
 * half-angle merge_cone gives, without a transcendental call: with A = phi / 2 (phi the angle
 * between the axes: cos A = |a1 + a2| / 2, sin A = |a1 - a2| / 2), B = t1 / 2 and C = t2 / 2,
 * a cone holds the other where A <= |B - C| (cos A >= cos(B - C)), the merged cone is the whole
 * sphere where A + B + C >= pi (cos(A + B) <= -cos C: both angles lie in [0, pi]) or the axes
 * are opposite, else theta = A + B + C. */
inline float merge_cost(__global const float4 *node_lo, __global const float4 *node_hi,
                        __global const float4 *node_cone, __global const float2 *node_half,
                        __global const float4 *node_power, int i, int j, float c2)
{
    float3 d = fmax(node_hi[i].xyz, node_hi[j].xyz) - fmin(node_lo[i].xyz, node_lo[j].xyz);
    float3 a1 = node_cone[i].xyz, a2 = node_cone[j].xyz;
    float2 b = node_half[i], c = node_half[j];
    float ca = fmin(1.0f, 0.5f * length(a1 + a2)), sa = fmin(1.0f, 0.5f * length(a1 - a2));
    float cos_theta;
    if (ca >= b.x * c.x + b.y * c.y) {                   /* one cone holds the other */
        float cb = b.x * b.x - b.y * b.y, cc = c.x * c.x - c.y * c.y;
        cos_theta = fmin(cb, cc);                          /* the wider one's */
    } else {
        float cab = ca * b.x - sa * b.y, sab = sa * b.x + ca * b.y;  /* cos, sin (A + B) */
        if (cab <= -c.x || ca < 5e-7f)
            cos_theta = -1.0f;
        else
            cos_theta = cab * c.x - sab * c.y;              /* cos(A + B + C) */
    }
    float k = 1.0f - cos_theta;
    return (node_power[i].w + node_power[j].w) * (dot(d, d) + c2 * k * k);
}

/* Spread the low 21 bits of x two bits apart (morton.py's _spread). */
inline ulong spread21(ulong x)
{
    x &= 0x1fffffUL;
    x = (x | (x << 32)) & 0x1f00000000ffffUL;
    x = (x | (x << 16)) & 0x1f0000ff0000ffUL;
    x = (x | (x << 8)) & 0x100f00f00f00f00fUL;
    x = (x | (x << 4)) & 0x10c30c30c30c30c3UL;
    x = (x | (x << 2)) & 0x1249249249249249UL;
    return x;
}

/* Leaves and sort keys: leaf i is VPL i; key = group << 3 bits | the Morton code of its
 * position at bits per axis in the cube [box_lo, box_lo + 2^bits / scale) (x the highest bit of
 * each octal digit), group its normal bucket where use_buckets, else 0. */
__kernel void ploc_leaves(int n, __global const float4 *vpl_pos, __global const float4 *vpl_normal,
                          __global const float4 *vpl_intensity, float4 box_lo, float scale,
                          int bits, int use_buckets, __global float4 *node_lo, __global float4 *node_hi,
                          __global float4 *node_cone, __global float2 *node_half,
                          __global float4 *node_power, __global int2 *node_child,
                          __global int *node_rep, __global int *node_group,
                          __global int *node_size, __global ulong *keys, __global int *ids)
{
    int i = get_global_id(0);
    if (i >= n)
        return;
    float3 p = vpl_pos[i].xyz, nrm = vpl_normal[i].xyz, c = vpl_intensity[i].xyz;
    float len = length(nrm);
    float3 axis = len > 0.0f ? nrm / len : (float3)(0.0f);
    int group = use_buckets ? normal_bucket(nrm) : 0;
    node_lo[i] = node_hi[i] = (float4)(p, 0.0f);
    node_cone[i] = (float4)(axis, 0.0f);
    node_half[i] = (float2)(1.0f, 0.0f);
    node_power[i] = (float4)(c, fmax(luminance(c), 0.0f));
    node_child[i] = (int2)(-1, -1);
    node_rep[i] = i;
    node_group[i] = group;
    node_size[i] = 1;
    float3 q = clamp(floor((p - box_lo.xyz) * scale), 0.0f, (float)((1 << bits) - 1));
    ulong code = (spread21((ulong)q.x) << 2) | (spread21((ulong)q.y) << 1) | spread21((ulong)q.z);
    keys[i] = ((ulong)group << (3 * bits)) | code;
    ids[i] = i;
}

/* cost[i * PLOC_WINDOW + o - 1]: the metric of the clusters at positions i and i + o of the
 * active list (INFINITY past its end or between groups). */
__kernel void ploc_costs(int k, __global const int *active, __global const float4 *node_lo,
                         __global const float4 *node_hi, __global const float4 *node_cone,
                         __global const float2 *node_half, __global const float4 *node_power,
                         __global const int *node_group, float c2, __global float *cost)
{
    int i = get_global_id(0);
    if (i >= k)
        return;
    int a = active[i];
    for (int o = 1; o <= PLOC_WINDOW; ++o) {
        float c = INFINITY;
        if (i + o < k) {
            int b = active[i + o];
            if (node_group[a] == node_group[b])
                c = merge_cost(node_lo, node_hi, node_cone, node_half, node_power, a, b, c2);
        }
        cost[i * PLOC_WINDOW + o - 1] = c;
    }
}

/* best[i]: position of the cheapest cluster within window positions of i on either side
 * (window <= PLOC_WINDOW); equal costs prefer the pair whose lower position is even, so runs
 * of equal clusters pair up (2q, 2q + 1): the rule of the numpy build, in its order. */
__kernel void ploc_nearest(int k, int window, __global const float *cost, __global int *best,
                           __global float *best_cost)
{
    int i = get_global_id(0);
    if (i >= k)
        return;
    float bc = INFINITY;
    int b = -1, b_odd = 1;
    for (int o = 1; o <= window; ++o) {
        if (i + o < k) {
            float c = cost[i * PLOC_WINDOW + o - 1];
            int odd = i & 1;
            if (c < bc || (c == bc && !odd && b_odd)) {
                bc = c; b_odd = odd; b = i + o;
            }
        }
        if (i - o >= 0) {
            float c = cost[(i - o) * PLOC_WINDOW + o - 1];
            int odd = (i - o) & 1;
            if (c < bc || (c == bc && !odd && b_odd)) {
                bc = c; b_odd = odd; b = i - o;
            }
        }
    }
    best[i] = b;
    best_cost[i] = bc;
}

/* flag[i] = 1 where i and best[i] are mutual nearest neighbours at finite cost and i < best[i]. */
__kernel void ploc_mutual(int k, __global const int *best, __global const float *best_cost,
                          __global int *flag)
{
    int i = get_global_id(0);
    if (i >= k)
        return;
    int b = best[i];
    flag[i] = b > i && best[b] == i && isfinite(best_cost[i]);
}

/* The fallback when mutual pairs are few (chains of nearest neighbours): positions pair with
 * their successor, alternately within each run of one group (run_start: the first position of
 * i's run); across groups (every pair (2q, 2q + 1)) where across_groups. */
__kernel void ploc_run_pairs(int k, int across_groups, __global const int *active,
                             __global const int *node_group, __global const int *run_start,
                             __global int *best, __global int *flag)
{
    int i = get_global_id(0);
    if (i >= k)
        return;
    int f;
    if (across_groups)
        f = (i % 2 == 0) && i + 1 < k;
    else
        f = ((i - run_start[i]) % 2 == 0) && i + 1 < k
            && node_group[active[i]] == node_group[active[i + 1]];
    flag[i] = f;
    if (f)
        best[i] = i + 1;
}

/* The pairs (i, best[i]) of flag become nodes first_id + slot[i] (slot: the exclusive scan of
 * flag); active[i] takes the new node and gone[best[i]] = 1 marks the partner's position. */
__kernel void ploc_merge(int k, int first_id, uint seed, __global int *active,
                         __global const int *best, __global const int *flag,
                         __global const int *slot, __global float4 *node_lo,
                         __global float4 *node_hi, __global float4 *node_cone,
                         __global float2 *node_half, __global float4 *node_power,
                         __global int2 *node_child,
                         __global int *node_rep, __global int *node_group,
                         __global int *node_size, __global int *gone)
{
    int i = get_global_id(0);
    if (i >= k || !flag[i])
        return;
    int a = active[i], b = active[best[i]];
    int x = first_id + slot[i];
    node_lo[x] = fmin(node_lo[a], node_lo[b]);
    node_hi[x] = fmax(node_hi[a], node_hi[b]);
    float4 cone = merge_cone(node_cone[a], node_cone[b]);
    node_cone[x] = cone;
    node_half[x] = half_angle(cone.w);
    float4 pa = node_power[a], pb = node_power[b];
    float lum = pa.w + pb.w;
    node_power[x] = (float4)(pa.xyz + pb.xyz, lum);
    node_child[x] = (int2)(a, b);
    /* the right child's representative with probability lum(right) / lum (1/2 for no light) */
    float u = uniform4(seed, RNG_STREAM_PLOC, (uint)x, 0u, 0u).x;
    int pick_b = lum > 0.0f ? u * lum < pb.w : u < 0.5f;
    node_rep[x] = pick_b ? node_rep[b] : node_rep[a];
    node_group[x] = node_group[a] == node_group[b] ? node_group[a] : -1;
    node_size[x] = node_size[a] + node_size[b];
    active[i] = x;
    gone[best[i]] = 1;
}

/* Top-down, one merge round at a time (latest first), for the children of nodes [first, first +
 * count): leaf ranges (a child starts where its parent does, the right one after the left's
 * leaves), preorder index (the left child follows its parent, the right one 2 x (the left
 * child's leaves) - 1 nodes later) and depth. */
__kernel void ploc_top_down(int first, int count, __global const int2 *node_child,
                            __global const int *node_size, __global int *node_start,
                            __global int *node_pre, __global int *node_depth)
{
    int i = get_global_id(0);
    if (i >= count)
        return;
    int x = first + i;
    int2 c = node_child[x];
    node_start[c.x] = node_start[x];
    node_start[c.y] = node_start[x] + node_size[c.x];
    node_pre[c.x] = node_pre[x] + 1;
    node_pre[c.y] = node_pre[x] + 2 * node_size[c.x];
    node_depth[c.x] = node_depth[c.y] = node_depth[x] + 1;
}

/* leaf_order[node_start[i]] = i for the leaves. */
__kernel void ploc_leaf_order(int n, __global const int *node_start, __global int *leaf_order)
{
    int i = get_global_id(0);
    if (i < n)
        leaf_order[node_start[i]] = i;
}
