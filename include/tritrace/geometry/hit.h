// SPDX-License-Identifier: MIT
// HitT<T>: the result of a closest-hit query.
#pragma once

#include <cstdint>
#include <limits>

namespace tritrace {

/// Triangle id meaning "no triangle" (a miss).
inline constexpr std::uint32_t kInvalidPrim = 0xFFFFFFFFu;

/// A hit at `org + t * dir` on triangle `prim`, at barycentrics (u, v): the point is
/// (1-u-v)*p0 + u*p1 + v*p2 of that triangle. A miss has prim == kInvalidPrim, t = +inf and
/// u = v = 0. The float layout matches the .hits record (docs/formats.md).
template <typename T>
struct HitT {
    T t = std::numeric_limits<T>::infinity();
    T u = 0;
    T v = 0;
    std::uint32_t prim = kInvalidPrim;

    bool found() const noexcept { return prim != kInvalidPrim; }
};

using Hit = HitT<float>;
using Hitd = HitT<double>;
static_assert(sizeof(Hit) == 16, "Hit must match the .hits record");

/// What a query looks for: the closest crossing, or any crossing (the first one found) in
/// [t_min, t_max], which is enough for shadow and visibility rays.
enum class Query { Closest, AnyHit };

/// Where a kernel found the ray to cross a triangle: distance and barycentrics.
template <typename T>
struct Crossing {
    T t, u, v;
};

} // namespace tritrace
