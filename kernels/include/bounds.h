/* Upper bounds of the unoccluded light a cluster of lights can send (the geometric factor, to
 * be multiplied by albedo and intensity), shared by the cut methods: cluster_bound, for one
 * shading point (Lightcuts, wspd-lit); pair_bound, for every receiver of a pixel node at once
 * (wspd-tiles); both through emitter_cosine, the bound of the cosine at the lights from their
 * normal cone. Also box_contains (no method accepts a cluster whose box holds the shading
 * point), BoundFrame (a shading point with its tangent frame, made once per pixel) and
 * shading_point_at (for the bounds' test kernels). */
#ifndef WSPD_BOUNDS_H
#define WSPD_BOUNDS_H

#include "shading.h"

/* 1 when p lies in the closed box [lo, hi]: no method accepts such a cluster as a whole. */
inline int box_contains(float3 lo, float3 hi, float3 p)
{
    return all(p >= lo) && all(p <= hi);
}

/* A lit shading point at pos (normal, albedo), for the test kernels of the bounds. */
inline ShadingPoint shading_point_at(float3 pos, float3 normal, float3 albedo)
{
    ShadingPoint s;
    s.pos = pos;
    s.normal = normal;
    s.albedo = albedo;
    s.hit = 1;
    return s;
}

/* A shading point with its tangent frame (t, b, n), made once per pixel for the bounds. */
typedef struct {
    float3 pos, t, b, n;
} BoundFrame;

inline BoundFrame bound_frame(const ShadingPoint *s)
{
    BoundFrame f;
    f.pos = s->pos;
    f.n = s->normal;
    make_basis(s->normal, &f.t, &f.b);
    return f;
}

/* An upper bound of the cosine at the lights, between their normals (cone: unit axis, cosine of
 * the widened half-angle in w, -1: none) and the directions from the lights to the receivers,
 * where every vector from a receiver to a light lies in the box centre c +- h: those directions
 * lie within asin(|h| / |c|) of -c. cos(max(0, gamma - theta_cone - theta_box)), at most 0 from
 * 90 degrees on; cosines of sums and differences, no inverse trigonometry. */
inline float emitter_cosine(float3 c, float3 h, float4 cone)
{
    float cos_x = 1.0f;
    float dist2 = dot(c, c), r2 = dot(h, h);
    if (cone.w > -1.0f && dist2 > r2) {
        float inv = rsqrt(dist2);
        float cos_g = -dot(cone.xyz, c) * inv;            /* axis against centre -> p */
        float sin_g = sqrt(fmax(0.0f, 1.0f - cos_g * cos_g));
        float sin_b = sqrt(r2) * inv, cos_b = sqrt(fmax(0.0f, 1.0f - sin_b * sin_b));
        float cos_c = cone.w, sin_c = sqrt(fmax(0.0f, 1.0f - cos_c * cos_c));
        float cos_f = cos_c * cos_b - sin_c * sin_b;     /* phi = theta_cone + theta_box */
        float sin_f = sin_c * cos_b + cos_c * sin_b;
        if (sin_f > 0.0f && cos_g < cos_f)              /* phi < pi and gamma > phi */
            cos_x = cos_g * cos_f + sin_g * sin_f;       /* cos(gamma - phi) */
    }
    return cos_x;
}

/* B >= max over the node's lights of (1/pi) cos_p cos_x / max(d^2, dmin2), so that
 * rho * I_C * B bounds the node's unoccluded contribution (visibility bound 1). [lo, hi]: the
 * tight box of the lights' positions; cone: the unit axis of their normals and, in w, the cosine
 * of the half-angle about it, widened by the host by a margin that covers float32 rounding here
 * (-1: no bound from the normals).
 *   cos_p: the box in p's tangent frame is within centre +- |frame| half-extent; the cosine is
 *          at most z_max / |(min |x|, min |y|, z_max)| there, and at most z_max / d_min;
 *   cos_x: emitter_cosine, with the box of the vectors from p to the lights. */
inline float cluster_bound(const BoundFrame *f, float3 lo, float3 hi, float4 cone, float dmin2)
{
    float3 c = 0.5f * (lo + hi) - f->pos, h = 0.5f * (hi - lo);
    float z_max = dot(c, f->n) + dot(h, fabs(f->n));
    if (z_max <= 0.0f)
        return 0.0f;
    float ax = fmax(fabs(dot(c, f->t)) - dot(h, fabs(f->t)), 0.0f);
    float ay = fmax(fabs(dot(c, f->b)) - dot(h, fabs(f->b)), 0.0f);
    float cos_p = z_max * rsqrt(ax * ax + ay * ay + z_max * z_max);
    /* distance to the box, clamped as the shading clamps */
    float3 gap = fmax(fabs(c) - h, (float3)(0.0f));
    float g2 = dot(gap, gap);
    if (g2 > 0.0f)
        cos_p = fmin(cos_p, z_max * rsqrt(g2));
    float d2 = fmax(g2, dmin2);
    float cos_x = emitter_cosine(c, h, cone);
    if (cos_x <= 0.0f)
        return 0.0f;
    return INV_PI * cos_p * cos_x / d2;
}

/* The same bound for every receiver of a pixel node at once: B >= max over the pixels (positions
 * in [plo, phi], normals within pcone: unit axis, cosine of the widened half-angle in w, 1 for
 * one pixel) and the node's lights of (1/pi) cos_p cos_x / max(d^2, dmin2); 0 when no pixel can
 * receive light from the node; INFINITY when the boxes touch (refine: no pixel is accepted
 * with lights whose box holds it). Every vector from a pixel
 * to a light lies in the box D = [llo - phi, lhi - plo] (centre c, half extents h).
 *   cos_p: the cosine between pcone's axis and any vector of D is at most cos_a (the tangent
 *          frame bound of cluster_bound when z_max > 0, else z_max / max |v|); a normal of the
 *          cone is within its half-angle theta of the axis: cos_p <= cos(max(0, acos(cos_a) -
 *          theta));
 *   cos_x: emitter_cosine over D. */
inline float pair_bound(float3 plo, float3 phi, float4 pcone, float3 llo, float3 lhi,
                        float4 lcone, float dmin2)
{
    float3 c = 0.5f * (llo + lhi - plo - phi), h = 0.5f * (lhi - llo + phi - plo);
    float3 n = pcone.xyz, t, b;
    float z_max = dot(c, n) + dot(h, fabs(n));
    if (z_max <= 0.0f && pcone.w >= 1.0f)
        return 0.0f;
    /* the gap between the boxes from direct differences, so boxes that touch give exactly 0 */
    float3 gap = fmax(fmax(llo - phi, plo - lhi), (float3)(0.0f));
    float g2 = dot(gap, gap);
    float cos_a;
    if (z_max > 0.0f) {
        make_basis(n, &t, &b);
        float ax = fmax(fabs(dot(c, t)) - dot(h, fabs(t)), 0.0f);
        float ay = fmax(fabs(dot(c, b)) - dot(h, fabs(b)), 0.0f);
        cos_a = fmin(1.0f, z_max * rsqrt(ax * ax + ay * ay + z_max * z_max));
        if (g2 > 0.0f)
            cos_a = fmin(cos_a, z_max * rsqrt(g2));
    } else {
        cos_a = z_max / fmax(length(c) + length(h), 1e-30f);
    }
    float cos_p = 1.0f;
    if (cos_a < pcone.w) {
        float sin_a = sqrt(fmax(0.0f, 1.0f - cos_a * cos_a));
        cos_p = cos_a * pcone.w + sin_a * sqrt(fmax(0.0f, 1.0f - pcone.w * pcone.w));
        if (cos_p <= 0.0f)
            return 0.0f;
    }
    float cos_x = emitter_cosine(c, h, lcone);
    if (cos_x <= 0.0f)
        return 0.0f;
    if (g2 <= 0.0f)
        return INFINITY;
    return INV_PI * cos_p * cos_x / fmax(g2, dmin2);
}

#endif
