// SPDX-License-Identifier: MIT
// SeedKernel: the seed's plane + three edge planes test, as a precomputed per-triangle record.
//
// The ray meets the triangle's plane N.P = d at t = (d - N.org) / (N.dir); a ray parallel to the
// plane (N.dir == 0) misses before any division. Each edge plane is built from the edge and N
// (normal = edge x N), flipped when the opposite vertex lies on its negative side, and then
// scaled so that it evaluates to exactly 1 at the opposite vertex. The point is inside when all
// three planes give a value >= 0, and the three values are then the barycentric weights: this
// is the layout of Havel & Herout, "Yet Faster Ray-Triangle Intersection (Using SSE4)", 2010.
//
// Guarantees: two-sided; degenerate and non-finite triangles never hit; no NaN hit. Not
// watertight: a ray through a shared edge evaluates that edge's plane once per triangle, with
// different rounding, and can pass between them (tests count how often).
#pragma once

#include <tritrace/geometry/hit.h>
#include <tritrace/geometry/mesh.h>
#include <tritrace/geometry/ray.h>

namespace tritrace {

template <typename T>
struct SeedKernel {
    /// A plane n.p = d with the normal and offset stored side by side.
    struct Plane {
        Vec3T<T> n;
        T d = 0;
        T eval(const Vec3T<T>& p) const noexcept { return dot(n, p) - d; }
    };
    struct Record {
        Plane plane;  ///< the triangle's plane; n == 0 for a degenerate triangle
        Plane edge_u; ///< edge (p2, p0): 1 at p1, so it gives u
        Plane edge_v; ///< edge (p0, p1): 1 at p2, so it gives v
        Plane edge_w; ///< edge (p1, p2): 1 at p0, so it gives 1 - u - v
    };
    struct RayData {};

    static Record prepare(const Vec3T<T>& p0, const Vec3T<T>& p1, const Vec3T<T>& p2) noexcept {
        Record r{};
        if (is_degenerate(p0, p1, p2))
            return r; // n == 0: every ray is "parallel" and misses
        const Vec3T<T> n = cross(p1 - p0, p2 - p0);
        Record out{{n, dot(n, p0)},
                   edge_plane(p2, p0, p1, n),
                   edge_plane(p0, p1, p2, n),
                   edge_plane(p1, p2, p0, n)};
        // A sliver whose edge planes under- or overflow is as good as degenerate.
        if (!(out.edge_u.d == out.edge_u.d && out.edge_v.d == out.edge_v.d &&
              out.edge_w.d == out.edge_w.d))
            return r;
        return out;
    }
    static RayData prepare(const RayT<T>&) noexcept { return {}; }

    /// True when the ray crosses the triangle at t in [ray.t_min, t_max]; fills `out`.
    static bool intersect(const Record& r, const RayT<T>& ray, const RayData&, T t_max,
                          Crossing<T>& out) noexcept {
        const T nr = dot(r.plane.n, ray.dir);
        // Parallel (0), or overflowed (inf: a long direction against a large normal), where
        // t would come out as 0 and the origin's own edge values would decide: a miss.
        if (!(std::abs(nr) > 0 && std::abs(nr) < std::numeric_limits<T>::infinity()))
            return false;
        const T t = (r.plane.d - dot(r.plane.n, ray.org)) / nr;
        if (!(t >= ray.t_min && t <= t_max)) // also rejects NaN
            return false;
        const Vec3T<T> p = ray.org + ray.dir * t;
        const T u = r.edge_u.eval(p), v = r.edge_v.eval(p), w = r.edge_w.eval(p);
        if (!(u >= 0 && v >= 0 && w >= 0))
            return false;
        out = {t, u, v};
        return true;
    }

private:
    /// The plane through edge (a, b) containing the normal, oriented so that `opposite` is on
    /// its positive side and scaled so that it evaluates to 1 there.
    static Plane edge_plane(const Vec3T<T>& a, const Vec3T<T>& b, const Vec3T<T>& opposite,
                            const Vec3T<T>& n) noexcept {
        Plane e{cross(b - a, n), 0};
        e.d = dot(e.n, a);
        T s = e.eval(opposite);
        if (s < 0) { // the seed's flip: opposite vertex on the wrong side
            e.n = -e.n;
            e.d = -e.d;
            s = -s;
        }
        const T inv = T(1) / s; // s > 0 for a non-degenerate triangle, barring underflow
        if (!(inv < std::numeric_limits<T>::infinity()))
            return {Vec3T<T>{}, std::numeric_limits<T>::quiet_NaN()};
        return {e.n * inv, e.d * inv};
    }
};

} // namespace tritrace
