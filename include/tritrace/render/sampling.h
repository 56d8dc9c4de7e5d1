// SPDX-License-Identifier: MIT
// Sampling and shading math for the renderer: frames, warps, GGX, Fresnel, MIS, distributions.
#pragma once

#include <tritrace/math/vec3.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

namespace tritrace {

inline constexpr float kPi = 3.14159265358979323846f;
inline constexpr float kInvPi = 1.0f / kPi;

inline float luminance(const Vec3& c) noexcept {
    return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z;
}
inline float max_component(const Vec3& c) noexcept {
    return std::max({c.x, c.y, c.z});
}

/// An orthonormal basis around unit `n` (Duff et al. 2017, "Building an orthonormal basis,
/// revisited"): local z is n.
struct Frame {
    Vec3 t, b, n;
    explicit Frame(const Vec3& nn) noexcept
        : n(nn) {
        const float sign = std::copysign(1.0f, n.z);
        const float a = -1.0f / (sign + n.z);
        const float bb = n.x * n.y * a;
        t = {1.0f + sign * n.x * n.x * a, sign * bb, -sign * n.x};
        b = {bb, sign + n.y * n.y * a, -n.y};
    }
    Frame(const Vec3& tt, const Vec3& bb, const Vec3& nn) noexcept
        : t(tt)
        , b(bb)
        , n(nn) {}
    Vec3 to_local(const Vec3& v) const noexcept { return {dot(v, t), dot(v, b), dot(v, n)}; }
    Vec3 to_world(const Vec3& v) const noexcept { return t * v.x + b * v.y + n * v.z; }
};

inline Vec3 sample_cosine_hemisphere(float u1, float u2) noexcept {
    // Concentric disk (Shirley-Chiu), lifted to the hemisphere.
    const float a = 2 * u1 - 1, b = 2 * u2 - 1;
    float r, phi;
    if (a == 0 && b == 0) {
        r = 0, phi = 0;
    } else if (a * a > b * b) {
        r = a, phi = (kPi / 4) * (b / a);
    } else {
        r = b, phi = kPi / 2 - (kPi / 4) * (a / b);
    }
    const float x = r * std::cos(phi), y = r * std::sin(phi);
    return {x, y, std::sqrt(std::max(0.0f, 1 - x * x - y * y))};
}

inline Vec3 sample_uniform_sphere(float u1, float u2) noexcept {
    const float z = 1 - 2 * u1, r = std::sqrt(std::max(0.0f, 1 - z * z)), phi = 2 * kPi * u2;
    return {r * std::cos(phi), r * std::sin(phi), z};
}

/// Barycentrics (b1, b2) uniform over a triangle.
inline void sample_triangle(float u1, float u2, float& b1, float& b2) noexcept {
    const float s = std::sqrt(u1);
    b1 = 1 - s;
    b2 = u2 * s;
}

/// Veach's power heuristic (beta = 2) for two strategies.
inline float power_heuristic(float pa, float pb) noexcept {
    const float a = pa * pa, b = pb * pb;
    return a + b > 0 ? a / (a + b) : 0.0f;
}

/// Unpolarised Fresnel reflectance of a dielectric interface; cos_i >= 0 on the incident side,
/// eta = n_transmitted / n_incident. Returns 1 for total internal reflection.
inline float fresnel_dielectric(float cos_i, float eta) noexcept {
    const float sin2_t = (1 - cos_i * cos_i) / (eta * eta);
    if (sin2_t >= 1)
        return 1;
    const float cos_t = std::sqrt(1 - sin2_t);
    const float rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    const float rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    return 0.5f * (rs * rs + rp * rp);
}

inline Vec3 fresnel_schlick(const Vec3& f0, float cos_i) noexcept {
    const float m = std::clamp(1 - cos_i, 0.0f, 1.0f), m5 = m * m * m * m * m;
    return f0 + (Vec3{1, 1, 1} - f0) * m5;
}

/// Isotropic GGX (Trowbridge-Reitz) in the local frame (z = normal), alpha = roughness^2.
struct Ggx {
    float alpha;

    float d(const Vec3& m) const noexcept {
        if (m.z <= 0)
            return 0;
        const float a2 = alpha * alpha, c2 = m.z * m.z;
        const float k = c2 * (a2 - 1) + 1;
        return a2 / (kPi * k * k);
    }
    float lambda(const Vec3& w) const noexcept {
        const float c2 = w.z * w.z;
        if (c2 <= 0)
            return 0;
        const float t2 = std::max(0.0f, 1 - c2) / c2;
        return 0.5f * (std::sqrt(1 + alpha * alpha * t2) - 1);
    }
    float g1(const Vec3& w) const noexcept { return 1 / (1 + lambda(w)); }
    float g2(const Vec3& wo, const Vec3& wi) const noexcept {
        return 1 / (1 + lambda(wo) + lambda(wi));
    }
    /// Visible normal for wo (wo.z > 0), Heitz 2018.
    Vec3 sample_visible(const Vec3& wo, float u1, float u2) const noexcept {
        const Vec3 vh = normalize(Vec3{alpha * wo.x, alpha * wo.y, wo.z});
        const float len2 = vh.x * vh.x + vh.y * vh.y;
        const Vec3 t1 = len2 > 0 ? Vec3{-vh.y, vh.x, 0} / std::sqrt(len2) : Vec3{1, 0, 0};
        const Vec3 t2 = cross(vh, t1);
        const float r = std::sqrt(u1), phi = 2 * kPi * u2;
        const float p1 = r * std::cos(phi);
        float p2 = r * std::sin(phi);
        const float s = 0.5f * (1 + vh.z);
        p2 = (1 - s) * std::sqrt(std::max(0.0f, 1 - p1 * p1)) + s * p2;
        const Vec3 nh = t1 * p1 + t2 * p2 + vh * std::sqrt(std::max(0.0f, 1 - p1 * p1 - p2 * p2));
        return normalize(Vec3{alpha * nh.x, alpha * nh.y, std::max(1e-6f, nh.z)});
    }
    /// Density of sample_visible's normals: G1(wo) max(0, wo.m) D(m) / wo.z.
    float pdf_visible(const Vec3& wo, const Vec3& m) const noexcept {
        const float c = dot(wo, m);
        return c > 0 && wo.z > 0 ? g1(wo) * c * d(m) / wo.z : 0.0f;
    }
};

inline Vec3 reflect(const Vec3& w, const Vec3& n) noexcept {
    return n * (2 * dot(w, n)) - w;
}

/// Refracts `w` (pointing away from the surface, on the side `n` points to) through the
/// interface with relative index eta = n_other / n_this; false on total internal reflection.
inline bool refract(const Vec3& w, const Vec3& n, float eta, Vec3& out) noexcept {
    const float cos_i = dot(n, w);
    const float sin2_t = std::max(0.0f, 1 - cos_i * cos_i) / (eta * eta);
    if (sin2_t >= 1)
        return false;
    const float cos_t = std::sqrt(1 - sin2_t);
    out = -w / eta + n * (cos_i / eta - cos_t);
    return true;
}

/// A piecewise-constant 1D distribution over n bins of [0, 1), sampled by inversion.
class Distribution1D {
public:
    Distribution1D() = default;
    explicit Distribution1D(const std::vector<float>& weights) { build(weights); }
    void build(const std::vector<float>& weights) {
        func_ = weights;
        cdf_.assign(weights.size() + 1, 0.0);
        for (std::size_t i = 0; i < weights.size(); ++i)
            cdf_[i + 1] = cdf_[i] + std::max(0.0, double(weights[i]));
        total_ = cdf_.back();
        if (total_ > 0)
            for (double& c : cdf_)
                c /= total_;
    }
    std::size_t size() const noexcept { return func_.size(); }
    double total() const noexcept { return total_; }
    /// Bin for u in [0, 1), with its probability and u remapped to [0, 1) inside the bin.
    std::size_t sample(float u, float& prob, float& remapped) const noexcept {
        const auto it = std::upper_bound(cdf_.begin(), cdf_.end(), double(u));
        std::size_t i = std::size_t(std::max<std::ptrdiff_t>(0, it - cdf_.begin() - 1));
        i = std::min(i, func_.size() - 1);
        while (i + 1 < func_.size() && cdf_[i + 1] == cdf_[i])
            ++i; // never return an empty bin
        const double width = cdf_[i + 1] - cdf_[i];
        prob = float(width);
        remapped = width > 0 ? float(std::clamp((u - cdf_[i]) / width, 0.0, 0.99999994)) : 0.5f;
        return i;
    }
    float probability(std::size_t i) const noexcept { return float(cdf_[i + 1] - cdf_[i]); }

private:
    std::vector<float> func_;
    std::vector<double> cdf_;
    double total_ = 0;
};

/// Moves a ray origin off the surface along the geometric normal `n` by a few ulps of the
/// position (Waechter and Binder, Ray Tracing Gems ch. 6): robust at any scale.
inline Vec3 offset_ray_origin(const Vec3& p, const Vec3& n) noexcept {
    constexpr float origin = 1.0f / 32.0f, float_scale = 1.0f / 65536.0f, int_scale = 256.0f;
    Vec3 out;
    for (int k = 0; k < 3; ++k) {
        const int of = static_cast<int>(int_scale * n[k]);
        float pk = p[k];
        std::int32_t bits;
        std::memcpy(&bits, &pk, 4);
        bits += (pk < 0) ? -of : of;
        float moved;
        std::memcpy(&moved, &bits, 4);
        out[k] = std::fabs(p[k]) < origin ? p[k] + float_scale * n[k] : moved;
    }
    return out;
}

} // namespace tritrace
