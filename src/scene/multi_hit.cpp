// SPDX-License-Identifier: MIT
// Scene::intersect_all and the point-in-mesh test built on it.
#include <tritrace/accel/bvh.h>
#include <tritrace/accel/traverse.h>
#include <tritrace/scene/scene.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace tritrace {
namespace {

/// Every crossing the kernel reports in [t_min, t_max], unsorted. Records are prepared from the
/// mesh on the fly, exactly as the accelerators prepare theirs, so the set of triangles found
/// matches what the closest-hit query would consider.
template <template <typename> class Kernel>
void collect_all(const TriangleMesh& mesh, const Bvh* bvh, const Ray& ray, std::vector<Hit>& out) {
    const auto rd = Kernel<float>::prepare(ray);
    auto test = [&](std::uint32_t prim, Crossing<float>& c) {
        const auto p = mesh.corners(prim);
        return Kernel<float>::intersect(Kernel<float>::prepare(p[0], p[1], p[2]), ray, rd,
                                        ray.t_max, c);
    };
    if (!bvh) {
        for (std::uint32_t prim = 0; prim < mesh.triangle_count(); ++prim) {
            Crossing<float> c;
            if (test(prim, c))
                out.push_back({c.t, c.u, c.v, prim});
        }
        return;
    }
    // The generic walk with a test that records and never accepts, so nothing is culled.
    traverse<Query::Closest>(*bvh, ray, [&](std::uint32_t prim, float, Crossing<float>& c) {
        if (test(prim, c))
            out.push_back({c.t, c.u, c.v, prim});
        return false;
    });
}

bool share_corner(const TriangleMesh& mesh, std::uint32_t a, std::uint32_t b) noexcept {
    const auto pa = mesh.corners(a), pb = mesh.corners(b);
    for (const Vec3& x : pa)
        for (const Vec3& y : pb)
            if (x == y)
                return true;
    return false;
}

/// +1 when `dir` leaves through the front of triangle `prim`, -1 when it enters, 0 edge-on.
int facing(const TriangleMesh& mesh, std::uint32_t prim, const Vec3& dir) noexcept {
    const auto p = mesh.corners(prim);
    const Vec3d n = cross(Vec3d(p[1]) - Vec3d(p[0]), Vec3d(p[2]) - Vec3d(p[0]));
    const double d = dot(n, Vec3d(dir));
    return d > 0 ? 1 : (d < 0 ? -1 : 0);
}

} // namespace

/// Sorts hits[first..] by t and merges each group of triangles met at one point of a shared edge
/// or vertex into its lowest-t, lowest-id member. With `winding`, adds each group's crossing
/// direction: the sign of its members' summed facing (a ray grazing a ridge touches a front and
/// a back face: 0). Two triangles computing one point differ by a few ulps of the coordinates'
/// magnitude, scaled to t by |dir|: that is the tolerance.
std::size_t Scene::merge_crossings(const Ray& ray, std::vector<Hit>& hits, std::size_t first,
                                   int* winding) const {
    auto by_t = [](const Hit& a, const Hit& b) {
        return a.t < b.t || (a.t == b.t && a.prim < b.prim);
    };
    std::sort(hits.begin() + std::ptrdiff_t(first), hits.end(), by_t);
    constexpr float eps = 32 * std::numeric_limits<float>::epsilon();
    const float dir_len = std::sqrt(dot(ray.dir, ray.dir));
    const float org_mag =
        std::max({std::fabs(ray.org.x), std::fabs(ray.org.y), std::fabs(ray.org.z)});
    const float abs_tol = eps * (org_mag + extent_) / dir_len;
    std::vector<char> member;
    std::vector<Hit> others;
    std::size_t kept = first;
    for (std::size_t i = first; i < hits.size();) {
        const Hit lead = hits[i];
        const float tol = abs_tol + eps * lead.t;
        std::size_t window = i + 1;
        while (window < hits.size() && hits[window].t - lead.t <= tol)
            ++window;
        // Members: hits in the window connected to the lead through shared corners.
        member.assign(window - i, 0);
        member[0] = 1;
        for (bool grew = true; grew;) {
            grew = false;
            for (std::size_t j = 1; j < member.size(); ++j) {
                if (member[j])
                    continue;
                for (std::size_t k = 0; k < member.size() && !member[j]; ++k)
                    if (member[k] && share_corner(mesh_, hits[i + k].prim, hits[i + j].prim))
                        member[j] = grew = 1;
            }
        }
        int facing_sum = 0;
        others.clear();
        for (std::size_t j = 0; j < member.size(); ++j) {
            if (member[j])
                facing_sum += facing(mesh_, hits[i + j].prim, ray.dir);
            else
                others.push_back(hits[i + j]);
        }
        if (winding)
            *winding += (facing_sum > 0) - (facing_sum < 0);
        // The non-members, still in t order, end the window and are examined next; the lead is
        // emitted before them (kept <= i < the new i, so nothing unread is overwritten).
        const std::size_t next = window - others.size();
        std::copy(others.begin(), others.end(), hits.begin() + std::ptrdiff_t(next));
        hits[kept++] = lead;
        i = next;
    }
    hits.resize(kept);
    return kept - first;
}

std::size_t Scene::collect_crossings(const Ray& ray, std::vector<Hit>& hits) const {
    const Bvh* bvh = accel_->bvh();
    const std::size_t first = hits.size();
    switch (options_.kernel) {
    case KernelKind::Watertight:
        collect_all<WatertightKernel>(mesh_, bvh, ray, hits);
        break;
    case KernelKind::Moller:
        collect_all<MollerKernel>(mesh_, bvh, ray, hits);
        break;
    case KernelKind::Seed:
        collect_all<SeedKernel>(mesh_, bvh, ray, hits);
        break;
    }
    return hits.size() - first;
}

std::size_t Scene::intersect_all(const Ray& ray, std::vector<Hit>& hits) const {
    if (!is_valid(ray) || mesh_.triangles.empty())
        return 0;
    const std::size_t first = hits.size();
    collect_crossings(ray, hits);
    return merge_crossings(ray, hits, first, nullptr);
}

int Scene::winding_number(const Vec3& point, const Vec3& dir) const {
    const Ray ray{point, 0.0f, dir, std::numeric_limits<float>::infinity()};
    if (!is_valid(ray) || mesh_.triangles.empty())
        return 0;
    thread_local std::vector<Hit> hits;
    hits.clear();
    collect_crossings(ray, hits);
    int winding = 0;
    merge_crossings(ray, hits, 0, &winding);
    return winding;
}

bool Scene::contains(const Vec3& point) const noexcept {
    // Skewed away from the axes and from each other, so that axis-aligned meshes do not put
    // their edges in the rays' way.
    static constexpr std::array<Vec3, 3> kDirs = {Vec3{0.8628f, 0.3140f, 0.3961f},
                                                  Vec3{-0.3467f, 0.8803f, 0.3240f},
                                                  Vec3{0.1730f, -0.2913f, 0.9408f}};
    if (!std::isfinite(point.x) || !std::isfinite(point.y) || !std::isfinite(point.z))
        return false;
    try {
        int votes = 0;
        for (const Vec3& d : kDirs)
            votes += winding_number(point, d) != 0;
        return votes >= 2;
    } catch (const std::bad_alloc&) {
        return false;
    }
}

} // namespace tritrace
