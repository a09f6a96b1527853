/* wspd-tiles: pairs (pixel node P, light node L) of two trees, the pixel tree of an image tile
 * (wspd_cl/structures/pixel_tree.py) and the lit tree (lit_tree.h); one decision serves every pixel of P,
 * and the pixels of P share shadow rays.
 *
 * pix_nodes: 4 float4 per pixel node, tile by tile in depth-first preorder (the subtree of x is
 * [x, skip), its children x + 1 and skip(x + 1)):
 *   [0] box lo.xyz of the positions, w = as_float(skip)
 *   [1] box hi.xyz, w = as_float(start)
 *   [2] normal cone: unit axis, cosine of the widened half-angle (1: one pixel)
 *   [3] largest albedo per channel, w = as_float(end)
 * The node covers the pixels in slots [start, end); pix_corners: 8 ints per node, the slots of
 * its pixels of least and greatest x, y, x + y and x - y in the image (a rectangle's corners).
 * tiles: int4 per tile (root node or -1, first slot, hit pixels, pixels); order: the pixel of
 * each slot, a tile's hit pixels first.
 *
 * Per tile (one work-item), two dual traversals from (tile root, lit root), each with a
 * threshold tau(P) per pixel node, the least over P's pixels of a per-pixel threshold (pixels
 * whose value is 0 do not count):
 *   1. the estimate: tau = COARSE_ERROR x U (U: the unoccluded sum of the lit tree's top cut,
 *      refined below it where it sends a pixel nothing (refined_cut_estimate), no rays; at
 *      spp > 1 once per pixel, shared by its gather points of similar normal: pixel_estimates;
 *      tau(P) at least ESTIMATE_FLOOR x COARSE_ERROR x the greatest U of P); its shadow-tested sum per
 *      pixel, at least VISIBLE_FLOOR x the larger of U and its unoccluded sum, is the pixel's
 *      estimate L;
 *   2. the image: tau = error x L; with corrections > 0, run again (up to that many times) at
 *      lowered estimates where a pixel received a pair whose bound exceeds CORRECTION_SLACK x
 *      error x its value from the run (correct_estimates: Lightcuts' rule, bounds against the
 *      pixel's final value).
 * A pair is accepted when its bound (bounds.h pair_bound, times the luminance of P's largest
 * albedo times L's intensity) is at most tau(P), dropped without a ray when it is 0, and
 * otherwise split: the light node when P is one pixel or when its box is at least P's box with
 * P's normal spread at the pair's distance (unless a child of P would accept the pair: a dark
 * pixel then gets its own node instead of holding its neighbours to its threshold), else the
 * pixel node; a pair whose light node is exact is always accepted. Every pixel of an accepted pair evaluates L's representative
 * exactly (cosines, distance, its own albedo); with shared visibility the representative's
 * shadow ray is traced from P's extreme pixels (a straight shadow edge across P separates two
 * vertices of their convex hull, and these are its vertices extreme in 8 directions), and from
 * m / check_spacing more of its m pixels, drawn in equal runs of its slots (a thin occluder's
 * shadow can lie inside P, between its extreme pixels): all visible, every pixel of P counts as
 * visible; all occluded, none; else (or when no sample receives light) P's children are
 * sampled in turn, down to per-pixel rays for nodes of two pixels. A pixel's ray is traced at
 * most once per accepted pair. Without shared visibility
 * every pixel that receives light traces its own ray.
 *
 * The traversal's stack holds at most (pixel tree depth + lit tree depth + 1) pairs; the host
 * sizes it from a bound of the launch's pixel trees' depth (or their depth) and the lit tree's,
 * so it cannot overflow. */
#include "shading.h"
#include "bounds.h"
#include "lit_tree.h"

#define COARSE_ERROR 1.0f     /* pass 1's threshold, relative to U */
#define ESTIMATE_FLOOR 0.01f  /* pass 1's tau(P) is at least this fraction of P's greatest U */
/* L is at least this fraction of the larger of U and pass 1's unoccluded sum. Pass 1's clusters
 * are coarse (one can carry most of a pixel's light) and each is visible or occluded as its
 * representative's one ray says, so in a penumbra its shadow-tested sum can fall far below the
 * truth, and pass 2's thresholds with it, for the whole tile (tau(P) is a least over P): on the
 * Cornell box's floor in front of the short block (100k VPLs, 128x128) L came out at 0.08x the
 * final radiance at a 0.05 floor, and that tile traced 1,250 rays per pixel (Lightcuts 420).
 * Measured over 4 seeds on 12 scenes (docs/wspd-tiles.md), 0.1 instead of 0.05 raises the
 * speed-up over Lightcuts at equal rel. RMSE from a median of 2.22x to 2.58x (worst 1.06x to
 * 1.58x; at equal p99 2.14x to 2.67x, worst 0.97x to 1.39x) and lowers the heaviest tile of the
 * bundled scenes over 8 seeds from up to 21.7x the median rays to up to 12.0x; 0.25 gains more
 * at equal rel. RMSE but loosens the thresholds where shadows are deep so far that family_12's
 * p99 at 0.02 goes from 0.74x to 1.86x Lightcuts' (0.1: 1.19x). */
#define VISIBLE_FLOOR 0.1f
/* With corrections: the factor by which a pixel's accepted bounds may exceed error x its value
 * before its tile's pass 2 runs again (Lightcuts' rule, with room for pass 2's own error). */
#define CORRECTION_SLACK 1.25f
/* From the host (wspd_cl/device/kernel_constants.py): MAX_TILE, the largest tile side, and VSTACK,
 * the pixel nodes pending in one visibility decision (more than a tile's tree depth). */
#if !defined(MAX_TILE) || !defined(VSTACK)
#error "MAX_TILE and VSTACK are defined by the host (wspd_cl/device/kernel_constants.py)"
#endif
#define TILE_PIXELS (MAX_TILE * MAX_TILE)
#define U_EXTRA 32            /* lit nodes below the top cut that U may evaluate per pixel */
#define U_QUEUE 32            /* of them, pending at once */
#define U_SHARE_COS 0.95f      /* gather points of a pixel share U within this cosine */
#define U_SHARE_KEYS ((MAX_TILE / 2 + 2) * (MAX_TILE + 2))   /* pixels of a tile, 2+ per pixel */

#define PIX_LO(x) (pix_nodes[4 * (x)])
#define PIX_HI(x) (pix_nodes[4 * (x) + 1])
#define PIX_CONE(x) (pix_nodes[4 * (x) + 2])
#define PIX_ALBEDO(x) (pix_nodes[4 * (x) + 3])
#define PIX_SKIP(x) as_int(PIX_LO(x).w)
#define PIX_START(x) as_int(PIX_HI(x).w)
#define PIX_END(x) as_int(PIX_ALBEDO(x).w)

/* U at s: the top cut's unoccluded estimate (lit_tree.h cut_estimate), refined where it says
 * nothing: a node whose representative sends s no light, but whose bound says some of its lights
 * may, counts as its two children, each by its own representative (the child holding the
 * node's one is known to send nothing and is only refined further), breadth first, until a child
 * sends light, its bound is 0 or it is exact, or U_EXTRA such children were evaluated. Without
 * it, a surface that none of the top cut's 32 representatives lights gets U = 0 on whole tiles,
 * and their pass-1 thresholds are 0: an exact cut, brute force over the VPLs (the Cornell box's
 * short block's front face, lit only indirectly, at 100k VPLs: 6,500 rays per pixel on 9 tiles
 * for one representatives' seed in 8). The refinement only adds light where a representative
 * sent none (U is biased up there, by at most the share of the nodes it refines). */
inline float refined_cut_estimate(const ShadingPoint *s, LitTree t, __global const int *top,
                                  int top_size, float dmin2)
{
    BoundFrame f = bound_frame(s);
    int queue[U_QUEUE];
    int head = 0, tail = 0, budget = U_EXTRA;
    float u = 0.0f;
    for (int k = 0; k < top_size; ++k) {
        int x = top[k];
        float4 pw = LIT_POWER(t, x);
        int rep = as_int(pw.w);
        float l = luminance(unoccluded_contribution(s, t.vpl_pos[rep].xyz, t.vpl_normal[rep].xyz,
                                                    pw.xyz, dmin2));
        u += l;
        if (l <= 0.0f && !as_int(LIT_HI(t, x).w) && tail - head < U_QUEUE
            && cluster_bound(&f, LIT_LO(t, x).xyz, LIT_HI(t, x).xyz, LIT_CONE(t, x), dmin2) > 0.0f)
            queue[tail++ % U_QUEUE] = x;
    }
    while (head < tail && budget > 0) {
        int x = queue[head++ % U_QUEUE];
        int rep = as_int(LIT_POWER(t, x).w);
        int child[2] = {x + 1, as_int(LIT_LO(t, x + 1).w)};
        for (int k = 0; k < 2 && budget > 0; ++k) {
            int c = child[k];
            float4 pw = LIT_POWER(t, c);
            float l = 0.0f;
            if (as_int(pw.w) != rep) {
                --budget;
                l = luminance(unoccluded_contribution(s, t.vpl_pos[as_int(pw.w)].xyz,
                                                      t.vpl_normal[as_int(pw.w)].xyz, pw.xyz,
                                                      dmin2));
                u += l;
            }
            float4 lo = LIT_LO(t, c), hi = LIT_HI(t, c);
            if (l <= 0.0f && !as_int(hi.w) && tail - head < U_QUEUE
                && cluster_bound(&f, lo.xyz, hi.xyz, LIT_CONE(t, c), dmin2) > 0.0f)
                queue[tail++ % U_QUEUE] = c;
        }
    }
    return u;
}

/* U (refined_cut_estimate) of the tile's hit slots [first, first + hits) into u. With several
 * gather points per pixel (gather_cols x gather_rows, in a grid grid_width wide; order: the
 * gather point of each slot), a pixel's first gather point in slot order evaluates U and the
 * others whose normal is within acos(U_SHARE_COS) of its normal take its value. */
inline void pixel_estimates(__global const float4 *s_pos, __global const float4 *s_normal,
                            __global const float4 *s_albedo, __global const int *order,
                            int first, int hits, int grid_width, int gather_cols,
                            int gather_rows, LitTree t, __global const int *top, int top_size,
                            float dmin2, __global float *u)
{
    int shared = gather_cols * gather_rows > 1;
    int px0 = INT_MAX, py0 = INT_MAX;
    for (int i = 0; i < hits && shared; ++i) {
        int g = order[first + i];
        px0 = min(px0, g % grid_width / gather_cols);
        py0 = min(py0, g / grid_width / gather_rows);
    }
    int key_width = MAX_TILE / gather_cols + 2, keys = key_width * (MAX_TILE / gather_rows + 2);
    short owner[U_SHARE_KEYS];
    for (int k = 0; k < keys && shared; ++k)
        owner[k] = -1;
    for (int i = 0; i < hits; ++i) {
        ShadingPoint s = load_shading_point(s_pos, s_normal, s_albedo, first + i);
        int key = -1;
        if (shared) {
            int g = order[first + i];
            key = g % grid_width / gather_cols - px0
                + key_width * (g / grid_width / gather_rows - py0);
            key = key < keys ? key : -1;                /* a tile is at most MAX_TILE wide */
            int o = key >= 0 ? owner[key] : -1;
            if (o >= 0 && dot(s.normal, s_normal[first + o].xyz) >= U_SHARE_COS) {
                u[i] = u[o];
                continue;
            }
        }
        u[i] = refined_cut_estimate(&s, t, top, top_size, dmin2);
        if (key >= 0 && owner[key] < 0)
            owner[key] = (short)i;
    }
}

/* One tile's traversal: its inputs, and where it writes. The tile's shading points and what
 * they gather are indexed by slot - first (pointers offset to the tile's first slot). */
typedef struct {
    LitTree t;
    __global const float4 *pix_nodes;
    __global const int *corners;  /* 8 slots per pixel node */
    int first;                    /* the tile's first slot */
    __global const float4 *s_pos, *s_normal, *s_albedo;   /* the G-buffer in slot order */
    float dmin2, ray_eps;
    __global const float4 *nodes;
    __global const float *tau;    /* per pixel node: this pass's threshold */
    int shared_visibility, check_spacing, final_pass;
    __global float4 *sums;        /* pass 2 adds radiance to xyz; pass 1 luminance to w, its
                                     unoccluded luminance to x */
    __global uint2 *counts;       /* shadow rays, light clusters */
    __global float *largest;      /* pass 2 with corrections: the largest bound of a pair
                                     accepted per pixel (0 without corrections) */
    __global int4 *record;        /* pass 2's pairs: (P, L, 1 accepted / 0 dropped, bound bits) */
    int record_capacity;
    uint n_pairs;
    int occluder;                 /* bvh.h: any_hit's occluder cache, shared by the tile's rays */
    int root;                     /* the tile's root pixel node */
    uint key;                     /* the gather point of the tile's first slot: with node - root,
                                     the same for a tile however the tiles are launched */
} Tile;

inline void add_light(Tile *c, int i, float3 l)
{
    if (c->final_pass)
        c->sums[i].xyz += l;
    else
        c->sums[i].w += luminance(l);
}

/* The representative's unoccluded contribution to the pixel in slot first + i. */
inline float3 rep_light(const Tile *c, int i, float3 xr, float3 nr, float3 power)
{
    ShadingPoint s = load_shading_point(c->s_pos, c->s_normal, c->s_albedo, i);
    return unoccluded_contribution(&s, xr, nr, power, c->dmin2);
}

/* The visibility of the representative (xr, nr) from the pixel in slot first + i, traced once
 * per accepted pair (known: per pixel of the tile, 0 unknown, 1 visible, 2 occluded). */
inline int slot_visible(Tile *c, uchar *known, int i, float3 xr, float3 nr)
{
    if (!known[i]) {
        ShadingPoint s = load_shading_point(c->s_pos, c->s_normal, c->s_albedo, i);
        ++c->counts[i].x;
        known[i] = visible(&s, xr, nr, c->ray_eps, c->nodes, &c->occluder) ? 1 : 2;
    }
    return known[i] == 1;
}

/* A 32-bit integer hash (the finaliser of MurmurHash3). */
inline uint mix_bits(uint h)
{
    h ^= h >> 16;
    h *= 0x85ebca6bu;
    h ^= h >> 13;
    h *= 0xc2b2ae35u;
    return h ^ (h >> 16);
}

/* One sampled pixel of a visibility decision: its ray counted as seen or hidden (a pixel that
 * the representative sends no light does not count). */
inline void sample_visibility(Tile *c, uchar *known, const float3 *light, int i, float3 xr,
                              float3 nr, int *seen, int *hidden)
{
    if (light[i].x + light[i].y + light[i].z <= 0.0f)
        return;
    if (slot_visible(c, known, i, xr, nr))
        ++*seen;
    else
        ++*hidden;
}

/* Shades the pixels of node p with the representative (xr, nr) carrying power. Each pixel's
 * unoccluded contribution is evaluated once (light, by slot - first). */
inline void shade_pair(Tile *c, int p, float3 xr, float3 nr, float3 power)
{
    __global const float4 *pix_nodes = c->pix_nodes;
    uchar known[TILE_PIXELS];
    float3 light[TILE_PIXELS];
    int f = c->first;
    for (int j = PIX_START(p) - f; j < PIX_END(p) - f; ++j) {
        known[j] = 0;
        light[j] = rep_light(c, j, xr, nr, power);
        if (!c->final_pass)                             /* pass 1's unoccluded sum, for the floor */
            c->sums[j].x += luminance(light[j]);
    }
    int pending[VSTACK];
    int n = 0;
    pending[n++] = p;
    while (n) {
        int q = pending[--n];
        int a = PIX_START(q) - f, b = PIX_END(q) - f, m = b - a;
        if (!c->shared_visibility || m <= 2) {
            for (int i = a; i < b; ++i)
                if (light[i].x + light[i].y + light[i].z > 0.0f
                    && slot_visible(c, known, i, xr, nr))
                    add_light(c, i, light[i]);
            continue;
        }
        int seen = 0, hidden = 0;
        for (int k = 0; k < 8; ++k)
            sample_visibility(c, known, light, c->corners[8 * q + k] - f, xr, nr, &seen, &hidden);
        /* The check inside: m / check_spacing more pixels, one in each of as many equal runs
         * of q's slots (a subtree's slots are a compact region of the tile), at an offset hashed
         * from (tile, node, representative), the same however the tiles are launched; it stops
         * at the first disagreement. */
        int checks = c->check_spacing > 0 ? m / c->check_spacing : 0;
        uint offset = checks ? mix_bits((uint)(q - c->root) * 0x9e3779b1u ^ c->key ^ as_uint(xr.x)
                                        ^ (as_uint(xr.y) << 7) ^ as_uint(xr.z) * 0x85ebca77u)
                               % (uint)m : 0u;
        for (int k = 0; k < checks && !(seen && hidden); ++k)
            sample_visibility(c, known, light, a + (int)(((uint)k * (uint)m + offset) / (uint)checks),
                              xr, nr, &seen, &hidden);
        if (seen && !hidden) {
            for (int i = a; i < b; ++i)
                if (light[i].x + light[i].y + light[i].z > 0.0f)
                    add_light(c, i, light[i]);
        } else if (seen || !hidden) {                   /* mixed, or no sample receives light */
            pending[n++] = q + 1;
            pending[n++] = PIX_SKIP(q + 1);
        }
    }
}

inline void record_pair(Tile *c, int p, int l, int accepted, float bound)
{
    if (c->final_pass && c->n_pairs < (uint)c->record_capacity)
        c->record[c->n_pairs] = (int4)(p, l, accepted, as_int(bound));
    c->n_pairs += c->final_pass;
}

inline void accept_pair(Tile *c, int p, int l, float bound)
{
    __global const float4 *pix_nodes = c->pix_nodes;
    float4 pw = LIT_POWER(c->t, l);
    int rep = as_int(pw.w);
    shade_pair(c, p, c->t.vpl_pos[rep].xyz, c->t.vpl_normal[rep].xyz, pw.xyz);
    if (c->final_pass)
        for (int j = PIX_START(p) - c->first; j < PIX_END(p) - c->first; ++j) {
            ++c->counts[j].y;
            if (c->largest)
                c->largest[j] = fmax(c->largest[j], bound);
        }
    record_pair(c, p, l, 1, bound);
}

/* The bound of pair (p, l) in luminance (0: no pixel of p receives light from l; INFINITY: the
 * boxes touch). */
inline float tile_pair_bound(__global const float4 *pix_nodes, LitTree t, int p, int l,
                             float dmin2)
{
    float4 plo = PIX_LO(p), phi = PIX_HI(p), llo = LIT_LO(t, l), lhi = LIT_HI(t, l);
    float b = pair_bound(plo.xyz, phi.xyz, PIX_CONE(p), llo.xyz, lhi.xyz, LIT_CONE(t, l), dmin2);
    return b > 0.0f ? luminance(PIX_ALBEDO(p).xyz * LIT_POWER(t, l).xyz) * b : 0.0f;
}

/* The dual traversal from (root, lit root); stack: room for the pairs pending. */
inline void traverse(Tile *c, int root, __global int2 *stack)
{
    __global const float4 *pix_nodes = c->pix_nodes;
    int n = 0;
    stack[n++] = (int2)(root, 0);
    while (n) {
        int2 pair = stack[--n];
        int p = pair.x, l = pair.y;
        float4 llo = LIT_LO(c->t, l), lhi = LIT_HI(c->t, l);
        if (as_int(lhi.w)) {                            /* exact: always accepted */
            accept_pair(c, p, l, 0.0f);
            continue;
        }
        float bound = tile_pair_bound(pix_nodes, c->t, p, l, c->dmin2);
        if (bound <= 0.0f) {
            record_pair(c, p, l, 0, 0.0f);
            continue;
        }
        if (bound <= c->tau[p]) {
            accept_pair(c, p, l, bound);
            continue;
        }
        float4 plo = PIX_LO(p), phi = PIX_HI(p);
        float3 ph = phi.xyz - plo.xyz, lh = lhi.xyz - llo.xyz;
        float3 centres = 0.5f * (llo.xyz + lhi.xyz - plo.xyz - phi.xyz);
        float cos_p = PIX_CONE(p).w;
        float spread = 4.0f * dot(centres, centres) * (1.0f - cos_p * cos_p);
        int one_pixel = PIX_END(p) - PIX_START(p) == 1;
        if (one_pixel || (dot(lh, lh) >= dot(ph, ph) + spread
                          && bound > fmax(c->tau[p + 1], c->tau[PIX_SKIP(p + 1)]))) {
            stack[n++] = (int2)(p, as_int(LIT_LO(c->t, l + 1).w));
            stack[n++] = (int2)(p, l + 1);
        } else {
            stack[n++] = (int2)(PIX_SKIP(p + 1), l);
            stack[n++] = (int2)(p + 1, l);
        }
    }
}

/* tau[x] = scale x the least positive value[stride x (slot - first)] over the pixels of each
 * node of the tile's subtree [root, end), at least floor x the greatest over the node (when none
 * is positive: floor x the greatest over the tile): a pixel that nothing seems to light does not
 * hold its neighbours to an exact cut. */
inline void set_thresholds(__global const float4 *pix_nodes, int root, int end, int first,
                           __global const float *value, int stride, float scale, float floor,
                           __global float *tau)
{
    /* bottom up (a node's children follow it): tau[x] holds the least positive value of x's
       pixels, greatest[x - root] the greatest, until every node has both */
    float greatest[2 * TILE_PIXELS];
    for (int x = end - 1; x >= root; --x) {
        int j = PIX_START(x);
        if (PIX_END(x) - j == 1) {
            float v = value[stride * (j - first)];
            tau[x] = v > 0.0f ? v : INFINITY;
            greatest[x - root] = v;
        } else {
            int l = x + 1, r = PIX_SKIP(x + 1);
            tau[x] = fmin(tau[l], tau[r]);
            greatest[x - root] = fmax(greatest[l - root], greatest[r - root]);
        }
    }
    float tile_greatest = greatest[0];
    for (int x = root; x < end; ++x) {
        float least = tau[x];
        tau[x] = scale * (isinf(least) ? floor * tile_greatest : fmax(least, floor * greatest[x - root]));
    }
}

/* After pass 2: where a pixel received a pair whose bound exceeds CORRECTION_SLACK x error x
 * its value (the luminance pass 2 gave it), its estimate was too high and its thresholds too
 * loose; its estimate becomes that value, the tile's sums and cluster counts are cleared for
 * pass 2 to run again (its rays keep counting), and it returns 1; else 0. */
inline int correct_estimates(__global float4 *sums, __global const float *largest,
                             __global uint2 *counts, int hits, float error)
{
    int loose = 0;
    for (int i = 0; i < hits; ++i) {
        float value = luminance(sums[i].xyz);
        if (value > 0.0f && largest[i] > CORRECTION_SLACK * error * value) {
            sums[i].w = value;
            loose = 1;
        }
    }
    if (loose)
        for (int i = 0; i < hits; ++i) {
            sums[i].xyz = (float3)(0.0f);
            counts[i].y = 0;
        }
    return loose;
}

/* One work-item per tile of [offset, offset + global size) of the tiles given (each launch's
 * tiles have their own pixel trees, kernels/pixel_tree.cl, and offset 0). Writes radiance,
 * shadow rays per pixel (traced from it, both passes), clusters (the light nodes of pass 2's
 * accepted pairs that cover it), estimate (the pixel's L, luminance); with record_capacity > 0,
 * each tile's first pass-2 pairs and their number in pair_count. s_pos, s_normal, s_albedo:
 * the G-buffer in slot order; tau: one float per pixel node; slot_sums, slot_u, slot_counts:
 * one per slot (the sums, U and counts of the pixel there); stack: stack_size int2 per
 * work-item. */
__kernel void shade_wspd_tiles(int offset, int n_tiles, __global const float4 *s_pos,
                               __global const float4 *s_normal,
                               __global const float4 *s_albedo,
                               __global const float4 *g_emission,
                               __global const float4 *vpl_pos, __global const float4 *vpl_normal,
                               __global const float4 *lit_nodes, __global const int *top,
                               int top_size, __global const float4 *pix_nodes,
                               __global const int *pix_corners,
                               __global const int4 *tiles, __global const int *order,
                               int grid_width, int gather_cols, int gather_rows,
                               float error, int shared_visibility, int check_spacing,
                               int corrections, float dmin2, float ray_eps,
                               __global const float4 *nodes,
                               __global float4 *out, __global uint *rays,
                               __global uint *clusters, __global float *estimate,
                               __global float *tau, __global float4 *slot_sums,
                               __global float *slot_u, __global uint2 *slot_counts,
                               __global int2 *stack, int stack_size,
                               __global int4 *record, __global uint *pair_count,
                               int record_capacity)
{
    int tile = offset + get_global_id(0);
    if (tile >= n_tiles)
        return;
    int4 info = tiles[tile];
    LitTree t = {lit_nodes, vpl_pos, vpl_normal};
    int first = info.y, hits = info.z;
    __global float4 *sums = slot_sums + first;
    __global float *u = slot_u + first;
    __global uint2 *counts = slot_counts + first;
    pixel_estimates(s_pos, s_normal, s_albedo, order, first, hits, grid_width, gather_cols,
                    gather_rows, t, top, top_size, dmin2, u);
    for (int i = 0; i < hits; ++i) {
        sums[i] = (float4)(0.0f);
        counts[i] = (uint2)(0);
    }
    uint n_pairs = 0;
    if (info.x >= 0) {
        int root = info.x, end = PIX_SKIP(root);
        __global int2 *mine = stack + (size_t)get_global_id(0) * stack_size;
        Tile c = {t, pix_nodes, pix_corners, first, s_pos + first, s_normal + first,
                  s_albedo + first, dmin2, ray_eps, nodes, tau, shared_visibility,
                  check_spacing, 0,
                  sums, counts, corrections ? u : 0, record + (size_t)tile * record_capacity,
                  record_capacity, 0, -1, root, (uint)order[first] * 0x85ebca77u};
        set_thresholds(pix_nodes, root, end, first, u, 1, COARSE_ERROR, ESTIMATE_FLOOR, tau);
        traverse(&c, root, mine);
        for (int i = 0; i < hits; ++i) {
            sums[i].w = fmax(sums[i].w, VISIBLE_FLOOR * fmax(u[i], sums[i].x));
            sums[i].x = 0.0f;
        }
        c.final_pass = 1;
        for (int k = 0; ; ++k) {
            for (int i = 0; i < hits && corrections; ++i)
                u[i] = 0.0f;                            /* now the largest accepted bound */
            set_thresholds(pix_nodes, root, end, first, (__global const float *)sums + 3, 4,
                           error, 0.0f, tau);
            traverse(&c, root, mine);
            if (k == corrections || !correct_estimates(sums, u, counts, hits, error))
                break;
            c.n_pairs = 0;
        }
        n_pairs = c.n_pairs;
    }
    for (int i = 0; i < info.w; ++i) {
        int pixel = order[first + i], hit = i < hits;
        float4 sum = hit ? sums[i] : (float4)(0.0f);
        uint2 count = hit ? counts[i] : (uint2)(0);
        out[pixel] = (float4)(g_emission[pixel].xyz + sum.xyz, 0.0f);
        rays[pixel] = count.x;
        clusters[pixel] = count.y;
        estimate[pixel] = sum.w;
    }
    if (record_capacity > 0)
        pair_count[tile] = n_pairs;
}

/* pair_bound (in luminance, as the traversal uses it) for (pixel node, light node) pairs, for
 * the tests. */
__kernel void tile_pair_bounds(__global const int2 *pairs, int n,
                               __global const float4 *pix_nodes,
                               __global const float4 *lit_nodes, float dmin2,
                               __global float *out)
{
    int i = get_global_id(0);
    if (i >= n)
        return;
    LitTree t = {lit_nodes, 0, 0};
    out[i] = tile_pair_bound(pix_nodes, t, pairs[i].x, pairs[i].y, dmin2);
}

/* pixel_estimates for each tile of tiles (int4: root, first slot, hit slots, slots), its U per
 * slot into u, for the tests. */
__kernel void tile_estimates(int n_tiles, __global const int4 *tiles, __global const int *order,
                             __global const float4 *s_pos, __global const float4 *s_normal,
                             __global const float4 *s_albedo, int grid_width, int gather_cols,
                             int gather_rows, __global const float4 *vpl_pos,
                             __global const float4 *vpl_normal,
                             __global const float4 *lit_nodes, __global const int *top,
                             int top_size, float dmin2, __global float *u)
{
    int tile = get_global_id(0);
    if (tile >= n_tiles)
        return;
    int4 info = tiles[tile];
    LitTree t = {lit_nodes, vpl_pos, vpl_normal};
    pixel_estimates(s_pos, s_normal, s_albedo, order, info.y, info.z, grid_width, gather_cols,
                    gather_rows, t, top, top_size, dmin2, u + info.y);
}
