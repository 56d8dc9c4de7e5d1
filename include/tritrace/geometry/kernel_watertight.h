// SPDX-License-Identifier: MIT
// WatertightKernel: Woop, Benthin & Wald, "Watertight Ray/Triangle Intersection", JCGT 2(1), 2013.
//
// The ray is mapped to +z by a permutation and a shear that depend on the ray alone; each vertex
// is transformed the same way whichever triangle it belongs to, so the 2D edge functions of a
// shared edge are exact negatives of each other in the two triangles. When an edge function is
// exactly zero (the ray passes through an edge or a vertex in float) it is recomputed in double,
// as the paper does, so the sign decision is consistent. Stores the three vertices as they are.
//
// Guarantees: two-sided; degenerate and non-finite triangles never hit; no NaN hit; watertight: a
// ray through a shared edge or vertex of a closed mesh hits at least one of the triangles (it
// may hit more than one, at the same t). The default kernel wherever a shared edge must not leak.
#pragma once

#include <tritrace/geometry/hit.h>
#include <tritrace/geometry/mesh.h>
#include <tritrace/geometry/ray.h>

#include <cmath>
#include <limits>

namespace tritrace {

/// The per-ray permutation and shear of the watertight test, shared by every SIMD path.
template <typename T>
struct WatertightRay {
    int kx = 0, ky = 1, kz = 2;
    T sx = 0, sy = 0, sz = 1;

    static WatertightRay make(const Vec3T<T>& dir) noexcept {
        WatertightRay r;
        r.kz = max_abs_axis(dir);
        r.kx = (r.kz + 1) % 3;
        r.ky = (r.kx + 1) % 3;
        if (dir[r.kz] < 0) { // keep the winding so that the edge signs mean the same
            const int k = r.kx;
            r.kx = r.ky;
            r.ky = k;
        }
        r.sx = dir[r.kx] / dir[r.kz];
        r.sy = dir[r.ky] / dir[r.kz];
        r.sz = T(1) / dir[r.kz];
        return r;
    }
};

template <typename T>
struct WatertightKernel {
    struct Record {
        Vec3T<T> p0, p1, p2; ///< all zero when degenerate: the edge functions are then all 0
    };
    using RayData = WatertightRay<T>;

    static Record prepare(const Vec3T<T>& p0, const Vec3T<T>& p1, const Vec3T<T>& p2) noexcept {
        if (is_degenerate(p0, p1, p2))
            return {};
        return {p0, p1, p2};
    }
    static RayData prepare(const RayT<T>& ray) noexcept { return RayData::make(ray.dir); }

    static bool intersect(const Record& r, const RayT<T>& ray, const RayData& s, T t_max,
                          Crossing<T>& out) noexcept {
        const Vec3T<T> a = r.p0 - ray.org, b = r.p1 - ray.org, c = r.p2 - ray.org;
        const T ax = a[s.kx] - s.sx * a[s.kz], ay = a[s.ky] - s.sy * a[s.kz];
        const T bx = b[s.kx] - s.sx * b[s.kz], by = b[s.ky] - s.sy * b[s.kz];
        const T cx = c[s.kx] - s.sx * c[s.kz], cy = c[s.ky] - s.sy * c[s.kz];
        T u = cx * by - cy * bx;
        T v = ax * cy - ay * cx;
        T w = bx * ay - by * ax;
        if constexpr (sizeof(T) < sizeof(double)) {
            if (u == 0 || v == 0 || w == 0) {
                u = T(double(cx) * double(by) - double(cy) * double(bx));
                v = T(double(ax) * double(cy) - double(ay) * double(cx));
                w = T(double(bx) * double(ay) - double(by) * double(ax));
            }
        }
        return finish(u, v, w, a[s.kz], b[s.kz], c[s.kz], ray, s, t_max, out);
    }

    /// The part after the edge functions, shared with the SIMD leaf kernels' scalar tail.
    static bool finish(T u, T v, T w, T az, T bz, T cz, const RayT<T>& ray, const RayData& s,
                       T t_max, Crossing<T>& out) noexcept {
        const bool has_neg = u < 0 || v < 0 || w < 0;
        const bool has_pos = u > 0 || v > 0 || w > 0;
        if (has_neg && has_pos)
            return false;
        const T det = u + v + w;
        // A zero det is a ray in the triangle's plane; an infinite one, edge functions that
        // overflowed (coordinates beyond ~1.8e19 from the ray origin in float), whose 1 / det
        // of 0 would make a hit at t = 0: both miss, and NaN (from NaN input) too.
        if (!(std::abs(det) > 0 && std::abs(det) < std::numeric_limits<T>::infinity()))
            return false;
        const T tt = u * (s.sz * az) + v * (s.sz * bz) + w * (s.sz * cz);
        const T inv = T(1) / det;
        const T t = tt * inv;
        if (!(t >= ray.t_min && t <= t_max))
            return false;
        out = {t, v * inv, w * inv};
        return true;
    }
};

} // namespace tritrace
