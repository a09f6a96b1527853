/* The pixel trees of wspd-tiles built on the device, from the G-buffer there: for each tile of
 * a launch, the tree wspd_cl/structures/pixel_tree.py build_pixel_tree gives it (the numpy reference),
 * written in the layout kernels/wspd_tiles.cl reads (pixel_tree_arrays):
 *   pix_nodes: 4 float4 per node, (lo, skip bits), (hi, start bits), (cone axis, cosine of the
 *              widened half-angle; 1 for one pixel), (largest albedo, end bits);
 *   pix_corners: 8 slots per node, its pixels of least and greatest x, y, x + y, x - y;
 *   order: the pixel of each slot; s_pos, s_normal, s_albedo: the G-buffer in slot order.
 * The host gives each tile's first slot and root node (tiles: int4 (root or -1, first slot, hit
 * pixels, pixels), prefix sums of the hit mask's counts, nodes and slots numbered from the
 * launch's first tile).
 *
 * One work-item per tile. Its hit pixels are sorted by normal bucket (a counting sort, stable
 * in the tile's row-major pixel order; misses last), then each node of more than one pixel is
 * split: at its first bucket boundary when it holds several buckets, else at its median along
 * the longest axis of its box, after a stable sort by that coordinate (numpy's stable argsort
 * and lexsort: the same slot order, ties included). Node ids follow from the ranges (the left
 * child of x is x + 1, the right one x + 2 (split - start)), so the nodes come out in the
 * reference's depth-first preorder. Once a tile's order is final, each node's box, albedo and
 * corners (exact: min and max of float32) and its normal cone are reduced over its slots.
 *
 * Float32 only, and no contracted multiply-adds: the longest axis is chosen from extents
 * compared exactly (each hi - lo as a float32 sum and its exact rounding error), so it is the
 * reference's choice (float64 differences of float32 coordinates); the normal cones, float64
 * in the reference, are computed in double-float arithmetic (normal_cone). */
#include "common.h"

#pragma OPENCL FP_CONTRACT OFF

#if !defined(MAX_TILE) || !defined(VSTACK)
#error "MAX_TILE and VSTACK are defined by the host (wspd_cl/device/kernel_constants.py)"
#endif
#define TILE_PIXELS (MAX_TILE * MAX_TILE)
#define MISS_BUCKET 7         /* the key of a pixel that sees nothing: after the 6 buckets */
#define SORT_RUN 8            /* the merge sort's runs, sorted by insertion first */

/* s + e = a + b exactly (Knuth's two-sum; round to nearest, no overflow). */
inline float two_sum(float a, float b, float *e)
{
    float s = a + b, bv = s - a, av = s - bv;
    *e = (a - av) + (b - bv);
    return s;
}

/* Double-float numbers (x + y, |y| at most half an ulp of x: about 48 bits), for the normal
 * cones: the float32 value of a double-float is its x. */
inline float2 df_sum(float a, float b)
{
    float e, s = two_sum(a, b, &e);
    return (float2)(s, e);
}

inline float2 df_fast(float a, float b)       /* |a| >= |b| */
{
    float s = a + b;
    return (float2)(s, b - (s - a));
}

inline float2 df_add(float2 a, float2 b)
{
    float2 s = df_sum(a.x, b.x), t = df_sum(a.y, b.y);
    s = df_fast(s.x, s.y + t.x);
    return df_fast(s.x, s.y + t.y);
}

inline float2 df_mul(float2 a, float2 b)
{
    float p = a.x * b.x;
    return df_fast(p, fma(a.x, b.x, -p) + (a.x * b.y + a.y * b.x));
}

inline float2 df_div(float2 a, float2 b)
{
    float q1 = a.x / b.x;
    float2 r = df_add(a, -df_mul(b, (float2)(q1, 0.0f)));
    float q2 = r.x / b.x;
    r = df_add(r, -df_mul(b, (float2)(q2, 0.0f)));
    return df_add(df_fast(q1, q2), (float2)(r.x / b.x, 0.0f));
}

inline float2 df_sqrt(float2 a)               /* a >= 0: one Newton step from float32's */
{
    if (a.x <= 0.0f)
        return (float2)(0.0f);
    float x = sqrt(a.x);
    float2 r = df_add(a, -df_mul((float2)(x, 0.0f), (float2)(x, 0.0f)));
    return df_fast(x, r.x / (2.0f * x));
}

/* A pixel's key: its normal's bucket (common.h), MISS_BUCKET where the camera ray hit nothing. */
inline int pixel_bucket(float4 pos, float3 n)
{
    return pos.w > 0.5f ? normal_bucket(n) : MISS_BUCKET;
}

/* 1 when the extent hi - lo (as value + error) exceeds the other, exactly. */
inline int longer(float d, float e, float other_d, float other_e)
{
    return d > other_d || (d == other_d && e > other_e);
}

/* Sorts v[0, n) (local pixel ids) stably by key[v[i]]: insertion sort of runs, then bottom-up
 * merges through tmp. */
inline void stable_sort(ushort *v, ushort *tmp, int n, const float *key)
{
    for (int s = 0; s < n; s += SORT_RUN) {
        int e = min(s + SORT_RUN, n);
        for (int i = s + 1; i < e; ++i) {
            ushort x = v[i];
            float k = key[x];
            int j = i;
            for (; j > s && key[v[j - 1]] > k; --j)
                v[j] = v[j - 1];
            v[j] = x;
        }
    }
    ushort *src = v, *dst = tmp;
    for (int width = SORT_RUN; width < n; width *= 2) {
        for (int lo = 0; lo < n; lo += 2 * width) {
            int mid = min(lo + width, n), hi = min(lo + 2 * width, n);
            int i = lo, j = mid, k = lo;
            while (i < mid && j < hi)
                dst[k++] = key[src[j]] < key[src[i]] ? src[j++] : src[i++];
            while (i < mid)
                dst[k++] = src[i++];
            while (j < hi)
                dst[k++] = src[j++];
        }
        ushort *t = src;
        src = dst;
        dst = t;
    }
    if (src != v)
        for (int i = 0; i < n; ++i)
            v[i] = src[i];
}

/* The normal cone of a node of several pixels as the reference makes it (octree.normal_cones,
 * then arrays.cone_cosines, in float64): axis a = s / |s|, s the sum of the node's normals (a =
 * 0 where |s| <= 1e-12), half-angle theta = arccos(clip(min_i dot(n_i, a), -1, 1)) (pi where
 * a = 0), and its cosine -1 from pi on, else cos(min(theta + margin, pi)). In double-float, so
 * that the float32 results are the reference's (but where a value lies within about 1e-13 of
 * a float32 rounding boundary): the normals are float32 unit vectors rounded, |n_i| = 1 -
 * O(1e-8), so 1 - dot(n_i, a) is tiny on a flat surface, and float32 would lose it (theta 0 or
 * 3.5e-4 rad where the reference has 2.4e-4). With delta = 1 - min_i dot(n_i, a), cos theta =
 * 1 - delta and sin theta = sqrt(delta (2 - delta)), so cos(theta + margin) needs no inverse
 * trigonometry (theta + margin >= pi where delta >= 1 + cos margin). n: the node's normals
 * (slots [0, count)); margin: (cos, sin) of arrays.CONE_MARGIN as double-floats. */
inline float4 normal_cone(__global const float4 *n, int count, float4 margin)
{
    float2 sx = (float2)(0.0f), sy = sx, sz = sx;
    for (int i = 0; i < count; ++i) {
        float3 v = n[i].xyz;
        sx = df_add(sx, (float2)(v.x, 0.0f));
        sy = df_add(sy, (float2)(v.y, 0.0f));
        sz = df_add(sz, (float2)(v.z, 0.0f));
    }
    float2 norm = df_sqrt(df_add(df_add(df_mul(sx, sx), df_mul(sy, sy)), df_mul(sz, sz)));
    if (!(norm.x > 1e-12f))
        return (float4)(0.0f, 0.0f, 0.0f, -1.0f);
    float2 ax = df_div(sx, norm), ay = df_div(sy, norm), az = df_div(sz, norm);
    float2 delta = (float2)(0.0f);
    for (int i = 0; i < count; ++i) {
        float3 v = n[i].xyz;
        float2 d = df_add(df_add(df_mul((float2)(v.x, 0.0f), ax), df_mul((float2)(v.y, 0.0f), ay)),
                          df_mul((float2)(v.z, 0.0f), az));
        d = df_add((float2)(1.0f, 0.0f), -d);
        if (d.x > delta.x || (d.x == delta.x && d.y > delta.y))
            delta = d;
    }
    float2 cos_m = margin.xy, sin_m = margin.zw, w;
    float2 limit = df_add((float2)(1.0f, 0.0f), cos_m);
    if (delta.x > limit.x || (delta.x == limit.x && delta.y >= limit.y))
        w = (float2)(-1.0f, 0.0f);
    else
        w = df_add(df_mul(df_add((float2)(1.0f, 0.0f), -delta), cos_m),
                   -df_mul(df_sqrt(df_mul(delta, df_add((float2)(2.0f, 0.0f), -delta))), sin_m));
    return (float4)(ax.x, ay.x, az.x, w.x);
}

/* The trees of tiles [first_tile, first_tile + n_tiles) of a width x height image cut into
 * tile x tile tiles (numbered row-major), launch tile i being tiles[i]; g_pos, g_normal,
 * g_albedo: the G-buffer (pos.w = 1 on a hit); margin: the cosine and sine of arrays.CONE_MARGIN,
 * as double-floats (cos hi, cos lo, sin hi, sin lo).
 * The depth of a tile's tree is at most VSTACK - 2 (the host checks its bound). */
__kernel void build_pixel_trees(int first_tile, int n_tiles, int width, int height, int tile,
                                __global const int4 *tiles, __global const float4 *g_pos,
                                __global const float4 *g_normal,
                                __global const float4 *g_albedo, float4 margin,
                                __global float4 *pix_nodes, __global int *pix_corners,
                                __global int *order, __global float4 *s_pos,
                                __global float4 *s_normal, __global float4 *s_albedo)
{
    int i = get_global_id(0);
    if (i >= n_tiles)
        return;
    int4 info = tiles[i];
    int root = info.x, first = info.y, hits = info.z;
    int tiles_x = (width + tile - 1) / tile, t = first_tile + i;
    int x0 = t % tiles_x * tile, y0 = t / tiles_x * tile;
    int w = min(tile, width - x0), n = info.w;

    /* the slots by bucket, stable in row-major order: slot_px holds local pixel ids */
    uchar bucket[TILE_PIXELS];
    ushort slot_px[TILE_PIXELS], tmp[TILE_PIXELS];
    float key[TILE_PIXELS];
    int at[MISS_BUCKET + 1] = {0};
    for (int p = 0; p < n; ++p) {
        int pixel = (y0 + p / w) * width + x0 + p % w;
        bucket[p] = pixel_bucket(g_pos[pixel], g_normal[pixel].xyz);
        ++at[bucket[p]];
    }
    for (int b = 0, sum = 0; b <= MISS_BUCKET; ++b) {
        int c = at[b];
        at[b] = sum;
        sum += c;
    }
    for (int p = 0; p < n; ++p)
        slot_px[at[bucket[p]]++] = p;

    /* the nodes, depth first: (first local slot, end, node), at most depth + 1 pending */
    int3 stack[VSTACK];
    int top = 0;
    if (root >= 0)
        stack[top++] = (int3)(0, hits, root);
    while (top > 0) {
        int3 r = stack[--top];
        int a = r.x, b = r.y, x = r.z;
        pix_nodes[4 * x].w = as_float(x + 2 * (b - a) - 1);
        pix_nodes[4 * x + 1].w = as_float(first + a);
        pix_nodes[4 * x + 3].w = as_float(first + b);
        if (b - a < 2)
            continue;
        int split = a + 1;
        while (split < b && bucket[slot_px[split]] == bucket[slot_px[a]])
            ++split;
        if (split == b) {             /* one bucket: the median along the box's longest axis */
            float3 lo = (float3)(INFINITY), hi = (float3)(-INFINITY);
            for (int j = a; j < b; ++j) {
                int p = slot_px[j];
                float3 q = g_pos[(y0 + p / w) * width + x0 + p % w].xyz;
                lo = fmin(lo, q);
                hi = fmax(hi, q);
            }
            float ex, ey, ez;
            float dx = two_sum(hi.x, -lo.x, &ex), dy = two_sum(hi.y, -lo.y, &ey);
            float dz = two_sum(hi.z, -lo.z, &ez);
            int axis = 0;
            float d = dx, e = ex;
            if (longer(dy, ey, d, e)) {
                axis = 1;
                d = dy;
                e = ey;
            }
            if (longer(dz, ez, d, e))
                axis = 2;
            for (int j = a; j < b; ++j) {
                int p = slot_px[j];
                float4 q = g_pos[(y0 + p / w) * width + x0 + p % w];
                key[p] = axis == 0 ? q.x : axis == 1 ? q.y : q.z;
            }
            stable_sort(slot_px + a, tmp, b - a, key);
            split = (a + b) / 2;
        }
        stack[top++] = (int3)(split, b, x + 2 * (split - a));
        stack[top++] = (int3)(a, split, x + 1);
    }

    /* the G-buffer in slot order */
    for (int j = 0; j < n; ++j) {
        int p = slot_px[j];
        int pixel = (y0 + p / w) * width + x0 + p % w;
        order[first + j] = pixel;
        s_pos[first + j] = g_pos[pixel];
        s_normal[first + j] = g_normal[pixel];
        s_albedo[first + j] = g_albedo[pixel];
    }

    /* per node, its reductions over its slots */
    for (int x = root; x >= 0 && x < root + 2 * hits - 1; ++x) {
        int a = as_int(pix_nodes[4 * x + 1].w), b = as_int(pix_nodes[4 * x + 3].w);
        float3 lo = (float3)(INFINITY), hi = (float3)(-INFINITY), alb = (float3)(-INFINITY);
        int best[8], value[8];
        for (int j = a; j < b; ++j) {
            float3 q = s_pos[j].xyz;
            lo = fmin(lo, q);
            hi = fmax(hi, q);
            alb = fmax(alb, s_albedo[j].xyz);
            int px = order[j] % width, py = order[j] / width;
            int v[8] = {px, width - px, py, height - py, px + py, width + height - px - py,
                        px - py + height, width - px + py};
            for (int k = 0; k < 8; ++k)
                if (j == a || v[k] < value[k]) {
                    value[k] = v[k];
                    best[k] = j;
                }
        }
        float4 cone = b - a == 1 ? (float4)(s_normal[a].xyz, 1.0f)
                                 : normal_cone(s_normal + a, b - a, margin);
        pix_nodes[4 * x].xyz = lo;
        pix_nodes[4 * x + 1].xyz = hi;
        pix_nodes[4 * x + 2] = cone;
        pix_nodes[4 * x + 3].xyz = alb;
        for (int k = 0; k < 8; ++k)
            pix_corners[8 * x + k] = best[k];
    }
}
