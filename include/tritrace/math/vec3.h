// SPDX-License-Identifier: MIT
// Vec3T<T>: a plain 3-vector of float or double with the usual arithmetic.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

namespace tritrace {

/// Three components, no padding, no hidden normalisation. Arithmetic is component-wise.
template <typename T>
struct Vec3T {
    T x = 0, y = 0, z = 0;

    constexpr Vec3T() = default;
    constexpr Vec3T(T x_, T y_, T z_)
        : x(x_)
        , y(y_)
        , z(z_) {}
    template <typename U>
    constexpr explicit Vec3T(const Vec3T<U>& o)
        : x(T(o.x))
        , y(T(o.y))
        , z(T(o.z)) {}

    constexpr T operator[](std::size_t i) const { return i == 0 ? x : (i == 1 ? y : z); }
    constexpr T& operator[](std::size_t i) { return i == 0 ? x : (i == 1 ? y : z); }

    constexpr Vec3T operator-() const { return {-x, -y, -z}; }
    constexpr Vec3T& operator+=(const Vec3T& o) { return *this = *this + o; }
    constexpr Vec3T& operator-=(const Vec3T& o) { return *this = *this - o; }
    constexpr Vec3T& operator*=(T s) { return *this = *this * s; }

    friend constexpr Vec3T operator+(const Vec3T& a, const Vec3T& b) {
        return {a.x + b.x, a.y + b.y, a.z + b.z};
    }
    friend constexpr Vec3T operator-(const Vec3T& a, const Vec3T& b) {
        return {a.x - b.x, a.y - b.y, a.z - b.z};
    }
    friend constexpr Vec3T operator*(const Vec3T& a, const Vec3T& b) {
        return {a.x * b.x, a.y * b.y, a.z * b.z};
    }
    friend constexpr Vec3T operator*(const Vec3T& a, T s) { return {a.x * s, a.y * s, a.z * s}; }
    friend constexpr Vec3T operator*(T s, const Vec3T& a) { return a * s; }
    friend constexpr Vec3T operator/(const Vec3T& a, T s) { return {a.x / s, a.y / s, a.z / s}; }
    friend constexpr bool operator==(const Vec3T& a, const Vec3T& b) {
        return a.x == b.x && a.y == b.y && a.z == b.z;
    }
};

using Vec3 = Vec3T<float>;
using Vec3d = Vec3T<double>;

template <typename T>
constexpr T dot(const Vec3T<T>& a, const Vec3T<T>& b) {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}
template <typename T>
constexpr Vec3T<T> cross(const Vec3T<T>& a, const Vec3T<T>& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
/// |a|, also where a.a over- or underflows (components beyond ~1e19 or below ~1e-19 in float):
/// there a is first divided by its largest magnitude. Elsewhere exactly sqrt(a.a).
template <typename T>
T length(const Vec3T<T>& a) {
    const T l2 = dot(a, a);
    if (l2 >= std::numeric_limits<T>::min() && l2 <= std::numeric_limits<T>::max()) [[likely]]
        return std::sqrt(l2);
    const T m = std::max({std::fabs(a.x), std::fabs(a.y), std::fabs(a.z)});
    if (!(m > 0) || !(m <= std::numeric_limits<T>::max()))
        return std::sqrt(l2); // zero, infinite or NaN: as before
    const Vec3T<T> b = a / m;
    return m * std::sqrt(dot(b, b));
}
/// a / |a|; the caller guarantees a is not zero. For any finite non-zero a the result has unit
/// length (see length(); elsewhere it is exactly a / sqrt(a.a)).
template <typename T>
Vec3T<T> normalize(const Vec3T<T>& a) {
    const T l2 = dot(a, a);
    if (l2 >= std::numeric_limits<T>::min() && l2 <= std::numeric_limits<T>::max()) [[likely]]
        return a / std::sqrt(l2);
    const T m = std::max({std::fabs(a.x), std::fabs(a.y), std::fabs(a.z)});
    if (!(m > 0) || !(m <= std::numeric_limits<T>::max()))
        return a / std::sqrt(l2);
    const Vec3T<T> b = a / m;
    return b / std::sqrt(dot(b, b));
}
template <typename T>
constexpr Vec3T<T> min(const Vec3T<T>& a, const Vec3T<T>& b) {
    return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)};
}
template <typename T>
constexpr Vec3T<T> max(const Vec3T<T>& a, const Vec3T<T>& b) {
    return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)};
}
template <typename T>
bool is_finite(const Vec3T<T>& a) {
    return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z);
}
/// Index of the component with the largest magnitude (0, 1 or 2).
template <typename T>
constexpr int max_abs_axis(const Vec3T<T>& a) {
    const T ax = a.x < 0 ? -a.x : a.x, ay = a.y < 0 ? -a.y : a.y, az = a.z < 0 ? -a.z : a.z;
    return ax > ay ? (ax > az ? 0 : 2) : (ay > az ? 1 : 2);
}

} // namespace tritrace
