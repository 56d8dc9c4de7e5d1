// SPDX-License-Identifier: MIT
// MollerKernel: Möller & Trumbore, "Fast, Minimum Storage Ray/Triangle Intersection", 1997.
//
// Stores p0 and the two edges; solves for (t, u, v) with Cramer's rule on the ray's frame.
// Differences from the paper: two-sided with no epsilon on the determinant (det == 0 is the only
// rejection, so thin triangles still hit), u, v and t checked with NaN-rejecting comparisons, and
// degenerate triangles replaced by an all-zero record whose determinant is exactly 0.
//
// Guarantees: two-sided; degenerate and non-finite triangles never hit; no NaN hit. Not
// watertight: u and v of a shared edge are computed from different edge vectors in the two
// triangles, so a ray through the edge can miss both.
#pragma once

#include <tritrace/geometry/hit.h>
#include <tritrace/geometry/mesh.h>
#include <tritrace/geometry/ray.h>

namespace tritrace {

template <typename T>
struct MollerKernel {
    struct Record {
        Vec3T<T> p0, e1, e2; ///< e1 = p1 - p0, e2 = p2 - p0; all zero when degenerate
    };
    struct RayData {};

    static Record prepare(const Vec3T<T>& p0, const Vec3T<T>& p1, const Vec3T<T>& p2) noexcept {
        if (is_degenerate(p0, p1, p2))
            return {};
        return {p0, p1 - p0, p2 - p0};
    }
    static RayData prepare(const RayT<T>&) noexcept { return {}; }

    static bool intersect(const Record& r, const RayT<T>& ray, const RayData&, T t_max,
                          Crossing<T>& out) noexcept {
        const Vec3T<T> pvec = cross(ray.dir, r.e2);
        const T det = dot(r.e1, pvec);
        if (det == 0)
            return false;
        const T inv = T(1) / det;
        const Vec3T<T> tvec = ray.org - r.p0;
        const T u = dot(tvec, pvec) * inv;
        if (!(u >= 0 && u <= 1))
            return false;
        const Vec3T<T> qvec = cross(tvec, r.e1);
        const T v = dot(ray.dir, qvec) * inv;
        if (!(v >= 0 && u + v <= 1))
            return false;
        const T t = dot(r.e2, qvec) * inv;
        if (!(t >= ray.t_min && t <= t_max))
            return false;
        out = {t, u, v};
        return true;
    }
};

} // namespace tritrace
