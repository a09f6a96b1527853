/* Camera rays -> G-buffer. */
#include "surface.h"

#ifndef RNG_STREAM_CAMERA
#error "RNG_STREAM_CAMERA must be defined (wspd_cl/device/kernel_constants.py)"
#endif

/* One work-item per gather point of the width x height grid of strata (row-major, y = 0 at the
 * top; wspd_cl/tracing/gbuffer.py): jittered: 0, the ray through the stratum's centre; 1, through a
 * point of the stratum drawn from (seed, RNG_STREAM_CAMERA, gather point id).
 * camera: origin, forward (unit), right and up scaled by tan(fov / 2) (and the aspect ratio).
 * The ray follows mirrors and glass (surface.h: specular_bounce, the glass's Fresnel choice drawn
 * from (seed, RNG_STREAM_SPECULAR, gather point id, depth, 0)) to the first diffuse surface, at
 * most MAX_SPECULAR_DEPTH bounces (beyond: black, as a miss); eps offsets the bounces' origins.
 * A single-sided triangle met from behind is no hit: the ray goes on past it.
 * Outputs (float4 per gather point), of that diffuse hit: position (w = 1 on a hit; on a smooth
 * surface moved by surface.h's geometric_lift), shading normal facing the ray, albedo times the
 * specular path's throughput, emitted radiance towards the camera times that throughput, plus
 * that of the emitting mirrors or glass on the way (emitters are one-sided). */
__kernel void primary_rays(int width, int height, uint seed, int jittered, float eps,
                           float4 origin, float4 forward, float4 right, float4 up,
                           __global const float4 *nodes, __global const float4 *tris,
                           __global const float4 *albedo, __global const float4 *emission,
                           int has_surface, __global const float4 *surface,
                           __global const int4 *tex_info, __global const uchar4 *texels,
                           __global const float *srgb,
                           __global float4 *g_pos, __global float4 *g_normal,
                           __global float4 *g_albedo, __global float4 *g_emission)
{
    int i = get_global_id(0);
    if (i >= width * height)
        return;
    int x = i % width, y = i / width;
    float2 j = (float2)(0.5f);
    if (jittered)
        j = uniform4(seed, RNG_STREAM_CAMERA, (uint)i, 0u, 0u).xy;
    float sx = (2.0f * (x + j.x) / width) - 1.0f;
    float sy = 1.0f - (2.0f * (y + j.y) / height);
    float3 d = normalize(forward.xyz + sx * right.xyz + sy * up.xyz);
    float3 o = origin.xyz, throughput = (float3)(1.0f), emitted = (float3)(0.0f);
    SurfaceData sd = {has_surface, surface, tex_info, texels, srgb};
    float inside_ior = 1.0f;     /* of the glass the ray is in (1: outside), for the 1/eta^2 */
    for (int depth = 0; depth <= MAX_SPECULAR_DEPTH; ++depth) {
        float t = 0.0f;
        int tri;
        do                                  /* single-sided triangles seen from behind: through */
            tri = closest_hit(o, d, t, INFINITY, nodes, &t);
        while (tri >= 0 && behind_single_sided(&sd, tri, d, tris));
        if (tri < 0)
            break;
        float3 p = o + t * d;
        SurfaceHit h = surface_at(&sd, tri, p, tris, albedo);
        if (h.kind == SURFACE_DIFFUSE) {
            float facing = dot(h.ng, d) < 0.0f ? 1.0f : 0.0f;   /* front side of the winding */
            float3 ns = facing > 0.0f ? h.ns : -h.ns;
            g_pos[i] = (float4)(geometric_lift(&h, p, ns, facing > 0.0f ? 1.0f : -1.0f, eps),
                                1.0f);
            g_normal[i] = (float4)(ns, 0.0f);
            /* radiance leaving glass toward the camera is divided by eta^2 on the way out; a
             * path that enters and leaves glass has the factor and its inverse, and none is
             * applied, so only a path that ends inside glass takes it (Veach 1997, 5.2) */
            float3 through = inside_ior == 1.0f ? throughput
                                                : throughput / (inside_ior * inside_ior);
            g_albedo[i] = (float4)(through * h.albedo, 0.0f);
            g_emission[i] = (float4)(emitted, 0.0f)
                            + facing * (float4)(through * emission[tri].xyz, 0.0f);
            return;
        }
        if (dot(h.ng, d) < 0.0f)                        /* an emitting mirror or glass */
            emitted += throughput * emission[tri].xyz;
        float3 weight;
        float side;
        float u = uniform4(seed, RNG_STREAM_SPECULAR, (uint)i, (uint)depth, 0u).x;
        float out = dot(d, h.ng) < 0.0f ? 1.0f : -1.0f;
        d = specular_bounce(&h, d, u, &weight, &side);
        if (h.kind == SURFACE_GLASS && side != out)     /* refracted: in, or out again */
            inside_ior = out > 0.0f ? h.ior : 1.0f;
        o = p + (side * eps) * h.ng;
        throughput *= weight;
    }
    g_pos[i] = (float4)(0.0f);
    g_normal[i] = (float4)(0.0f);
    g_albedo[i] = (float4)(0.0f);
    g_emission[i] = (float4)(emitted, 0.0f);
}
