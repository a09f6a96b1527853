/* Camera rays -> G-buffer. */
#include "bvh.h"
#include "rng.h"

#ifndef RNG_STREAM_CAMERA
#error "RNG_STREAM_CAMERA must be defined (wspd_cl/kernel_constants.py)"
#endif

/* One work-item per gather point of the width x height grid of strata (row-major, y = 0 at the
 * top; wspd_cl/gbuffer.py): jittered: 0, the ray through the stratum's centre; 1, through a
 * point of the stratum drawn from (seed, RNG_STREAM_CAMERA, gather point id).
 * camera: origin, forward (unit), right and up scaled by tan(fov / 2) (and the aspect ratio).
 * Outputs (float4 per pixel): position (w = 1 on a hit), normal facing the camera, albedo,
 * emitted radiance towards the camera (emitters are one-sided). */
__kernel void primary_rays(int width, int height, uint seed, int jittered,
                           float4 origin, float4 forward, float4 right, float4 up,
                           __global const float4 *nodes, __global const float4 *tris,
                           __global const float4 *albedo, __global const float4 *emission,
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
    float t;
    int tri = closest_hit(origin.xyz, d, 0.0f, INFINITY, nodes, &t);
    if (tri < 0) {
        g_pos[i] = (float4)(0.0f);
        g_normal[i] = (float4)(0.0f);
        g_albedo[i] = (float4)(0.0f);
        g_emission[i] = (float4)(0.0f);
        return;
    }
    float3 n = normalize(triangle_normal(tris, tri));
    float facing = dot(n, d) < 0.0f ? 1.0f : 0.0f;   /* front side of the winding */
    g_pos[i] = (float4)(origin.xyz + t * d, 1.0f);
    g_normal[i] = (float4)(facing > 0.0f ? n : -n, 0.0f);
    g_albedo[i] = albedo[tri];
    g_emission[i] = facing * emission[tri];
}
