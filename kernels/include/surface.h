/* What a surface is at a hit point beyond its Lambertian albedo (wspd_cl/scene/surface.py): shading
 * normal, diffuse texture, or a perfect specular kind (mirror, smooth glass); and the specular
 * bounces of camera rays and light paths.
 *
 * Buffers (built by wspd_cl/tracing/packed_scene.py; all in BVH order):
 *   surface  : SURFACE_ROWS float4 per triangle: the shading normals at its corners n0, n1, n2
 *              (xyz; all zero: flat; n0's w: 1 for a triangle that camera paths see from its
 *              front only), (u0, v0, u1, v1), (u2, v2, texture, kind) with texture and kind as
 *              int bits (texture -1: none), (tint.xyz, ior)
 *   tex_info : int4 per texture: first texel in texels, width, height, wrap (u's mode + 3 x v's: common.h's texel_offset)
 *   texels   : uchar4, rgb sRGB-encoded, row 0 the image's top; v = 0 is its bottom row
 *   srgb     : 256 floats, the linear value of each 8-bit sRGB code
 * A scene without any of this passes has_surface = 0 (and one-element buffers): no lookup is made.
 */
#ifndef WSPD_SURFACE_H
#define WSPD_SURFACE_H

#include "bvh.h"
#include "rng.h"

#if !defined(SURFACE_ROWS) || !defined(MAX_SPECULAR_DEPTH) || !defined(RNG_STREAM_SPECULAR)
#error "SURFACE_ROWS, MAX_SPECULAR_DEPTH and RNG_STREAM_SPECULAR come from wspd_cl/device/kernel_constants.py"
#endif

#define SURFACE_DIFFUSE 0
#define SURFACE_MIRROR 1
#define SURFACE_GLASS 2

typedef struct {
    float3 ng;       /* unit geometric (winding) normal */
    float3 ns;       /* unit shading normal, on ng's side */
    float3 albedo;   /* diffuse reflectance (texture x factor) */
    float3 tint;     /* mirror reflectance, glass transmittance */
    float ior;
    int kind;
} SurfaceHit;

typedef struct {
    int has_surface;
    __global const float4 *rows;
    __global const int4 *tex_info;
    __global const uchar4 *texels;
    __global const float *srgb;
} SurfaceData;

/* Barycentric coordinates (b1, b2) of x on triangle tri (v0, e1, e2 rows of tris). */
inline float2 barycentrics(__global const float4 *tris, int tri, float3 x)
{
    float3 e1 = tris[3 * tri + 1].xyz, e2 = tris[3 * tri + 2].xyz;
    return barycentrics_of(e1, e2, x - tris[3 * tri].xyz);
}

inline float3 texel_linear(const SurfaceData *sd, int4 info, int x, int y)
{
    uchar4 c = sd->texels[info.x + texel_offset(info, x, y)];
    return (float3)(sd->srgb[c.x], sd->srgb[c.y], sd->srgb[c.z]);
}

/* Bilinear lookup of texture t at uv between texel centres, linear rgb (Texture.lookup). */
inline float3 texture_rgb(const SurfaceData *sd, int t, float2 uv)
{
    int4 info = sd->tex_info[t];
    float x = uv.x * info.y - 0.5f, y = (1.0f - uv.y) * info.z - 0.5f;
    float fx0 = floor(x), fy0 = floor(y);
    float fx = x - fx0, fy = y - fy0;
    /* far-out coordinates: keep the integer part representable (repeat is periodic) */
    int x0 = (int)clamp(fx0, -1.0e9f, 1.0e9f), y0 = (int)clamp(fy0, -1.0e9f, 1.0e9f);
    float3 a = texel_linear(sd, info, x0, y0), b = texel_linear(sd, info, x0 + 1, y0);
    float3 c = texel_linear(sd, info, x0, y0 + 1), d = texel_linear(sd, info, x0 + 1, y0 + 1);
    return (1.0f - fy) * ((1.0f - fx) * a + fx * b) + fy * ((1.0f - fx) * c + fx * d);
}

/* The surface of triangle tri at hit point x. Without surface data: the flat, untextured,
 * diffuse triangle of the winding normal and albedo[tri]. */
inline SurfaceHit surface_at(const SurfaceData *sd, int tri, float3 x,
                             __global const float4 *tris, __global const float4 *albedo)
{
    SurfaceHit h;
    h.ng = normalize(triangle_normal(tris, tri));
    h.ns = h.ng;
    h.albedo = albedo[tri].xyz;
    h.tint = (float3)(1.0f);
    h.ior = 1.0f;
    h.kind = SURFACE_DIFFUSE;
    if (!sd->has_surface)
        return h;
    __global const float4 *r = sd->rows + SURFACE_ROWS * tri;
    float4 r4 = r[4], r5 = r[5];
    h.kind = as_int(r4.w);
    h.tint = r5.xyz;
    h.ior = r5.w;
    int texture = as_int(r4.z);
    float3 n0 = r[0].xyz;
    if (texture >= 0 || any(n0 != 0.0f)) {
        float2 b = barycentrics(tris, tri, x);
        float b0 = 1.0f - b.x - b.y;
        if (any(n0 != 0.0f)) {
            float3 ns = b0 * n0 + b.x * r[1].xyz + b.y * r[2].xyz;
            float len = length(ns);
            if (len > 0.0f) {
                ns /= len;
                h.ns = dot(ns, h.ng) < 0.0f ? -ns : ns;
            }
        }
        if (texture >= 0) {
            float4 r3 = r[3];
            float2 uv = b0 * r3.xy + b.x * r3.zw + b.y * r4.xy;
            h.albedo *= texture_rgb(sd, texture, uv);
        }
    }
    return h;
}

/* 1 when a camera path along d passes through triangle tri: a single-sided triangle
 * (Surface.single_sided, glTF's doubleSided false) met from behind its winding. */
inline int behind_single_sided(const SurfaceData *sd, int tri, float3 d, __global const float4 *tris)
{
    return sd->has_surface && sd->rows[SURFACE_ROWS * tri].w != 0.0f
           && dot(triangle_normal(tris, tri), d) >= 0.0f;
}

/* The point that a shading kernel's shadow ray, leaving p + eps n along the shading normal n
 * (shading.h: visible), leaves from the geometric surface instead: p + eps (side ng - n), with
 * side ng the geometric normal on n's side (side: +1 or -1). Rays offset along the shading
 * normal start below the geometric surface where the two differ much (the shadow terminator:
 * Chiang et al. 2019, Hanika 2021); the point moves by at most 2 eps. On a flat surface (n =
 * side ng) p itself, unchanged. */
inline float3 geometric_lift(const SurfaceHit *h, float3 p, float3 n, float side, float eps)
{
    float3 g = side * h->ng;
    return all(g == n) ? p : p + eps * (g - n);
}

/* Fresnel reflectance of a smooth dielectric for unpolarised light: cos_i > 0 the cosine on the
 * incident side, eta = n_incident / n_transmitted; 1 at total internal reflection (*cos_t
 * unset), else *cos_t the transmitted cosine. */
inline float fresnel_dielectric(float cos_i, float eta, float *cos_t)
{
    float sin2_t = eta * eta * fmax(0.0f, 1.0f - cos_i * cos_i);
    if (sin2_t >= 1.0f)
        return 1.0f;
    float ct = sqrt(1.0f - sin2_t);
    *cos_t = ct;
    float rs = (eta * cos_i - ct) / (eta * cos_i + ct);
    float rp = (cos_i - eta * ct) / (cos_i + eta * ct);
    return 0.5f * (rs * rs + rp * rp);
}

/* The specular bounce of direction d at a mirror or glass hit h: the new direction, the
 * throughput factor in *weight (mirror: its tint; glass: tint on refraction, 1 on reflection,
 * the Fresnel choice made with u in [0, 1), so that the estimate stays unbiased), and in *side
 * +1 when the new direction leaves on ng's side, -1 when it goes through. */
inline float3 specular_bounce(const SurfaceHit *h, float3 d, float u, float3 *weight, float *side)
{
    /* The geometric normal alone says which side the ray comes from (glass: outside is ng's
     * side), so that entering and the side the ray leaves to agree; the shading normal on that
     * side bends the bounce, unless near a silhouette it faces away from the ray, where the
     * geometric one does. */
    float out = dot(d, h->ng) < 0.0f ? 1.0f : -1.0f;        /* ng's side the ray comes from */
    float3 n = out * h->ns;
    if (dot(d, n) >= 0.0f)
        n = out * h->ng;
    float cos_i = -dot(d, n);
    float3 reflected = d + 2.0f * cos_i * n;
    float3 next;
    if (h->kind == SURFACE_MIRROR) {
        *weight = h->tint;
        *side = out;
        next = reflected;
    } else {
        float entering = out > 0.0f ? 1.0f : 0.0f;              /* from outside (ng's side) */
        float eta = entering > 0.0f ? 1.0f / h->ior : h->ior;
        float cos_t = 0.0f;
        float f = fresnel_dielectric(cos_i, eta, &cos_t);
        if (u < f) {
            *weight = (float3)(1.0f);
            *side = out;
            next = reflected;
        } else {
            *weight = h->tint;
            *side = -out;
            next = eta * d + (eta * cos_i - cos_t) * n;
        }
    }
    /* near a silhouette a shading normal can send the ray to the other side of the geometric
     * surface than the one it is meant for: mirrored back across the geometric plane */
    float across = dot(next, h->ng) * *side;
    if (across < 0.0f)
        next -= (2.0f * across * *side) * h->ng;
    return normalize(next);
}

#endif
