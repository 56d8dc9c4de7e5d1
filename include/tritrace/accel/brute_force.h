// SPDX-License-Identifier: MIT
// BruteForce: tests every triangle for every ray (the seed's loop). The oracle for all faster
// paths.
#pragma once

#include <tritrace/geometry/hit.h>
#include <tritrace/geometry/mesh.h>
#include <tritrace/geometry/ray.h>

#include <vector>

namespace tritrace {

/// Brute-force closest-hit and any-hit queries with kernel `Kernel<T>` in precision `T`. Built
/// once from a mesh (copied into kernel records); queries are const, noexcept and thread-safe.
/// Ties in t go to the lower triangle id, so the answer does not depend on the loop order. An
/// invalid ray (see is_valid()) misses.
template <template <typename> class Kernel, typename T>
class BruteForce {
public:
    using K = Kernel<T>;

    /// Throws std::out_of_range when the mesh has an index beyond its vertices.
    explicit BruteForce(const TriangleMesh& mesh) {
        mesh.validate();
        records_.reserve(mesh.triangle_count());
        for (std::size_t i = 0; i < mesh.triangle_count(); ++i) {
            const auto c = mesh.corners(i);
            records_.push_back(K::prepare(Vec3T<T>(c[0]), Vec3T<T>(c[1]), Vec3T<T>(c[2])));
        }
    }

    std::size_t triangle_count() const noexcept { return records_.size(); }

    /// The closest hit (Query::Closest) or the first hit found (Query::AnyHit) in
    /// [ray.t_min, ray.t_max]; a miss when there is none.
    template <Query Q = Query::Closest>
    HitT<T> intersect(const RayT<T>& ray) const noexcept {
        HitT<T> hit;
        if (!is_valid(ray))
            return hit;
        const typename K::RayData rd = K::prepare(ray);
        T t_max = ray.t_max;
        for (std::size_t i = 0; i < records_.size(); ++i) {
            Crossing<T> c;
            if (K::intersect(records_[i], ray, rd, t_max, c) &&
                (hit.prim == kInvalidPrim || c.t < hit.t)) {
                hit = {c.t, c.u, c.v, static_cast<std::uint32_t>(i)};
                if constexpr (Q == Query::AnyHit)
                    break;
                t_max = c.t;
            }
        }
        return hit;
    }
    /// True when any triangle is hit in [ray.t_min, ray.t_max].
    bool occluded(const RayT<T>& ray) const noexcept {
        return intersect<Query::AnyHit>(ray).found();
    }

private:
    std::vector<typename K::Record> records_;
};

} // namespace tritrace
