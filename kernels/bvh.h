/* Ray-triangle intersection and BVH traversal (closest hit and any hit). */
#ifndef WSPD_BVH_H
#define WSPD_BVH_H

#include "common.h"

#ifndef BVH_STACK_SIZE
#error "BVH_STACK_SIZE is defined by the host (bvh.py), from the deepest BVH it builds"
#endif

/* Moller-Trumbore on a leaf packet of 4 triangles (rows v0.x, v0.y, v0.z, e1.x .. e2.z, index;
 * bvh.py: device_nodes): per lane, t in (tmin, tmax) or INFINITY (also for an empty lane). */
inline float4 intersect_packet(float3 o, float3 d, __global const float4 *p, float tmin, float tmax)
{
    float4 e1x = p[3], e1y = p[4], e1z = p[5], e2x = p[6], e2y = p[7], e2z = p[8];
    float4 px = d.y * e2z - d.z * e2y, py = d.z * e2x - d.x * e2z, pz = d.x * e2y - d.y * e2x;
    float4 det = e1x * px + e1y * py + e1z * pz;
    float4 inv = 1.0f / det;
    float4 sx = o.x - p[0], sy = o.y - p[1], sz = o.z - p[2];
    float4 u = (sx * px + sy * py + sz * pz) * inv;
    float4 qx = sy * e1z - sz * e1y, qy = sz * e1x - sx * e1z, qz = sx * e1y - sy * e1x;
    float4 v = (d.x * qx + d.y * qy + d.z * qz) * inv;
    float4 t = (e2x * qx + e2y * qy + e2z * qz) * inv;
    int4 hit = (det != 0.0f) & (u >= 0.0f) & (u <= 1.0f) & (v >= 0.0f) & (u + v <= 1.0f)
             & (t > tmin) & (t < tmax);
    return select((float4)(INFINITY), t, hit);
}

/* Slab test; returns the entry distance or INFINITY when the box is missed in [tmin, tmax]. */
inline float intersect_box(float3 o, float3 inv_d, float3 lo, float3 hi, float tmin, float tmax)
{
    float3 t0 = (lo - o) * inv_d, t1 = (hi - o) * inv_d;
    float3 tn = fmin(t0, t1), tf = fmax(t0, t1);
    float enter = fmax(fmax(tn.x, tn.y), fmax(tn.z, tmin));
    float leave = fmin(fmin(tf.x, tf.y), fmin(tf.z, tmax));
    return enter <= leave ? enter : INFINITY;
}

/* The traversal layout (bvh.py: device_nodes): 8 float4 per entry, its 4 children in the
 * lanes: lo.x, lo.y, lo.z, hi.x, hi.y, hi.z, ref, count; count > 0: a leaf over triangles
 * [ref, ref + count); 0: the entry ref; < 0: no child. The four boxes are tested together. */

/* Entry distances of the 4 children of the entry at row k for t in [tmin, tmax] (INFINITY where missed or
 * absent); ref and count of each. */
inline float4 entry_boxes(__global const float4 *nodes, int k, float3 o, float3 inv_d,
                          float tmin, float tmax, int4 *ref, int4 *count)
{
    __global const float4 *e = nodes + k;
    float4 t0x = (e[0] - o.x) * inv_d.x, t1x = (e[3] - o.x) * inv_d.x;
    float4 t0y = (e[1] - o.y) * inv_d.y, t1y = (e[4] - o.y) * inv_d.y;
    float4 t0z = (e[2] - o.z) * inv_d.z, t1z = (e[5] - o.z) * inv_d.z;
    float4 enter = fmax(fmax(fmin(t0x, t1x), fmin(t0y, t1y)), fmax(fmin(t0z, t1z), (float4)(tmin)));
    float4 leave = fmin(fmin(fmax(t0x, t1x), fmax(t0y, t1y)), fmin(fmax(t0z, t1z), (float4)(tmax)));
    *ref = as_int4(e[6]);
    *count = as_int4(e[7]);
    int4 hit = islessequal(enter, leave) & (*count >= 0);
    return select((float4)(INFINITY), enter, hit);
}

/* Push children c (0..3) of an entry with entry distance t (inner, hit) onto the stack, each
 * slid under the nearer ones already pushed by this entry (from `base`), so the nearest is on
 * top. */
#define BVH_PUSH_SORTED(t, r, stack, stack_t, top, base)                                    \
    do {                                                                                    \
        int j_ = (top)++;                                                                   \
        while (j_ > (base) && stack_t[j_ - 1] < (t)) {                                      \
            stack[j_] = stack[j_ - 1]; stack_t[j_] = stack_t[j_ - 1]; --j_;                 \
        }                                                                                   \
        stack[j_] = (r); stack_t[j_] = (t);                                                 \
    } while (0)

/* Closest hit along o + t d for t in (tmin, tmax); returns the triangle (BVH order) or -1.
 * Leaves are tested as soon as their box is hit; inner children are visited near first, and the
 * stack keeps their entry distances, so a pop past the closest hit so far needs no box test. */
inline int closest_hit(float3 o, float3 d, float tmin, float tmax,
                       __global const float4 *nodes, float *t_hit)
{
    float3 inv_d = 1.0f / d;
    int stack[BVH_STACK_SIZE];
    float stack_t[BVH_STACK_SIZE];
    int top = 0, hit = -1;
    float best = tmax;
    stack[top] = 0; stack_t[top++] = tmin;
    while (top > 0) {
        --top;
        if (stack_t[top] > best)
            continue;
        int4 ref, count;
        float4 t4 = entry_boxes(nodes, stack[top], o, inv_d, tmin, best, &ref, &count);
        float t[4] = {t4.s0, t4.s1, t4.s2, t4.s3};
        int r[4] = {ref.s0, ref.s1, ref.s2, ref.s3}, n[4] = {count.s0, count.s1, count.s2, count.s3};
        int base = top;
        for (int c = 0; c < 4; ++c) {
            if (t[c] == INFINITY)
                continue;
            if (n[c] > 0) {
                for (int q = r[c], end = r[c] + (n[c] + 3) / 4 * 10; q < end; q += 10) {
                    float4 th = intersect_packet(o, d, nodes + q, tmin, best);
                    float m = fmin(fmin(th.s0, th.s1), fmin(th.s2, th.s3));
                    int4 pick = select((int4)(-1), as_int4(nodes[q + 9]), th == m);
                    int h = max(max(pick.s0, pick.s1), max(pick.s2, pick.s3));
                    hit = m < best ? h : hit;
                    best = fmin(best, m);
                }
            } else {
                BVH_PUSH_SORTED(t[c], r[c], stack, stack_t, top, base);
            }
        }
    }
    *t_hit = best;
    return hit;
}

/* 1 when any triangle intersects o + t d for t in (tmin, tmax). Leaves are tested as soon as
 * their box is hit, inner children visited near first. */
inline int any_hit(float3 o, float3 d, float tmin, float tmax, __global const float4 *nodes)
{
    float3 inv_d = 1.0f / d;
    int stack[BVH_STACK_SIZE];
    float stack_t[BVH_STACK_SIZE];
    int top = 0;
    stack[top] = 0; stack_t[top++] = tmin;
    while (top > 0) {
        int4 ref, count;
        float4 t4 = entry_boxes(nodes, stack[--top], o, inv_d, tmin, tmax, &ref, &count);
        float t[4] = {t4.s0, t4.s1, t4.s2, t4.s3};
        int r[4] = {ref.s0, ref.s1, ref.s2, ref.s3}, n[4] = {count.s0, count.s1, count.s2, count.s3};
        int base = top;
        for (int c = 0; c < 4; ++c) {
            if (t[c] == INFINITY)
                continue;
            if (n[c] > 0) {
                for (int q = r[c], end = r[c] + (n[c] + 3) / 4 * 10; q < end; q += 10)
                    if (any(intersect_packet(o, d, nodes + q, tmin, tmax) != INFINITY))
                        return 1;
            } else {
                BVH_PUSH_SORTED(t[c], r[c], stack, stack_t, top, base);
            }
        }
    }
    return 0;
}

#endif
