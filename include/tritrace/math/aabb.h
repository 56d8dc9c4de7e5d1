// SPDX-License-Identifier: MIT
// Aabb: an axis-aligned box; the empty box has lo = +inf and hi = -inf.
#pragma once

#include <tritrace/math/vec3.h>

#include <limits>

namespace tritrace {

/// Axis-aligned bounding box. Default-constructed it is empty: extending it by a point gives
/// the point. An empty box has negative extent and zero surface area.
struct Aabb {
    Vec3 lo{std::numeric_limits<float>::infinity(), std::numeric_limits<float>::infinity(),
            std::numeric_limits<float>::infinity()};
    Vec3 hi{-std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(),
            -std::numeric_limits<float>::infinity()};

    void extend(const Vec3& p) {
        lo = min(lo, p);
        hi = max(hi, p);
    }
    void extend(const Aabb& b) {
        lo = min(lo, b.lo);
        hi = max(hi, b.hi);
    }
    bool empty() const { return lo.x > hi.x || lo.y > hi.y || lo.z > hi.z; }
    Vec3 extent() const { return hi - lo; }
    Vec3 center() const { return (lo + hi) * 0.5f; }
    /// Half the surface area (the SAH only needs ratios); 0 for an empty box.
    float half_area() const {
        if (empty())
            return 0.0f;
        const Vec3 e = extent();
        return e.x * e.y + e.y * e.z + e.z * e.x;
    }
    int largest_axis() const {
        const Vec3 e = extent();
        return e.x >= e.y ? (e.x >= e.z ? 0 : 2) : (e.y >= e.z ? 1 : 2);
    }
};

} // namespace tritrace
