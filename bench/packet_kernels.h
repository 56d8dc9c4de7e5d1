// SPDX-License-Identifier: MIT
// The three ray-triangle tests of include/tritrace/geometry/ written four triangles at a time
// (one ray against a packet of four triangles stored lane by lane, as the BVH's leaves are),
// for intersect_bench's measurement of the tests in the same layout and width (issue 3: the
// seed's precomputed planes, Havel & Herout's layout, against Moller-Trumbore and the
// watertight test). GCC/Clang vector extensions on 4 floats (SSE on x86-64, without -m
// flags). Each performs the scalar kernel's operations in the same order, so every lane gives
// that kernel's hit and t bit for bit (intersect_bench checks it before timing). Benchmark
// code: the library's own SIMD leaf test is the watertight one (src/accel/traverse_x86.h,
// docs/decisions/0002-watertight-default.md).
#pragma once

#include <tritrace/geometry/kernels.h>
#include <tritrace/geometry/mesh.h>

#include <cstdint>
#include <limits>

#if defined(__SSE2__)
#include <immintrin.h>
#endif

namespace tritrace::bench {

constexpr int W = 4;
typedef float F __attribute__((vector_size(16)));
typedef std::int32_t I __attribute__((vector_size(16)));

/// Bit l set where lane l of the comparison result `m` is true.
inline std::uint32_t bits(I m) {
#if defined(__SSE2__)
    return static_cast<std::uint32_t>(_mm_movemask_ps(__builtin_bit_cast(__m128, m)));
#else
    std::uint32_t b = 0;
    for (int l = 0; l < W; ++l)
        b |= (m[l] ? 1u : 0u) << l;
    return b;
#endif
}

// Per kernel: a packet of four records lane by lane, filled from the scalar kernel's records,
// and the four-lane test returning the hit lanes' bits, with every lane's t.

struct MollerPacket {
    F p0[3], e1[3], e2[3];

    void set(int l, const MollerKernel<float>::Record& r) {
        for (int k = 0; k < 3; ++k) {
            p0[k][l] = r.p0[k];
            e1[k][l] = r.e1[k];
            e2[k][l] = r.e2[k];
        }
    }
    std::uint32_t intersect(const Ray& ray, F& t_out) const {
        const F dx = F{} + ray.dir.x, dy = F{} + ray.dir.y, dz = F{} + ray.dir.z;
        const F px = dy * e2[2] - dz * e2[1], py = dz * e2[0] - dx * e2[2],
                pz = dx * e2[1] - dy * e2[0];
        const F det = e1[0] * px + e1[1] * py + e1[2] * pz;
        const F inv = 1.0f / det; // lanes with det == 0 are rejected below
        const F tx = ray.org.x - p0[0], ty = ray.org.y - p0[1], tz = ray.org.z - p0[2];
        const F u = (tx * px + ty * py + tz * pz) * inv;
        const F qx = ty * e1[2] - tz * e1[1], qy = tz * e1[0] - tx * e1[2],
                qz = tx * e1[1] - ty * e1[0];
        const F v = (dx * qx + dy * qy + dz * qz) * inv;
        const F t = (e2[0] * qx + e2[1] * qy + e2[2] * qz) * inv;
        const auto ok = (det != 0) & (u >= 0) & (u <= 1) & (v >= 0) & (u + v <= 1) &
                        (t >= ray.t_min) & (t <= ray.t_max);
        t_out = t;
        return bits(ok);
    }
};

struct SeedPacket {
    F n[3], d, en[3][3], ed[3]; // the plane, then the edge planes giving u, v, w

    void set(int l, const SeedKernel<float>::Record& r) {
        const SeedKernel<float>::Plane* e[3] = {&r.edge_u, &r.edge_v, &r.edge_w};
        for (int k = 0; k < 3; ++k) {
            n[k][l] = r.plane.n[k];
            for (int j = 0; j < 3; ++j)
                en[j][k][l] = e[j]->n[k];
        }
        d[l] = r.plane.d;
        for (int j = 0; j < 3; ++j)
            ed[j][l] = e[j]->d;
    }
    std::uint32_t intersect(const Ray& ray, F& t_out) const {
        const F nr = n[0] * ray.dir.x + n[1] * ray.dir.y + n[2] * ray.dir.z;
        const F anr = nr < 0 ? -nr : nr;
        const F t = (d - (n[0] * ray.org.x + n[1] * ray.org.y + n[2] * ray.org.z)) / nr;
        const F px = ray.org.x + ray.dir.x * t, py = ray.org.y + ray.dir.y * t,
                pz = ray.org.z + ray.dir.z * t;
        auto eval = [&](int j) { return en[j][0] * px + en[j][1] * py + en[j][2] * pz - ed[j]; };
        const F u = eval(0), v = eval(1), w = eval(2);
        const auto ok = (anr > 0) & (anr < std::numeric_limits<float>::infinity()) &
                        (t >= ray.t_min) & (t <= ray.t_max) & (u >= 0) & (v >= 0) & (w >= 0);
        t_out = t;
        return bits(ok);
    }
};

/// Havel & Herout's test itself: the plane and two of the seed's edge planes (12 floats), with
/// t, u and v scaled by the determinant so that nothing is divided until a lane hits
/// (t = t'/det etc.: P' = det org + t' dir, u' = n_u.P' - det d_u). Not the seed kernel's
/// arithmetic, so its answers are checked against the double oracle, not bit for bit.
struct HavelHeroutPacket {
    F n[3], d, un[3], ud, vn[3], vd;

    void set(int l, const SeedKernel<float>::Record& r) {
        for (int k = 0; k < 3; ++k) {
            n[k][l] = r.plane.n[k];
            un[k][l] = r.edge_u.n[k];
            vn[k][l] = r.edge_v.n[k];
        }
        d[l] = r.plane.d;
        ud[l] = r.edge_u.d;
        vd[l] = r.edge_v.d;
    }
    std::uint32_t intersect(const Ray& ray, F& t_out) const {
        const F det = n[0] * ray.dir.x + n[1] * ray.dir.y + n[2] * ray.dir.z;
        const F tp = d - (n[0] * ray.org.x + n[1] * ray.org.y + n[2] * ray.org.z);
        const F px = det * ray.org.x + tp * ray.dir.x, py = det * ray.org.y + tp * ray.dir.y,
                pz = det * ray.org.z + tp * ray.dir.z;
        const F up = un[0] * px + un[1] * py + un[2] * pz - det * ud;
        const F vp = vn[0] * px + vn[1] * py + vn[2] * pz - det * vd;
        // The signs relative to det's: flip everything by det's sign bit.
        const I sign = __builtin_bit_cast(I, det) & std::numeric_limits<std::int32_t>::min();
        auto flip = [&](F x) { return __builtin_bit_cast(F, __builtin_bit_cast(I, x) ^ sign); };
        const F adet = flip(det), u = flip(up), v = flip(vp), t = flip(tp);
        const auto ok = (adet > 0) & (adet < std::numeric_limits<float>::infinity()) & (u >= 0) &
                        (v >= 0) & (u + v <= adet) & (t >= ray.t_min * adet) &
                        (t <= ray.t_max * adet);
        const std::uint32_t m = bits(ok);
        if (m)
            t_out = tp / det;
        return m;
    }
};

struct WatertightPacket {
    F p[3][3]; // corner, axis

    void set(int l, const WatertightKernel<float>::Record& r) {
        const Vec3* c[3] = {&r.p0, &r.p1, &r.p2};
        for (int i = 0; i < 3; ++i)
            for (int k = 0; k < 3; ++k)
                p[i][k][l] = (*c[i])[k];
    }
    std::uint32_t intersect(const Ray& ray, const WatertightRay<float>& s, F& t_out) const {
        F a[3][3]; // corner, then kx, ky, kz
        const int axis[3] = {s.kx, s.ky, s.kz};
        for (int i = 0; i < 3; ++i)
            for (int k = 0; k < 3; ++k)
                a[i][k] = p[i][axis[k]] - ray.org[axis[k]];
        const F ax = a[0][0] - s.sx * a[0][2], ay = a[0][1] - s.sy * a[0][2];
        const F bx = a[1][0] - s.sx * a[1][2], by = a[1][1] - s.sy * a[1][2];
        const F cx = a[2][0] - s.sx * a[2][2], cy = a[2][1] - s.sy * a[2][2];
        F u = cx * by - cy * bx, v = ax * cy - ay * cx, w = bx * ay - by * ax;
        const auto zero = (u == 0) | (v == 0) | (w == 0);
        if (bits(zero)) // rare: those lanes in double, as the scalar test
            for (int l = 0; l < W; ++l)
                if (zero[l]) {
                    u[l] = float(double(cx[l]) * double(by[l]) - double(cy[l]) * double(bx[l]));
                    v[l] = float(double(ax[l]) * double(cy[l]) - double(ay[l]) * double(cx[l]));
                    w[l] = float(double(bx[l]) * double(ay[l]) - double(by[l]) * double(ax[l]));
                }
        const auto neg = (u < 0) | (v < 0) | (w < 0), pos = (u > 0) | (v > 0) | (w > 0);
        const F det = u + v + w;
        const F adet = det < 0 ? -det : det;
        const F tt = u * (s.sz * a[0][2]) + v * (s.sz * a[1][2]) + w * (s.sz * a[2][2]);
        const F t = tt * (1.0f / det);
        const auto ok = ~(neg & pos) & (adet > 0) &
                        (adet < std::numeric_limits<float>::infinity()) & (t >= ray.t_min) &
                        (t <= ray.t_max);
        t_out = t;
        return bits(ok);
    }
};

} // namespace tritrace::bench
