/* Light paths from the emitters -> virtual point lights. */
#include "surface.h"

/* Index of the first cdf entry > u (cdf: inclusive prefix sums normalised to 1). */
inline int sample_cdf(__global const float *cdf, int n, float u)
{
    int lo = 0, hi = n - 1;
    while (lo < hi) {
        int mid = (lo + hi) / 2;
        if (cdf[mid] > u) hi = mid; else lo = mid + 1;
    }
    return lo;
}

/* One work-item per light path, path index = first_path + gid.
 * Emitter triangles (BVH order) are sampled with probability cdf-difference (proportional to
 * luminance power), points uniformly on the triangle, directions cosine-weighted.
 * Path j writes up to max_bounces + 1 VPLs at slots [gid * (max_bounces + 1), ...) and their number
 * in count[gid]. Intensities are for ONE path: the host divides by the number of paths kept.
 *   direct VPL   : I = Le * P / lum(Le), P = sum over emitters of lum(Le) * area (so pi * I is
 *                  the flux the path carries)
 *   indirect VPL : flux *= albedo at the hit, I = flux / pi (a diffuse reflector of that flux),
 *                  its normal the shading normal there, facing the path (its position moved
 *                  by surface.h's geometric_lift on a smooth surface).
 * Mirrors and glass leave no VPL: the path goes on (surface.h: specular_bounce, the glass's
 * Fresnel choice drawn from (seed, RNG_STREAM_SPECULAR, path, k, 1) at its k-th specular bounce),
 * flux times the bounce's weight, at most MAX_SPECULAR_DEPTH specular bounces per path, which
 * do not count as bounces. */
__kernel void light_paths(uint first_path, int n_paths, uint seed, int max_bounces, float eps,
                          __global const float *emitter_cdf, __global const int *emitter_tri,
                          int n_emitters, float total_power,
                          __global const float4 *nodes, __global const float4 *tris,
                          __global const float4 *albedo, __global const float4 *emission,
                          int has_surface, __global const float4 *surface,
                          __global const int4 *tex_info, __global const uchar4 *texels,
                          __global const float *srgb, __global float4 *vpl_pos, __global float4 *vpl_normal,
                          __global float4 *vpl_intensity, __global int *count)
{
    int gid = get_global_id(0);
    if (gid >= n_paths)
        return;
    uint path = first_path + gid;
    int slot = gid * (max_bounces + 1);

    float4 r0 = uniform4(seed, 1u, path, 0u, 0u);
    float4 r1 = uniform4(seed, 1u, path, 0u, 1u);
    int tri = emitter_tri[sample_cdf(emitter_cdf, n_emitters, r0.x)];
    float su = sqrt(r0.y);
    float b1 = 1.0f - su, b2 = r0.z * su;
    float3 x = tris[3 * tri].xyz + b1 * tris[3 * tri + 1].xyz + b2 * tris[3 * tri + 2].xyz;
    float3 n = normalize(triangle_normal(tris, tri));
    float3 le = emission[tri].xyz;
    float3 intensity = le * (total_power / luminance(le));

    vpl_pos[slot] = (float4)(x, 0.0f);
    vpl_normal[slot] = (float4)(n, 0.0f);
    vpl_intensity[slot] = (float4)(intensity, 0.0f);
    int written = 1;

    float3 flux = PI_F * intensity;
    float3 d = cosine_direction(n, r1.x, r1.y);
    float3 offset = n;                           /* lifts the next ray's origin off the surface */
    SurfaceData sd = {has_surface, surface, tex_info, texels, srgb};
    int specular = 0;            /* specular bounces in the path: their Fresnel draws' index */
    int chain = 0;               /* specular bounces since the last diffuse one: the depth limit */
    for (int bounce = 1; bounce <= max_bounces;) {
        float t;
        int hit = closest_hit(x + eps * offset, d, 0.0f, INFINITY, nodes, &t);
        if (hit < 0)
            break;
        x = x + eps * offset + t * d;
        SurfaceHit h = surface_at(&sd, hit, x, tris, albedo);
        if (h.kind != SURFACE_DIFFUSE) {
            if (chain == MAX_SPECULAR_DEPTH)      /* per chain, as camera paths and the truth */
                break;
            float3 weight;
            float side;
            float u = uniform4(seed, RNG_STREAM_SPECULAR, path, (uint)specular, 1u).x;
            d = specular_bounce(&h, d, u, &weight, &side);
            offset = side * h.ng;
            flux *= weight;
            ++specular;
            ++chain;
            if (luminance(flux) <= 0.0f)
                break;
            continue;
        }
        int back = dot(h.ng, d) > 0.0f;          /* two-sided: face the incoming path */
        n = back ? -h.ns : h.ns;
        offset = back ? -h.ng : h.ng;
        flux *= h.albedo;                        /* flux leaving the bounce */
        if (luminance(flux) <= 0.0f)
            break;                               /* black surface: no VPL, path ends */
        vpl_pos[slot + written] = (float4)(geometric_lift(&h, x, n, back ? -1.0f : 1.0f, eps),
                                           (float)bounce);
        vpl_normal[slot + written] = (float4)(n, 0.0f);
        vpl_intensity[slot + written] = (float4)(flux * INV_PI, 0.0f);
        ++written;
        float4 r = uniform4(seed, 1u, path, (uint)bounce, 0u);
        d = cosine_direction(n, r.x, r.y);
        /* drawn about the shading normal: a direction below the geometric surface has f = 0
         * (it would leave from above the surface and hit it again at once) */
        if (dot(d, offset) <= 0.0f)
            break;
        chain = 0;
        ++bounce;
    }
    count[gid] = written;
}

/* The path of a launch holding its VPL of rank `wanted` (0-based over the launch's paths in
 * order; offset: the exclusive prefix sum of count): at[0] = that path's gid. */
__kernel void path_of_vpl(int n_paths, int wanted, __global const int *offset,
                          __global const int *count, __global int *at)
{
    int gid = get_global_id(0);
    if (gid < n_paths && offset[gid] <= wanted && wanted < offset[gid] + count[gid])
        at[0] = gid;
}

/* A launch's VPLs into the final arrays, in path order: the j-th VPL of path gid (j <
 * count[gid], at slot gid * per_path + j) goes to row first + offset[gid] + j where that is
 * below limit, its intensity divided by n_kept, the number of paths the set is drawn from. */
__kernel void compact_vpls(int n_paths, int per_path, int first, int limit, int n_kept,
                           __global const int *offset, __global const int *count,
                           __global const float4 *path_pos, __global const float4 *path_normal,
                           __global const float4 *path_intensity, __global float4 *vpl_pos,
                           __global float4 *vpl_normal, __global float4 *vpl_intensity)
{
    int gid = get_global_id(0);
    if (gid >= n_paths)
        return;
    for (int j = 0; j < count[gid]; ++j) {
        int row = first + offset[gid] + j, slot = gid * per_path + j;
        if (row >= limit)
            return;
        float4 c = path_intensity[slot];
        vpl_pos[row] = path_pos[slot];
        vpl_normal[row] = path_normal[slot];
        vpl_intensity[row] = (float4)(c.xyz / (float)n_kept, c.w);
    }
}
