/* Camera rays -> G-buffer. */
#include "bvh.h"

/* One work-item per pixel (row-major, y = 0 at the top).
 * camera: origin, forward (unit), right and up scaled by tan(fov / 2) (and the aspect ratio).
 * Outputs (float4 per pixel): position (w = 1 on a hit), normal facing the camera, albedo,
 * emitted radiance towards the camera (emitters are one-sided). */
__kernel void primary_rays(int width, int height,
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
    float sx = (2.0f * (x + 0.5f) / width) - 1.0f;
    float sy = 1.0f - (2.0f * (y + 0.5f) / height);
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
