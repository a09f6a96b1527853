/* Ray-triangle intersection and BVH traversal (closest hit and any hit). */
#ifndef WSPD_BVH_H
#define WSPD_BVH_H

#include "common.h"

#ifndef BVH_STACK_SIZE
#error "BVH_STACK_SIZE is defined by the host (wspd_cl/device/kernel_constants.py), from the deepest BVH it builds"
#endif

/* Watertight ray-triangle test (Woop, Benthin and Wald, JCGT 2013): the ray is sheared so that
 * it runs along +z from the origin; each triangle's vertices are transformed the same way
 * whichever triangle they belong to and the edge functions are evaluated in 2-D, so a ray through
 * a shared edge or vertex hits at least one of the triangles around it. Without contraction
 * (fused multiply-adds) an edge function of a shared edge is exactly the negation of its
 * neighbour's. */

typedef struct {
    int kx, ky, kz;          /* kz: the dominant axis of d; kx, ky the others, swapped if d[kz] < 0 */
    float sx, sy, sz;        /* shear: d[kx] / d[kz], d[ky] / d[kz], 1 / d[kz] */
    float ox, oy, oz;        /* the origin, permuted */
} ShearedRay;

inline ShearedRay sheared_ray(float3 o, float3 d)
{
    float3 a = fabs(d);
    int kz = a.x > a.y ? (a.x > a.z ? 0 : 2) : (a.y > a.z ? 1 : 2);
    int kx = kz == 2 ? 0 : kz + 1, ky = kx == 2 ? 0 : kx + 1;
    float dv[3] = {d.x, d.y, d.z}, ov[3] = {o.x, o.y, o.z};
    if (dv[kz] < 0.0f) { int k = kx; kx = ky; ky = k; }
    ShearedRay r = {kx, ky, kz, dv[kx] / dv[kz], dv[ky] / dv[kz], 1.0f / dv[kz],
                    ov[kx], ov[ky], ov[kz]};
    return r;
}

/* A leaf packet of 4 triangles (rows v0.x, v0.y, v0.z, v1.x .. v2.z, index; bvh.py:
 * device_nodes): per lane, t in (tmin, tmax) or INFINITY (also for an empty lane). */
inline float4 intersect_packet(const ShearedRay *r, __global const float4 *p, float tmin, float tmax)
{
#pragma OPENCL FP_CONTRACT OFF
    float4 az = p[r->kz] - r->oz, bz = p[3 + r->kz] - r->oz, cz = p[6 + r->kz] - r->oz;
    float4 ax = (p[r->kx] - r->ox) - r->sx * az, ay = (p[r->ky] - r->oy) - r->sy * az;
    float4 bx = (p[3 + r->kx] - r->ox) - r->sx * bz, by = (p[3 + r->ky] - r->oy) - r->sy * bz;
    float4 cx = (p[6 + r->kx] - r->ox) - r->sx * cz, cy = (p[6 + r->ky] - r->oy) - r->sy * cz;
    float4 u = cx * by - cy * bx, v = ax * cy - ay * cx, w = bx * ay - by * ax;
    int4 outside = ((u < 0.0f) | (v < 0.0f) | (w < 0.0f)) & ((u > 0.0f) | (v > 0.0f) | (w > 0.0f));
    float4 det = u + v + w;
    float4 t = (r->sz * (u * az + v * bz + w * cz)) / det;
    int4 hit = !outside & (det != 0.0f) & (t > tmin) & (t < tmax);
    return select((float4)(INFINITY), t, hit);
}

/* Alpha cut-outs (wspd_cl/scene/surface.py, alpha_cutoff), only in kernels built with
 * -DWSPD_CL_CUTOUTS (wspd_cl/device/opencl.py: Device.for_scene), whose nodes buffer starts with a
 * header row (as int bits: the first row of the cut-out records, the first row of the masks)
 * before the BVH (wspd_cl/tracing/packed_scene.py: cutout_rows). Records: 2 rows per triangle in BVH
 * order, (u0, v0, u1, v1), (u2, v2, mask as int bits, cutoff; cutoff 0: opaque). Masks: a row
 * each (first row of its alpha bytes, width, height, wrap: int bits), the bytes 16 to a row,
 * row-major from the image's top. A hit where the alpha, bilinear between texel centres with
 * its texture's wrap modes (common.h: texel_offset), is below the cutoff is no hit, for every ray. */
#ifdef WSPD_CL_CUTOUTS
#define BVH_ROOT 1

inline float cutout_byte(__global const float4 *nodes, int4 mask, int x, int y)
{
    int k = texel_offset(mask, x, y);
    uchar b[16];
    vstore16(as_uchar16(nodes[mask.x + k / 16]), 0, b);
    return b[k % 16] * (1.0f / 255.0f);
}

/* The hit distances t of a packet's lanes (intersect_packet) with the lanes whose hit point on
 * o + t d falls in a hole set to INFINITY. */
inline float4 solid_hits(__global const float4 *nodes, __global const float4 *p, float3 o, float3 d,
                         float4 t4)
{
    float t[4];
    vstore4(t4, 0, t);
    int ids[4];
    vstore4(as_int4(p[9]), 0, ids);
    int4 header = as_int4(nodes[0]);
    for (int l = 0; l < 4; ++l) {
        if (t[l] == INFINITY || ids[l] < 0)
            continue;
        __global const float4 *rec = nodes + header.x + 2 * ids[l];
        float4 r1 = rec[1];
        if (!(r1.w > 0.0f))
            continue;
        float c[9];
        for (int k = 0; k < 9; ++k) {
            float row[4];
            vstore4(p[k], 0, row);
            c[k] = row[l];
        }
        float3 v0 = (float3)(c[0], c[1], c[2]);
        float3 e1 = (float3)(c[3], c[4], c[5]) - v0, e2 = (float3)(c[6], c[7], c[8]) - v0;
        float2 b = barycentrics_of(e1, e2, o + t[l] * d - v0);
        float4 r0 = rec[0];
        float2 uv = (1.0f - b.x - b.y) * r0.xy + b.x * r0.zw + b.y * r1.xy;
        int4 mask = as_int4(nodes[header.y + as_int(r1.z)]);
        float x = uv.x * mask.y - 0.5f, y = (1.0f - uv.y) * mask.z - 0.5f;
        float fx0 = floor(x), fy0 = floor(y);
        float fx = x - fx0, fy = y - fy0;
        int x0 = (int)clamp(fx0, -1.0e9f, 1.0e9f), y0 = (int)clamp(fy0, -1.0e9f, 1.0e9f);
        float alpha = (1.0f - fy) * ((1.0f - fx) * cutout_byte(nodes, mask, x0, y0)
                                     + fx * cutout_byte(nodes, mask, x0 + 1, y0))
                    + fy * ((1.0f - fx) * cutout_byte(nodes, mask, x0, y0 + 1)
                            + fx * cutout_byte(nodes, mask, x0 + 1, y0 + 1));
        if (alpha < r1.w)
            t[l] = INFINITY;
    }
    return vload4(0, t);
}
#define PACKET_HITS(sr, q, o, d, tmin, tmax) \
    solid_hits(nodes, nodes + (q), o, d, intersect_packet(sr, nodes + (q), tmin, tmax))
#else
#define BVH_ROOT 0
#define PACKET_HITS(sr, q, o, d, tmin, tmax) intersect_packet(sr, nodes + (q), tmin, tmax)
#endif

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

/* Entry distances of the 4 children of the entry at row k for t in [tmin, tmax] (INFINITY where
 * missed or absent); ref and count of each. near: per axis, the row offset (0: lo, 3: hi) of the
 * slab plane the ray meets first. A ray in a slab's plane (d = 0 there, origin on the plane)
 * gives 0 * inf = NaN for that plane, which fmin / fmax drop, as the slab then excludes nothing;
 * the exit distance is widened by 2 gamma(3) (Ize 2013) so rounding cannot miss a box that the
 * ray touches. */
inline float4 entry_boxes(__global const float4 *nodes, int k, float3 o, float3 inv_d, int3 near,
                          float tmin, float tmax, int4 *ref, int4 *count)
{
    __global const float4 *e = nodes + k;
    float4 tnx = (e[near.x] - o.x) * inv_d.x, tfx = (e[3 - near.x] - o.x) * inv_d.x;
    float4 tny = (e[1 + near.y] - o.y) * inv_d.y, tfy = (e[4 - near.y] - o.y) * inv_d.y;
    float4 tnz = (e[2 + near.z] - o.z) * inv_d.z, tfz = (e[5 - near.z] - o.z) * inv_d.z;
    float4 enter = fmax(fmax(tnx, tny), fmax(tnz, (float4)(tmin)));
    float4 leave = fmin(fmin(tfx, tfy), fmin(tfz, (float4)(tmax))) * 1.0000004f;
    *ref = as_int4(e[6]);
    *count = as_int4(e[7]);
    int4 hit = islessequal(enter, leave) & (*count >= 0);
    return select((float4)(INFINITY), enter, hit);
}

/* The near slab planes of a ray with inverse direction inv_d (a -0 direction counts as negative). */
inline int3 near_planes(float3 inv_d)
{
    return (int3)(signbit(inv_d.x) ? 3 : 0, signbit(inv_d.y) ? 3 : 0, signbit(inv_d.z) ? 3 : 0);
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
    ShearedRay sr = sheared_ray(o, d);
    int3 near = near_planes(inv_d);
    int stack[BVH_STACK_SIZE];
    float stack_t[BVH_STACK_SIZE];
    int top = 0, hit = -1;
    float best = tmax;
    stack[top] = BVH_ROOT; stack_t[top++] = tmin;
    while (top > 0) {
        --top;
        if (stack_t[top] > best)
            continue;
        int4 ref, count;
        float4 t4 = entry_boxes(nodes, stack[top], o, inv_d, near, tmin, best, &ref, &count);
        float t[4] = {t4.s0, t4.s1, t4.s2, t4.s3};
        int r[4] = {ref.s0, ref.s1, ref.s2, ref.s3}, n[4] = {count.s0, count.s1, count.s2, count.s3};
        int base = top;
        for (int c = 0; c < 4; ++c) {
            if (t[c] == INFINITY)
                continue;
            if (n[c] > 0) {
                for (int q = r[c], end = r[c] + (n[c] + 3) / 4 * 10; q < end; q += 10) {
                    float4 th = PACKET_HITS(&sr, q, o, d, tmin, best);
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
 * their box is hit, inner children visited near first. *occluder: the row of a leaf packet to
 * test first (-1: none), e.g. the one that occluded the previous ray from the same point; set to
 * the packet that occludes this ray.
 * Its lane loop mirrors closest_hit's on purpose: unpacking the lanes in a shared helper (arrays
 * written by entry_boxes) measured 4-10 % slower on PoCL. */
inline int any_hit(float3 o, float3 d, float tmin, float tmax, __global const float4 *nodes,
                   int *occluder)
{
    float3 inv_d = 1.0f / d;
    ShearedRay sr = sheared_ray(o, d);
    int3 near = near_planes(inv_d);
    if (*occluder >= 0 && any(PACKET_HITS(&sr, *occluder, o, d, tmin, tmax) != INFINITY))
        return 1;
    int stack[BVH_STACK_SIZE];
    float stack_t[BVH_STACK_SIZE];
    int top = 0;
    stack[top] = BVH_ROOT; stack_t[top++] = tmin;
    while (top > 0) {
        int4 ref, count;
        float4 t4 = entry_boxes(nodes, stack[--top], o, inv_d, near, tmin, tmax, &ref, &count);
        float t[4] = {t4.s0, t4.s1, t4.s2, t4.s3};
        int r[4] = {ref.s0, ref.s1, ref.s2, ref.s3}, n[4] = {count.s0, count.s1, count.s2, count.s3};
        int base = top;
        for (int c = 0; c < 4; ++c) {
            if (t[c] == INFINITY)
                continue;
            if (n[c] > 0) {
                for (int q = r[c], end = r[c] + (n[c] + 3) / 4 * 10; q < end; q += 10)
                    if (any(PACKET_HITS(&sr, q, o, d, tmin, tmax) != INFINITY)) {
                        *occluder = q;
                        return 1;
                    }
            } else {
                BVH_PUSH_SORTED(t[c], r[c], stack, stack_t, top, base);
            }
        }
    }
    return 0;
}

#endif
