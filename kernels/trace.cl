/* Batch ray queries: used by the tests and the shadow-ray throughput benchmark. */
#include "bvh.h"

/* Closest hit of rays (origin, direction) for t in (0, tmax): hit triangle (BVH order, -1 on a
 * miss) and distance (INFINITY on a miss). */
__kernel void closest_hit_rays(__global const float4 *origins, __global const float4 *dirs,
                               float tmax, int n,
                               __global const float4 *nodes,
                               __global int *hit, __global float *t_hit)
{
    int i = get_global_id(0);
    if (i >= n)
        return;
    float t = INFINITY;
    int tri = closest_hit(origins[i].xyz, dirs[i].xyz, 0.0f, tmax, nodes, &t);
    hit[i] = tri;
    t_hit[i] = tri < 0 ? INFINITY : t;
}

/* Occlusion of segments from origins[i] to targets[i], shortened by eps at both ends. */
__kernel void occluded_segments(__global const float4 *origins, __global const float4 *targets,
                                float eps, int n,
                                __global const float4 *nodes,
                                __global int *occluded)
{
    int i = get_global_id(0);
    if (i >= n)
        return;
    float3 o = origins[i].xyz;
    float3 w = targets[i].xyz - o;
    float len = length(w);
    int occluder = -1;
    occluded[i] = len > 2.0f * eps ? any_hit(o, w / len, eps, len - eps, nodes, &occluder) : 0;
}

/* The same for segments grouped by origin, traced as a shading kernel traces them: one work-item
 * per group [first[g], first[g + 1]) (one pixel's rays), in order, each ray testing first the leaf
 * packet that blocked the group's previous one. */
__kernel void occluded_segment_groups(__global const float4 *origins, __global const float4 *targets,
                                      __global const int *first, float eps, int n_groups,
                                      __global const float4 *nodes, __global int *occluded)
{
    int g = get_global_id(0);
    if (g >= n_groups)
        return;
    int occluder = -1;
    for (int i = first[g]; i < first[g + 1]; ++i) {
        float3 o = origins[i].xyz;
        float3 w = targets[i].xyz - o;
        float len = length(w);
        occluded[i] = len > 2.0f * eps ? any_hit(o, w / len, eps, len - eps, nodes, &occluder) : 0;
    }
}
