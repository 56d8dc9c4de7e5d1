// SPDX-License-Identifier: MIT
// traverse(): portable BVH traversal with a caller-supplied triangle test (a leaf callback).
#pragma once

#include <tritrace/accel/bvh.h>

#include <cmath>
#include <limits>

namespace tritrace {

/// Walks `bvh` nearest child first and calls `test(prim, t_max, crossing)` for each triangle in
/// the leaves the ray reaches; `test` returns true when the ray crosses triangle `prim` in
/// [ray.t_min, t_max], filling `crossing`. Returns the closest crossing (ties to the lower id), or
/// the first one found for Query::AnyHit. This is the generic path used with any kernel; the
/// built-in watertight queries (Bvh::intersect) run a SIMD version of the same walk.
template <Query Q, typename TriangleTest>
Hit traverse(const Bvh& bvh, const Ray& ray, TriangleTest&& test) noexcept {
    Hit hit;
    if (bvh.root().empty() || !is_valid(ray))
        return hit;
    float inv[3];
    int near_off[3];
    // A direction shorter than 2^-64 in every component: the inverse's clamp below would cut
    // boxes short, so such a ray (t of 1e19 and more) tests every box as entered.
    constexpr float s = detail::kShortDirection;
    const bool every_box =
        std::fabs(ray.dir.x) < s && std::fabs(ray.dir.y) < s && std::fabs(ray.dir.z) < s;
    for (int k = 0; k < 3; ++k) {
        float d = ray.dir[k];
        if (d != 0 && std::fabs(d) < 1e-30f) // an exact 0 keeps 1 / 0 = inf (Bvh's walks)
            d = std::signbit(d) ? -1e-30f : 1e-30f;
        inv[k] = 1.0f / d;
        near_off[k] = std::signbit(ray.dir[k]) ? 8 : 0;
    }
    constexpr float down = 1.0f - 1.0f / (1 << 20), up = 1.0f + 1.0f / (1 << 20);
    struct Entry {
        NodeRef ref;
        float dist;
    };
    Entry stack[1024];
    int sp = 0;
    stack[sp++] = {bvh.root(), ray.t_min};
    float t_max = ray.t_max;
    while (sp > 0) {
        const Entry e = stack[--sp];
        if (e.dist > t_max)
            continue;
        if (e.ref.is_leaf()) {
            for (std::uint32_t k = 0; k < e.ref.packet_count(); ++k) {
                const TriPacket4& pk = bvh.packets()[e.ref.first_packet() + k];
                for (int lane = 0; lane < 4; ++lane) {
                    const std::uint32_t prim = pk.prim[lane];
                    Crossing<float> c;
                    if (prim == kInvalidPrim || !test(prim, t_max, c))
                        continue;
                    if (c.t < t_max || (c.t == t_max && prim < hit.prim) || !hit.found()) {
                        hit = {c.t, c.u, c.v, prim};
                        t_max = c.t;
                        if constexpr (Q == Query::AnyHit)
                            return hit;
                    }
                }
            }
            continue;
        }
        const Bvh8Node& n = *reinterpret_cast<const Bvh8Node*>(
            reinterpret_cast<const char*>(bvh.nodes().data()) + e.ref.node_offset());
        const float* base = n.bounds;
        Entry hits[8];
        int count = 0;
        for (int i = 0; i < 8; ++i) {
            if (n.child[i].empty())
                continue;
            float t_near = ray.t_min, t_far = t_max;
            for (int k = 0; k < 3; ++k) {
                const float tn = (base[16 * k + near_off[k] + i] - ray.org[k]) * inv[k];
                const float tf = (base[16 * k + 8 - near_off[k] + i] - ray.org[k]) * inv[k];
                t_near = std::max(t_near, std::min(tn * down, tn * up));
                t_far = std::min(t_far, std::max(tf * down, tf * up));
            }
            if (every_box)
                t_near = ray.t_min;
            if (t_near <= t_far || every_box) {
                int j = count++;
                while (j > 0 && hits[j - 1].dist < t_near) { // far to near
                    hits[j] = hits[j - 1];
                    --j;
                }
                hits[j] = {n.child[i], t_near};
            }
        }
        for (int i = 0; i < count; ++i)
            stack[sp++] = hits[i];
    }
    return hit;
}

} // namespace tritrace
