/* Shared definitions for every wspd-cl kernel.
 *
 * Buffer layouts (all host/device structs use float4, never float3):
 *   triangles  : 3 float4 per triangle, in BVH order: v0, e1 = v1 - v0, e2 = v2 - v0 (w = 0),
 *                for normals and sampling (triangle_normal below, vpl.cl, primary.cl)
 *   BVH nodes  : the 4-wide traversal layout of bvh.h (wspd_cl/structures/bvh.py: device_nodes): entries
 *                of 8 float4 rows, one lane per child (box lo.xyz, hi.xyz, ref, count; ref and
 *                count as int bits), then leaf packets of 10 rows holding 4 triangles each (the
 *                vertices, one lane per triangle, and their BVH-order indices); see bvh.h
 *   VPLs       : pos float4 (w = bounce, 0 = on an emitter), normal float4, intensity float4 (rgb)
 */
#ifndef WSPD_COMMON_H
#define WSPD_COMMON_H

#define INV_PI 0.31830988618379067f
#define PI_F 3.14159265358979323f

inline float luminance(float3 c)
{
    return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z;
}

/* wspd_lit_tree.normal_buckets: 2 x (dominant axis of the normal, the first of equal ones) + 1 where
 * that component is negative (the light and lit trees' groups, the pixel tree's first split). */
inline int normal_bucket(float3 n)
{
    float3 a = fabs(n);
    if (a.x >= a.y && a.x >= a.z)
        return n.x < 0.0f;
    if (a.y >= a.z)
        return 2 + (n.y < 0.0f);
    return 4 + (n.z < 0.0f);
}

/* Orthonormal basis around unit vector n (Duff et al. 2017). */
inline void make_basis(float3 n, float3 *t, float3 *b)
{
    float s = n.z >= 0.0f ? 1.0f : -1.0f;
    float a = -1.0f / (s + n.z);
    float c = n.x * n.y * a;
    *t = (float3)(1.0f + s * n.x * n.x * a, s * c, -s * n.x);
    *b = (float3)(c, s + n.y * n.y * a, -n.y);
}

/* Cosine-weighted direction about unit normal n from two uniforms in [0, 1). */
inline float3 cosine_direction(float3 n, float u1, float u2)
{
    float r = sqrt(u1);
    float phi = 2.0f * PI_F * u2;
    float3 t, b;
    make_basis(n, &t, &b);
    float z = sqrt(fmax(0.0f, 1.0f - u1));
    return normalize(r * cos(phi) * t + r * sin(phi) * b + z * n);
}

/* Texel index i of an axis of n texels under mode: 0 repeat, 1 clamp to the edge, 2 mirrored
 * repeat (period 2n, its second half reversed; wspd_cl/scene/surface.py: wrapped_index). */
inline int wrapped_index(int i, int n, int mode)
{
    if (mode == 1)
        return clamp(i, 0, n - 1);
    int p = mode == 0 ? n : 2 * n;
    i %= p; i += i < 0 ? p : 0;
    return i < n ? i : p - 1 - i;
}

/* The texel (x, y) of a texture of info.y x info.z texels (info.w: u's mode + 3 x v's mode,
 * surface.py's wrap_code), as y * width + x after wrapping: the textures' lookup (surface.h)
 * and the cut-outs' (bvh.h) share it. */
inline int texel_offset(int4 info, int x, int y)
{
    return wrapped_index(y, info.z, info.w / 3) * info.y + wrapped_index(x, info.y, info.w % 3);
}

/* Barycentric coordinates (b1, b2) of the point v0 + w on the triangle of edges e1, e2 from
 * v0, from the areas of the sub-triangles (stable on thin triangles, unlike the normal
 * equations of the edges' dot products). */
inline float2 barycentrics_of(float3 e1, float3 e2, float3 w)
{
    float3 n = cross(e1, e2);
    float inv = 1.0f / dot(n, n);
    return (float2)(dot(cross(w, e2), n) * inv, dot(cross(e1, w), n) * inv);
}

/* Unnormalised geometric normal of triangle i (right-hand rule over v0, v1, v2). */
inline float3 triangle_normal(__global const float4 *tris, int i)
{
    return cross(tris[3 * i + 1].xyz, tris[3 * i + 2].xyz);
}

#endif
