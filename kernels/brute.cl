/* Reference shading: every VPL, one shadow ray each. */
#include "shading.h"

/* One work-item per pixel of [offset, offset + get_global_size(0)).
 * out: emitted + reflected radiance per pixel (float4, w = 0); rays: shadow rays traced;
 * clusters: lights evaluated. */
__kernel void shade_brute(int offset, int n_pixels,
                          __global const float4 *g_pos, __global const float4 *g_normal,
                          __global const float4 *g_albedo, __global const float4 *g_emission,
                          __global const float4 *vpl_pos, __global const float4 *vpl_normal,
                          __global const float4 *vpl_intensity, int n_vpls,
                          float dmin2, float ray_eps,
                          __global const float4 *nodes,
                          __global float4 *out, __global uint *rays, __global uint *clusters)
{
    int i = offset + get_global_id(0);
    if (i >= n_pixels)
        return;
    ShadingPoint s = load_shading_point(g_pos, g_normal, g_albedo, i);
    int occluder = -1;                 /* bvh.h: any_hit's occluder cache */
    float3 sum = g_emission[i].xyz;
    uint traced = 0;
    if (s.hit) {
        for (int k = 0; k < n_vpls; ++k) {
            float3 x = vpl_pos[k].xyz, nx = vpl_normal[k].xyz;
            float3 c = unoccluded_contribution(&s, x, nx, vpl_intensity[k].xyz, dmin2);
            if (c.x + c.y + c.z <= 0.0f)
                continue;
            ++traced;
            if (visible(&s, x, nx, ray_eps, nodes, &occluder))
                sum += c;
        }
    }
    out[i] = (float4)(sum, 0.0f);
    rays[i] = traced;
    clusters[i] = s.hit ? (uint)n_vpls : 0u;
}
