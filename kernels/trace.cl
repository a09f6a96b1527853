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
