// SPDX-License-Identifier: MIT
// RayT<T>: origin, direction and the parametric interval [t_min, t_max] searched along it.
#pragma once

#include <tritrace/math/vec3.h>

#include <cmath>
#include <limits>

namespace tritrace {

/// A ray `org + t * dir` for t in [t_min, t_max]. `dir` is not normalised and `t` is measured
/// along it. The field order matches the .rays file record (docs/formats.md), so a float ray is
/// 32 bytes with no padding.
template <typename T>
struct RayT {
    Vec3T<T> org;
    T t_min = 0;
    Vec3T<T> dir;
    T t_max = std::numeric_limits<T>::infinity();
};

using Ray = RayT<float>;
using Rayd = RayT<double>;
static_assert(sizeof(Ray) == 32, "Ray must match the .rays record");

/// True when a query with this ray is meaningful: finite origin and direction, a non-zero
/// direction, and t_min <= t_max with neither NaN (t_max may be +inf). Every query returns a
/// miss for an invalid ray; they run this check first, so such rays cost almost nothing.
template <typename T>
bool is_valid(const RayT<T>& r) noexcept {
    return is_finite(r.org) && is_finite(r.dir) &&
           !(r.dir.x == 0 && r.dir.y == 0 && r.dir.z == 0) &&
           r.t_min <= r.t_max; // false when either is NaN
}

} // namespace tritrace
