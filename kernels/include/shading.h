/* Shading of a Lambertian point by a (cluster of) virtual point light(s), shared by every method.
 *
 *   L_i(p) = V(p, x_i) * (rho_p / pi) * I_i * max(0, cos theta_p) * max(0, cos theta_i)
 *            / max(d^2, d_min^2)
 */
#ifndef WSPD_SHADING_H
#define WSPD_SHADING_H

#include "bvh.h"

/* G-buffer of one pixel: pos.w = 1 where the camera ray hit, normal faces the camera. Functions
 * take it by pointer to private memory. */
typedef struct {
    float3 pos, normal, albedo;
    int hit;
} ShadingPoint;

inline ShadingPoint load_shading_point(__global const float4 *g_pos, __global const float4 *g_normal,
                                       __global const float4 *g_albedo, int i)
{
    ShadingPoint s;
    float4 p = g_pos[i];
    s.pos = p.xyz;
    s.hit = p.w > 0.5f;
    s.normal = g_normal[i].xyz;
    s.albedo = g_albedo[i].xyz;
    return s;
}

/* Unoccluded contribution of a light at x (normal nx, intensity I) to s; 0 when either side
 * faces away. */
inline float3 unoccluded_contribution(const ShadingPoint *s, float3 x, float3 nx, float3 I,
                                      float dmin2)
{
    float3 w = x - s->pos;
    float d2 = dot(w, w);
    if (d2 <= 0.0f)
        return (float3)(0.0f);
    float inv_d = rsqrt(d2);
    float cos_p = dot(s->normal, w) * inv_d;
    float cos_x = -dot(nx, w) * inv_d;
    if (cos_p <= 0.0f || cos_x <= 0.0f)
        return (float3)(0.0f);
    return s->albedo * INV_PI * I * (cos_p * cos_x / fmax(d2, dmin2));
}

/* 1 when the segment between s (lifted by eps along its normal) and x (lifted along nx) is free.
 * Built with -DWSPD_CL_SKIP_SHADOW_RAYS every light counts as visible and no ray is traced: the
 * benchmark's measure of how much of a method's render time its shadow rays take. */
inline int visible(const ShadingPoint *s, float3 x, float3 nx, float eps,
                   __global const float4 *nodes, int *occluder)
{
#ifdef WSPD_CL_SKIP_SHADOW_RAYS
    return 1;
#endif
    float3 o = s->pos + eps * s->normal;
    float3 w = (x + eps * nx) - o;
    float len = length(w);
    if (len <= eps)
        return 1;
    return !any_hit(o, w / len, 0.0f, len - eps, nodes, occluder);
}

#endif
